"""Track data: interpolation, Winkler support stiffness, the default turnout, CSV I/O, validation."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import railjax
from railjax.track import (
    RAIL_60E1_BENDING_STIFFNESS,
    Track,
    hermite_uniform,
    hermite_uniform_c2,
    winkler_foundation_modulus,
    winkler_point_stiffness,
)


@pytest.mark.parametrize("interp", [hermite_uniform, hermite_uniform_c2], ids=["cubic C1", "quintic C2"])
def test_hermite_reproduces_quadratics_and_their_derivatives(interp):
    # centred differences give the exact slope and second derivative of a quadratic at the
    # nodes, so both the C1 cubic and the C2 quintic reproduce it
    x_start, dx = -3.0, 0.5
    xs = x_start + dx * np.arange(40)
    f = lambda x: 0.3 * x**2 - 2.0 * x + 1.0  # noqa: E731
    q = jnp.linspace(-2.0, 14.0, 301)
    val, d1, d2 = interp(jnp.asarray(f(xs)), x_start, dx, q)
    np.testing.assert_allclose(val, f(np.asarray(q)), atol=1e-12)
    np.testing.assert_allclose(d1, 0.6 * np.asarray(q) - 2.0, atol=1e-10)
    np.testing.assert_allclose(d2, 0.6, atol=1e-9)


def test_quintic_is_c2_where_the_cubic_is_only_c1():
    # random samples: left and right limits at interior nodes agree for f, f' (both) and f'' (quintic only)
    vals = jnp.asarray(np.random.default_rng(0).normal(size=30))
    nodes = jnp.arange(3.0, 26.0)
    eps = 1e-7
    for interp, c2 in ((hermite_uniform_c2, True), (hermite_uniform, False)):
        left, right = interp(vals, 0.0, 1.0, nodes - eps), interp(vals, 0.0, 1.0, nodes + eps)
        np.testing.assert_allclose(left[0], right[0], atol=1e-6)
        np.testing.assert_allclose(left[1], right[1], atol=1e-5)
        jump = float(jnp.max(jnp.abs(left[2] - right[2])))
        assert (jump < 1e-4) if c2 else (jump > 0.1), (interp.__name__, jump)
    # the returned derivatives are the derivatives of the returned values (central differences,
    # away from the nodes where the third derivative jumps)
    q = jnp.concatenate([jnp.arange(3.0, 25.0) + frac for frac in (0.13, 0.5, 0.87)])
    h = 1e-5
    f, d1, d2 = hermite_uniform_c2(vals, 0.0, 1.0, q)
    fp, d1p, _ = hermite_uniform_c2(vals, 0.0, 1.0, q + h)
    fm, d1m, _ = hermite_uniform_c2(vals, 0.0, 1.0, q - h)
    np.testing.assert_allclose((fp - fm) / (2 * h), d1, atol=1e-6)
    np.testing.assert_allclose((d1p - d1m) / (2 * h), d2, atol=1e-5)
    np.testing.assert_allclose(hermite_uniform_c2(vals, 0.0, 1.0, jnp.arange(30.0))[0], vals, atol=1e-12)


def test_hermite_holds_end_values_outside():
    vals = jnp.arange(5.0)
    for interp in (hermite_uniform, hermite_uniform_c2):
        v, d, _ = interp(vals, 0.0, 1.0, jnp.array([-3.0, 10.0]))
        np.testing.assert_allclose(v, [0.0, 4.0])
        np.testing.assert_allclose(d, [0.0, 0.0])


def test_winkler_point_stiffness_matches_beam_deflection():
    # Hetenyi (1946): w0 = P beta / (2 k), beta = (k / (4 EI))^(1/4), infinite beam, point load P
    EI, k, P = RAIL_60E1_BENDING_STIFFNESS, 4.0e7, 1e5
    beta = (k / (4 * EI)) ** 0.25
    w0 = P * beta / (2 * k)
    assert float(winkler_point_stiffness(EI, k)) == pytest.approx(P / w0, rel=1e-12)
    assert float(winkler_foundation_modulus(EI, winkler_point_stiffness(EI, k))) == pytest.approx(k, rel=1e-12)


def test_default_turnout_gauge_spans_the_papers_band(turnout):
    # K&KA 2021, Figure 5: the turnout gauge varies from 1440.5 to 1448.5 mm
    x = turnout.x
    inside = (x >= 0.0) & (x <= 70.0)
    g = np.asarray(turnout.gauge)[inside] * 1000
    assert g.min() == pytest.approx(1440.5, abs=0.05)
    assert g.max() == pytest.approx(1448.5, abs=0.05)
    assert turnout.length >= 60.0
    # stiffer support in the switch and crossing panels, by 1.5-3x (MODEL.md)
    ratio = np.asarray(turnout.stiffness_right) / float(turnout.stiffness_right[0])
    assert 2.5 <= ratio.max() <= 3.0 + 1e-9 and ratio.min() == pytest.approx(1.0)
    # the check rail reduces the clearance to the right at the crossing only
    assert float(turnout.check_clearance_right.min()) == pytest.approx(3e-3)


def test_track_point_is_jittable(turnout):
    tp = jax.jit(lambda t, x: t.at(x))(turnout, jnp.array([0.0, 30.0, 60.5]))
    assert tp.stiffness.shape == (3, 2)
    assert np.all(np.asarray(tp.gauge) > 1.44)


def test_csv_round_trip(tmp_path, turnout):
    path = tmp_path / "turnout.csv"
    turnout.to_csv(path)
    back = Track.from_csv(path)
    assert back.dx == pytest.approx(turnout.dx)
    for field in ("gauge", "alignment", "vertical_right", "stiffness_left", "check_clearance_right"):
        np.testing.assert_allclose(getattr(back, field), getattr(turnout, field), rtol=1e-9, atol=1e-12)


def test_csv_missing_column_is_named(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("x_m,gauge_m\n0,1.435\n1,1.435\n2,1.435\n3,1.435\n")
    with pytest.raises(ValueError, match="missing column.*alignment_m"):
        Track.from_csv(path)


def test_gauge_in_mm_is_rejected():
    with pytest.raises(ValueError, match="gauge is in metres, not mm"):
        Track.straight(50.0, gauge=1435.0)


def test_nonpositive_stiffness_is_rejected(straight):
    with pytest.raises(ValueError, match="'stiffness_left' has a value -1.0 N/m; stiffness must be > 0"):
        Track(**{**{f: getattr(straight, f) for f in straight.__dataclass_fields__}, "stiffness_left": -np.ones(straight.n_samples)})


def test_straight_track_is_the_same_type():
    assert isinstance(Track.straight(100.0), railjax.Turnout)


def test_gauge_change_moves_both_rails_and_the_check_rail(turnout):
    # both rails move apart by dG/2; a check rail moves with the running rail it is fixed to
    dg = 2e-3
    wider = turnout.with_gauge(turnout.gauge + dg)
    has_check = np.asarray(turnout.check_clearance_right) < railjax.track.NO_CHECK_RAIL
    assert has_check.any()
    np.testing.assert_allclose(
        np.asarray(wider.check_clearance_right)[has_check], np.asarray(turnout.check_clearance_right)[has_check] + dg / 2
    )
    np.testing.assert_array_equal(np.asarray(wider.check_clearance_left), np.asarray(turnout.check_clearance_left))


def test_rail_inclination_round_trips_through_csv_and_is_validated(tmp_path):
    base = Track.straight(20.0, dx=1.0, inclination=1 / 40)
    incl = np.where(base.x < 10.0, 1 / 40, 0.0)  # vertical rails from 10 m on
    track = eqx.tree_at(lambda t: t.inclination, base, jnp.asarray(incl))
    path = tmp_path / "inclined.csv"
    track.to_csv(path)
    back = Track.from_csv(path)
    np.testing.assert_allclose(back.inclination, incl, atol=1e-12)
    assert Track.straight(20.0).inclination is None and Track.from_csv(tmp_path / "inclined.csv").at(15.0).inclination == 0.0
    with pytest.raises(ValueError, match="'inclination' has a value 0.2; a rail inclination is a slope in 0..0.1"):
        Track.straight(20.0, inclination=0.2)


@pytest.mark.parametrize("inclined", [False, True], ids=["no inclination field", "inclination field"])
def test_limits_at_equals_the_full_lookup_on_its_fields(turnout, inclined):
    # `limits_at` (the refinement's lookup) must be `at` restricted to the lateral limits: the same
    # values and slopes, including the inclination's, at points between and on the 0.1 m knots
    track = turnout
    if inclined:
        incl = np.where(np.asarray(turnout.x) < 40.0, 1 / 40, 0.0)  # vertical rails from 40 m on
        track = eqx.tree_at(lambda t: t.inclination, turnout, jnp.asarray(incl), is_leaf=lambda v: v is None)
    x = jnp.asarray(np.random.default_rng(3).uniform(float(track.x[0]), float(track.x[-1]), 64))
    full, lim = track.at(x), track.limits_at(x)
    fields = ["gauge", "gauge_slope", "alignment", "alignment_slope", "check_clearance", "check_clearance_slope"]
    fields += ["inclination", "inclination_slope"] if inclined else []
    for name in fields:
        np.testing.assert_array_equal(np.asarray(getattr(lim, name)), np.asarray(getattr(full, name)), err_msg=name)
    assert (lim.inclination is None) == (not inclined)
