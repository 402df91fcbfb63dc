"""Profile tier: S1002 / 60E1 profiles, rigid-wheelset contact tables, ProfileGeometry,
EN 15302 equivalent conicity and `railjax conicity`.

Reference data live in tests/data (see tests/data/SOURCES.md for origin and licence)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import brentq, least_squares
from scipy.spatial import cKDTree

from railjax.contact import (
    ConicalGeometry,
    ProfileGeometry,
    RailProfile,
    WheelProfile,
    contact_table,
    equivalent_conicity,
    rail_60e1,
    s1002,
    two_point_offsets,
)
from railjax.contact._profiles import s1002_height

DATA = Path(__file__).resolve().parent / "data"
ROOT = Path(__file__).resolve().parent.parent
MM = 1e-3


def _csv(name):
    return np.loadtxt(DATA / name, delimiter=",", comments="#", skiprows=2 if name.startswith(("mbench_s", "mbench_u")) else 0)


def _rows(name):
    """Rows of a data CSV as dicts (after the '#' lines and the header)."""
    lines = [ln for ln in (DATA / name).read_text().splitlines() if ln and not ln.startswith("#")]
    keys = lines[0].split(",")
    return [dict(zip(keys, ln.split(","))) for ln in lines[1:]]


@pytest.fixture(scope="session")
def geometry():
    """S1002 on 60E1 1:40, gauges 1425-1460 mm, |u| <= 12 mm (the cached default table)."""
    return ProfileGeometry.default()


# --- profiles -----------------------------------------------------------------------------

def test_s1002_matches_manchester_benchmark_points():
    """S1002 from its sections A-H against the 399 points of the Manchester benchmark wheel
    (eve70a/CONTACT examples/MBench_S1002_v3.prw: y mirrored, z = radius increase): < 0.05 mm."""
    pts = np.array([[float(r["y_mm"]), float(r["z_mm"])] for r in _rows("mbench_s1002_v3.csv")])
    y = -pts[:, 0] * MM  # the file's y grows towards the flange back
    err_exact = np.abs(s1002_height(y) - (-pts[:, 1] * MM))
    wheel = s1002()
    err_sampled = np.abs(np.interp(y, wheel.y, wheel.z) - (-pts[:, 1] * MM))
    assert err_exact.max() < 0.05 * MM and err_sampled.max() < 0.05 * MM


def test_s1002_derived_dimensions():
    """EN 13715 / UIC 510-2 derived dimensions of S1002 (REFERENCES.md): flange height 28.0 mm,
    flange thickness 32.5 mm at 10 mm above the tread datum (measured from the flange back,
    70 mm from the measuring circle), qR 10.8 mm (between the flank points 10 mm above the datum
    and 2 mm below the flange tip), flank angle 70 degrees."""
    w = s1002()
    height = -w.z.min()
    z = lambda y: s1002_height(np.asarray(y))  # noqa: E731
    y10 = brentq(lambda y: z(y) + 10 * MM, -0.045, -0.030)
    y26 = brentq(lambda y: z(y) + 26 * MM, -0.055, -0.040)
    flank = np.degrees(np.arctan(np.max(np.abs(np.gradient(w.z, w.y))[(w.y > -0.0395) & (w.y < -0.0385)])))
    assert height == pytest.approx(28.0 * MM, abs=0.01 * MM)
    assert y10 - w.flange_back == pytest.approx(32.5 * MM, abs=0.02 * MM)
    assert y10 - y26 == pytest.approx(10.8 * MM, abs=0.05 * MM)
    assert flank == pytest.approx(70.0, abs=0.05)


def test_60e1_matches_manchester_benchmark_rail_points():
    """60E1 from its arcs (R300 / R80 / R13, 1:20 flank), inclined 1:40, against the benchmark's
    canted UIC60 (MBench_UIC60_v3.prr, 495 points): only a translation is fitted (the file's
    origin is not the head's); the largest normal distance stays below 0.05 mm. Head width
    72.0 mm (EN 13674-1) at the R13/flank tangent points."""
    pts = np.array([[float(r["y_mm"]), float(r["z_mm"])] for r in _rows("mbench_uic60_v3.csv")]) * MM
    yb, zb = pts[:, 0], -pts[:, 1]  # z up; the file's y points to the field side
    rail = rail_60e1(step=5e-6)
    a = np.arctan(1 / 40)  # leaning towards the track centre: a line across the rail rises outwards
    tree = cKDTree(np.c_[rail.y * np.cos(a) - rail.z * np.sin(a), rail.y * np.sin(a) + rail.z * np.cos(a)])
    sel = zb > -0.030  # the head (the file continues down the web)
    dist = lambda p: tree.query(np.c_[yb[sel] - p[0], zb[sel] - p[1]])[0]  # noqa: E731
    fit = least_squares(dist, [0.0, 0.0], diff_step=1e-3)
    assert dist(fit.x).max() < 0.05 * MM
    flank = rail.z > -0.01431  # above the lower R13 tangent points
    assert rail.y[flank].max() - rail.y[flank].min() == pytest.approx(72.0 * MM, abs=0.05 * MM)


def test_csv_profiles_round_trip_and_validation_errors(tmp_path):
    """Measured profiles from CSV (mm): a good file reads back in m; each bad file gives a
    one-line ValueError naming the file, the row, the value and what is allowed."""
    w = s1002(step=1e-3)
    good = tmp_path / "wheel.csv"
    good.write_text("y_mm,z_mm\n" + "\n".join(f"{a * 1e3:.6f},{b * 1e3:.6f}" for a, b in zip(w.y, w.z)))
    back = WheelProfile.from_csv(good)
    np.testing.assert_allclose(back.z, w.z, atol=1e-9)
    assert back.flange_back == pytest.approx(-0.070)
    assert RailProfile.from_csv(good).y.size == w.y.size

    def fails(text, *fragments):
        p = tmp_path / "bad.csv"
        p.write_text(text)
        with pytest.raises(ValueError) as e:
            WheelProfile.from_csv(p)
        msg = str(e.value)
        assert "\n" not in msg and str(p) in msg
        for f in fragments:
            assert f in msg, msg

    rows = [f"{y:.1f},{0.1 * y:.3f}" for y in range(12)]
    fails("y_mm,z_mm\n" + "\n".join(rows[:5] + ["3.0,0.2"] + rows[5:]), "row 7", "y_mm = 3", "monotone")
    fails("y_mm,z_mm\n" + "\n".join(rows[:4] + ["4.0,nan"] + rows[5:]), "row 6", "z_mm = nan", "finite", "mm")
    fails("y_mm,z_mm\n" + "\n".join(rows[:4] + ["4.0,abc"] + rows[5:]), "row 6", "'abc'", "numbers")
    fails("y_mm,z_mm\n" + "\n".join(rows[:5]), "5 data rows", "at least 10")
    fails("y_mm,z_mm\n" + "\n".join(rows[:4] + ["4.0,9000"] + rows[5:]), "row 6", "9000", "mm")
    with pytest.raises(ValueError, match="no such profile file"):
        RailProfile.from_csv(tmp_path / "missing.csv")


# --- rigid contact -------------------------------------------------------------------------

@pytest.fixture(scope="module")
def manchester():
    """Case A-2.2 of the Manchester contact benchmark and our rigid solution on its y points."""
    ref = _rows("mbench_a22_contact.csv")
    y = np.array([float(r["y_mm"]) for r in ref]) * MM
    table = contact_table(s1002(), rail_60e1(), y, [1.435], 1 / 40)
    return ref, y, table


def test_manchester_benchmark_tread_contact(manchester):
    """Manchester contact benchmark (Shackleton & Iwnicki 2008, case A-2.2: S1002 on UIC60 1:40,
    gauge 1435, A_R 1360), tread contact y = 0, 1.0-4.5, 5.5, 6.0 mm: the wheelset roll against
    the benchmark's prescribed roll (within 5 %), both contact angles and Delta r against
    CONTACT's solution (eve70a/CONTACT mbench_a22_*.ref_out, elastic at 10 kN: within 0.006 rad
    and 0.07 mm). Left out: 0.5 and 5.0 mm, where the contact point jumps (tread -> second
    tread zone, -> flange root) and CONTACT's elastic patch jumps a little earlier."""
    ref, y, t = manchester
    for k, r in enumerate(ref):
        ymm = float(r["y_mm"])
        if ymm in (0.5, 5.0) or ymm > 6.0:
            continue
        roll_ref = -float(r["roll_rad"])  # CONTACT's wheelset moves to its right: our u > 0 mirrored
        if ymm > 0:
            assert t.roll[0, k] == pytest.approx(roll_ref, rel=0.05), ymm
        assert t.gamma[0, k, 0] == pytest.approx(float(r["gamma_flange"]), abs=0.006), ymm
        assert t.gamma[0, k, 1] == pytest.approx(float(r["gamma_other"]), abs=0.006), ymm
        dr_ref = (float(r["zw_flange_mm"]) - float(r["zw_other_mm"])) * MM
        assert t.delta_r_difference[0, k] == pytest.approx(dr_ref, abs=0.07 * MM), ymm


def test_manchester_benchmark_flange_contact(manchester):
    """Same benchmark, flange contact y = 7-10 mm (after the jump to the flange at 6.0-6.5 mm in
    both solutions): roll within 10 %, flange contact angle within 0.035 rad, Delta r within
    0.45 mm (of 18-23 mm). The rigid solution sits a little lower on the flange than CONTACT's
    elastic one (its penetration moves the contact outwards)."""
    ref, y, t = manchester
    for k, r in enumerate(ref):
        ymm = float(r["y_mm"])
        if ymm < 7.0:
            continue
        assert t.roll[0, k] == pytest.approx(-float(r["roll_rad"]), rel=0.10), ymm
        assert t.gamma[0, k, 0] == pytest.approx(float(r["gamma_flange"]), abs=0.035), ymm
        dr_ref = (float(r["zw_flange_mm"]) - float(r["zw_other_mm"])) * MM
        assert t.delta_r_difference[0, k] == pytest.approx(dr_ref, abs=0.45 * MM), ymm
    onset = y[np.argmax(t.gamma[0, :, 0] > 0.8)]
    assert onset == pytest.approx(6.5 * MM)  # first benchmark point on the flange in both


def test_wheel_profiles_in_the_wrong_units_or_frame_and_impossible_gauges_are_named_errors(tmp_path):
    """Mistakes a review made with real files: S1002 written in metres, with its origin at the
    flange back, mirrored; and gauges that leave the S1002 wheelset no flangeway clearance
    (EN 13715 / 13674-1 geometry: at A_R 1360 mm the flange faces are 1425 mm apart, so at
    1400 mm the centred wheelset is in flange contact). Each is a ValueError naming the value."""
    w = s1002(step=5e-4)
    cases = {"metres.csv": (np.c_[w.y, w.z], r"spans 0.13 mm laterally.*in mm.*metres"),
             "flange_back_origin.csv": (np.c_[w.y / MM + 70.0, w.z / MM], r"y from 0 to 130 mm is not allowed.*measuring circle"),
             "mirrored.csv": (np.c_[-w.y[::-1] / MM, w.z[::-1] / MM], r"has no flange.*at y = 55 mm.*mirrored")}
    for name, (rows, message) in cases.items():
        np.savetxt(tmp_path / name, rows, delimiter=",")
        with pytest.raises(ValueError, match=message):
            two_point_offsets(WheelProfile.from_csv(tmp_path / name), rail_60e1(), [1.435])
    with pytest.raises(ValueError, match=r"gauge 1400 mm with flange-back spacing 1360 mm is not allowed.*flange contact when centred"):
        two_point_offsets(w, rail_60e1(step=1e-4), [1.400])
    # a wide flange-back spacing's flange is found beyond the old fixed search limit (1435 mm: 25 mm)
    wide = two_point_offsets(w, rail_60e1(step=1e-4), [1.435], flange_back_spacing=1.300)
    assert 0.030 < wide[0, 0] < 0.040
    # and where it should be: each wheel on its rail (no roll), a flange-back spacing 60 mm smaller
    # moves each flange 30 mm from its rail, so the onset moves by exactly (1360 - 1300) / 2 mm
    rail = rail_60e1(step=1e-4)
    nominal, narrow = (two_point_offsets(w, rail, [1.435], flange_back_spacing=a_r, with_roll=False)[0]
                       for a_r in (1.360, 1.300))
    np.testing.assert_allclose(narrow - nominal, 0.030, atol=2e-6)  # the bisection's tolerance, 1 um, twice


def test_cone_on_knife_edge_rail_reproduces_the_conical_tier():
    """A cone of conicity 0.2 on knife-edge-like rails (20:1 wedges with a 0.05 mm tip) at the
    gauge that puts the tips at +-b. Each wheel on its rail (no roll): Delta r = 2 lambda u and
    gamma = atan(lambda), the conical tier (Wickens 1965; Knothe & Stichel 2017, ch. 5). The
    rigid wheelset with roll adds the roll shift of the contact points, r0 phi: the knife edge
    meets the wheel u + r0 phi from its centred point, so Delta r = 2 lambda (u + r0 phi) with
    phi = Delta r / (2 b): Delta r = 2 lambda u / (1 - lambda r0 / b), phi = lambda u / (b - lambda r0)
    (the conical tier's sigma = 1 is the lambda r0 / b -> 0 limit). The solver knows nothing about cones."""
    lam, b, r0 = 0.2, 0.75, 0.43
    s = np.linspace(-0.070, 0.050, 2401)
    cone = WheelProfile(s, lam * s, -0.070, "cone")
    yr = np.linspace(-0.003, 0.003, 6001)
    c = 1.0e-3  # hyperbolic wedge: asymptotic slope 20, tip radius c / 20 = 0.05 mm
    wedge = RailProfile(yr, -20.0 * (np.sqrt(yr**2 + c**2) - c), "knife")
    tip_to_gauge = np.sqrt((0.014 / 20 + c) ** 2 - c**2)
    gauge = 2 * (b - tip_to_gauge)
    u = np.array([-4.0, -2.0, -0.5, 0.5, 1.0, 3.0, 5.0]) * MM
    conical = ConicalGeometry(conicity=jnp.asarray(lam), contact_angle=jnp.asarray(lam), contact_angle_coefficient=jnp.asarray(0.0),
                              roll_coefficient=jnp.asarray(1.0), half_distance=jnp.asarray(b))(jnp.asarray(u))
    expected = np.asarray(conical.delta_r[:, 0] - conical.delta_r[:, 1])
    t = contact_table(cone, wedge, u, [gauge], 0.0, wheel_step=1e-5, with_roll=False, radius=r0)
    np.testing.assert_allclose(t.delta_r_difference[0], expected, rtol=1e-6)
    np.testing.assert_allclose(t.gamma[0], np.arctan(lam), atol=1e-9)
    t = contact_table(cone, wedge, u, [gauge], 0.0, wheel_step=1e-5, radius=r0)
    np.testing.assert_allclose(t.delta_r_difference[0], expected / (1 - lam * r0 / b), rtol=1e-3)
    np.testing.assert_allclose(t.roll[0], lam * u / (b - lam * r0), rtol=1e-3)
    np.testing.assert_allclose(t.gamma[0], np.arctan(lam), atol=1e-9)


def test_mirror_symmetry_of_the_contact_solution(geometry):
    """u -> -u swaps left and right and reverses the roll (S1002 on 60E1 on both sides), both in
    the raw solver, which solves each u without using the symmetry, and in the interpolant."""
    u = np.array([0.3, 2.0, 4.7, 6.3, 9.0]) * MM
    for G in (1.432, 1.4375):
        p = contact_table(s1002(), rail_60e1(), u, [G])
        m = contact_table(s1002(), rail_60e1(), -u, [G])
        np.testing.assert_allclose(p.delta_r, m.delta_r[..., ::-1], atol=1e-9)
        np.testing.assert_allclose(p.gamma, m.gamma[..., ::-1], atol=1e-6)
        np.testing.assert_allclose(p.roll, -m.roll, atol=1e-9)
        np.testing.assert_allclose(p.centre_height, m.centre_height, atol=1e-9)
        gp, gm = geometry(jnp.asarray(u), G), geometry(jnp.asarray(-u), G)
        np.testing.assert_allclose(gp.gamma, gm.gamma[..., ::-1], atol=1e-9)
        np.testing.assert_allclose(gp.roll, -gm.roll, atol=1e-12)
        np.testing.assert_allclose(gp.contact_lateral, gm.contact_lateral[..., ::-1], atol=1e-12)


# --- ProfileGeometry -----------------------------------------------------------------------

def test_profile_geometry_reproduces_its_table_and_has_the_interface_fields(geometry):
    """Away from the contact jumps the interpolant returns the rigid solution (smoothing and
    interpolation errors < 2 um in Delta r, 1e-3 rad in gamma) and every ContactPoints field,
    with the shapes of the interface: (..., 2) per wheel, (...) per wheelset."""
    u = jnp.asarray([[-2.05, 1.8], [2.5, 3.33]]) * MM
    c = geometry(u, 1.436)
    assert c.delta_r.shape == c.gamma.shape == c.wheel_curvature.shape == c.contact_lateral.shape == (2, 2, 2)
    assert c.roll.shape == c.rise.shape == (2, 2)
    t = contact_table(s1002(), rail_60e1(), np.asarray(u).ravel(), [1.436])
    np.testing.assert_allclose(np.asarray(c.delta_r).reshape(4, 2), t.delta_r[0], atol=2e-6)
    np.testing.assert_allclose(np.asarray(c.gamma).reshape(4, 2), t.gamma[0], atol=1e-3)
    np.testing.assert_allclose(np.asarray(c.roll).ravel(), t.roll[0], atol=2e-6)
    # the 60E1 crown R300 / R80 arcs: convex rail curvature 1/0.3 or 1/0.08 on the tread
    assert np.all(np.asarray(c.rail_curvature) > 3.0)
    assert float(geometry(0.0).rise) == pytest.approx(0.0, abs=1e-6)  # 0 up to the smoothing of the centred jump


def test_tabulated_hertz_shape_gives_the_creep_coefficients_of_the_solved_contact(geometry):
    """The profile tier tabulates each contact's Hertz shape (axis ratio, area factor) instead of
    solving Hertz in every evaluation. Its Kalker creep coefficients equal Hertz-Kalker (Johnson
    1985 eqs. 4.37-4.41, Kalker's Table E.3; both held against Johnson's tables in
    test_contact.py) solved on the interpolated radius and curvatures to 1e-6, and, away from
    the contact jumps, on the unsmoothed rigid contact solution within 2 % (the tables'
    0.25 mm smoothing moves the curvatures)."""
    from railjax.contact import creep_coefficients, hertz_kalker_coefficients
    from railjax.contact._profile_geometry import HERTZ_CURVATURE_FLOOR, NOMINAL_RADIUS

    u = np.array([-2.05, 0.4, 1.8, 3.33]) * MM
    q0, E, nu = 68.7e3, 2.1e11, 0.28
    c = geometry.running(jnp.asarray(u), 1.436)
    got = np.array(creep_coefficients(q0, c.kalker_abscissa, c.hertz_area, E, nu))
    d = geometry(jnp.asarray(u), 1.436)
    solved_here = hertz_kalker_coefficients(
        q0, NOMINAL_RADIUS + d.delta_r, jnp.maximum(d.wheel_curvature + d.rail_curvature, HERTZ_CURVATURE_FLOOR), E, nu)
    np.testing.assert_allclose(got, np.array(solved_here), rtol=1e-6)
    t = contact_table(s1002(), rail_60e1(), u, [1.436])
    curvature = np.maximum(t.wheel_curvature[0] + t.rail_curvature[0], HERTZ_CURVATURE_FLOOR)
    want = np.array(hertz_kalker_coefficients(q0, NOMINAL_RADIUS + t.delta_r[0], curvature, E, nu))
    np.testing.assert_allclose(got, want, rtol=2e-2)


def _flat(geometry):
    """All interpolated fields at (u, G) as one vector (delta_r, gamma, contact_lateral,
    curvatures, roll, rise)."""
    def f(u, G):
        c = geometry(u, G)
        return jnp.concatenate([c.delta_r, c.gamma, c.contact_lateral, c.wheel_curvature * 1e-3,
                                c.rail_curvature * 1e-3, c.roll[None], c.rise[None]])
    return f


def test_profile_geometry_gradients_match_finite_differences(geometry):
    """Forward-mode derivatives of all interpolated functions w.r.t. u and gauge against central
    differences, on and off table nodes (a node query must get the full slope, not half)."""
    f = jax.jit(_flat(geometry))
    jac = jax.jit(jax.jacfwd(_flat(geometry), argnums=(0, 1)))
    # inside cells (C-infinity there) central differences are O(h^2); on a node (1.0 mm, 1.437 m
    # and -2.2 mm, 1.430 m) the interpolant is C1 but not C2, so they are O(h): a smaller h there
    for u0, g0, h, tol in ((3.13e-3, 1.4353, 1e-8, 1e-5), (-4.27e-3, 1.441, 1e-8, 1e-5), (6.05e-3, 1.4356, 1e-8, 1e-5),
                           (1.0e-3, 1.437, 1e-10, 1e-4), (-2.2e-3, 1.430, 1e-10, 1e-4)):
        du, dg = jac(u0, g0)
        fd_u = (f(u0 + h, g0) - f(u0 - h, g0)) / (2 * h)
        fd_g = (f(u0, g0 + h) - f(u0, g0 - h)) / (2 * h)
        np.testing.assert_allclose(du, fd_u, rtol=1e-4, atol=tol * float(jnp.max(jnp.abs(fd_u))))
        np.testing.assert_allclose(dg, fd_g, rtol=1e-4, atol=tol * float(jnp.max(jnp.abs(fd_g))))
    tp = jax.grad(lambda G: geometry.two_point_offset(G)[0])(1.4363)
    fd = (geometry.two_point_offset(1.4363 + 1e-7)[0] - geometry.two_point_offset(1.4363 - 1e-7)[0]) / 2e-7
    assert float(tp) == pytest.approx(float(fd), rel=1e-4)
    assert 0.3 < float(tp) < 0.7  # the onset moves with about half the gauge widening


def test_roll_and_rise_rates_are_the_chain_rule_of_the_interpolated_values(geometry):
    """`running_with_rates` gives the rates of roll and rise from the patch's own derivative:
    they must equal d/dt roll(u(t), G(t)) = (d roll/du) u' + (d roll/dG) G' by central
    differences of the values (chain rule), on and off nodes, and vanish where u is clamped."""
    for u0, g0, ud, gd in ((3.13e-3, 1.4353, 0.21, 0.04), (-2.2e-3, 1.430, -0.35, 0.013), (6.05e-3, 1.4356, 0.05, -0.02)):
        _, (roll_rate, rise_rate) = geometry.running_with_rates(u0, g0, None, ud, gd)
        h = 1e-7
        plus = geometry.motion(u0 + h * ud, g0 + h * gd)
        minus = geometry.motion(u0 - h * ud, g0 - h * gd)
        for rate, p_, m_ in ((roll_rate, plus[0], minus[0]), (rise_rate, plus[1], minus[1])):
            fd = (float(p_) - float(m_)) / (2 * h)
            # rel 1e-4: on a node (-2.2 mm, 1.430 m) the patch is C1, not C2, so the difference is O(h)
            assert float(rate) == pytest.approx(fd, rel=1e-4, abs=1e-14)
    _, (roll_rate, rise_rate) = geometry.running_with_rates(0.5, 1.435, None, 0.3, 0.0)  # beyond the table: held
    assert float(roll_rate) == 0.0 and float(rise_rate) == 0.0


def test_profile_geometry_is_c1_across_the_flange_jump(geometry):
    """Through the jump to the flange (two-point onset ~6.2 mm at 1435 mm) the interpolated
    contact angle rises without overshoot to the flank's angle: its slope is continuous at the
    table nodes (left and right derivatives agree); the rise from tread to flange contact angle
    spans about the stated smoothing width (0.25 mm), not one table step."""
    onset = float(geometry.two_point_offset(1.435)[0])
    nodes = geometry.y_grid[(geometry.y_grid > onset - 1e-3) & (geometry.y_grid < onset + 1e-3)]
    d = jax.jit(jax.grad(lambda u: geometry(u, 1.435).gamma[0]))
    for n in nodes:
        assert float(d(n - 1e-10)) == pytest.approx(float(d(n + 1e-10)), rel=1e-5, abs=1e-2)  # slopes ~1e2-1e4 rad/m
    u = jnp.linspace(onset - 1.5e-3, onset + 1.5e-3, 601)
    g = np.asarray(geometry(u, 1.435).gamma[:, 0])
    peak = int(np.argmax(g))  # past the 70 degree flank the contact climbs the flange tip circle
    assert np.all(np.diff(g[: peak + 1]) >= -1e-9) and g[peak] > 1.1
    rising = g[: peak + 1]
    ramp = np.asarray(u)[: peak + 1][(rising > 0.55) & (rising < 1.1)]  # the jump from ~0.5 rad to the flank
    assert 0.1e-3 < ramp.max() - ramp.min() < 0.6e-3


def test_two_point_offset_against_gauge(geometry):
    """The flange contact begins where u reaches the flangeway clearance plus the climb up the
    flange root: at 1435 mm between the benchmark points 6.0 and 6.5 mm (Manchester benchmark,
    CONTACT), moving by half of any gauge change (the flangeway (G - S_R)/2)."""
    tp = np.asarray(geometry.two_point_offset(jnp.asarray([1.435, 1.445])))
    assert tp.shape == (2, 2)
    assert 6.0 * MM < tp[0, 0] < 6.5 * MM and tp[0, 1] == pytest.approx(tp[0, 0], abs=1e-6)
    assert tp[1, 0] - tp[0, 0] == pytest.approx(5.0 * MM, abs=0.3 * MM)


def test_conical_geometry_fills_the_widened_interface():
    """The conical tier returns the new fields (rise 0, contact points at +-b, the given
    curvature constants) and accepts and ignores gauge and inclination."""
    geo = ConicalGeometry(conicity=jnp.asarray(0.2), contact_angle=jnp.asarray(0.025), contact_angle_coefficient=jnp.asarray(3.0),
                          roll_coefficient=jnp.asarray(1.0), half_distance=jnp.asarray(0.75), rail_curvature=1 / 0.3)
    u = jnp.asarray([1e-3, -2e-3])
    c, c2 = geo(u), geo(u, gauge=1.44, inclination=1 / 20)
    assert c.rise.shape == (2,) and np.all(np.asarray(c.rise) == 0)
    assert c.contact_lateral.shape == (2, 2) and np.all(np.asarray(c.contact_lateral) == 0)
    np.testing.assert_allclose(c.rail_curvature, 1 / 0.3)
    np.testing.assert_allclose(c.wheel_curvature, 0.0)
    np.testing.assert_allclose(c.delta_r, c2.delta_r)


# --- equivalent conicity -------------------------------------------------------------------

def _annex_e(case):
    dr = [(float(r["y_mm"]), float(r["dr_mm"])) for r in _rows("en15302_annexE_dr.csv") if r["case"] == case]
    ref = [tuple(float(r[k]) for k in ("amplitude_mm", "reference", "upper", "lower"))
           for r in _rows("en15302_annexE_reference.csv") if r["case"] == case]
    return np.array(dr) * MM, np.array(ref)


@pytest.mark.parametrize("case", [f"E{i}" for i in range(1, 10)])
def test_en15302_annex_e_reference_delta_r_functions(case):
    """EN 15302 Annex E reference Delta r functions (symmetric E1-E4, asymmetric E5-E9): the
    integral method gives conicities inside the Annex F band +-min(0.05, 0.5 tan gamma_e) of the
    reference at every tabulated amplitude whose motion stays inside the tabulated Delta r
    (criogenox/B_ECC data); symmetric cases agree to 1e-3."""
    dr, ref = _annex_e(case)
    checked = 0
    for amp, lam_ref, upper, lower in ref:
        try:
            lam = equivalent_conicity(dr[:, 1], amp * MM, y=dr[:, 0])
        except ValueError:
            assert amp > 4.5  # only the largest amplitudes of the shifted cases leave the data
            continue
        checked += 1
        assert lower <= lam <= upper, (case, amp, lam, lam_ref)
        if case in ("E1", "E2", "E3", "E4", "E9"):
            assert lam == pytest.approx(lam_ref, abs=1e-3), (case, amp)
    assert checked >= 40


@pytest.mark.parametrize("case,wheel", [("E1", "a"), ("E2", "b"), ("E3", "h"), ("E4", "i")])
def test_en15302_annex_d_reference_profiles(case, wheel):
    """EN 15302 reference profile cases (Annex D profiles, Annex E settings: wheels R-UIC 519-x
    on rail S-UIC 519-A, 920 mm wheels, gauge 1435.16 mm; the rail data are in their laid,
    inclined position, so inclination 0 here; each wheel on its rail without wheelset roll, the
    standard's convention): conicity at 2-4 mm inside the reference band."""
    w = WheelProfile.from_csv(DATA / f"en15302_ruic519{wheel}.csv")
    rail = RailProfile.from_csv(DATA / "en15302_suic519a.csv")
    y = np.arange(-8.0, 8.0001, 0.05) * MM
    t = contact_table(w, rail, y, [1.43516], 0.0, radius=0.46, with_roll=False)
    _, ref = _annex_e(case)
    for amp, lam_ref, upper, lower in ref[np.isin(ref[:, 0], (2.0, 3.0, 4.0))]:
        lam = equivalent_conicity(t.delta_r_difference[0], amp * MM, y=y)
        assert lower <= lam <= upper, (case, amp, lam, lam_ref)


def test_conicity_of_a_cone_is_its_conicity():
    """For Delta r = 2 lambda y the Klingel wavelength gives back lambda at every amplitude."""
    lam = equivalent_conicity(lambda y: 0.3 * y, np.array([1.0, 3.0, 6.0]) * MM)
    np.testing.assert_allclose(lam, 0.15, rtol=1e-6)


def test_s1002_60e1_conicity_against_gauge(geometry):
    """S1002 on 60E1 1:40, 3 mm amplitude: about 0.18 at 1435 mm, rising steeply below 1432 mm,
    a few hundredths above 1440 mm (MODEL.md section 3, orders of magnitude; the 1435 mm value
    as EN 15302 E1-like new-profile pairs, 0.15-0.2)."""
    lam = {g: equivalent_conicity(geometry, 3 * MM, gauge=g / 1000) for g in (1430, 1432, 1435, 1440, 1445)}
    assert 0.15 <= lam[1435] <= 0.20
    assert lam[1432] > lam[1435] and lam[1430] > 2 * lam[1435]
    assert 0.01 <= lam[1440] <= 0.09 and lam[1445] < lam[1440]


# --- CLI and import ------------------------------------------------------------------------

def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    env.setdefault("JAX_PLATFORMS", "cpu")
    return env


def test_cli_conicity_writes_json_and_figure(tmp_path):
    """`railjax conicity` end to end in a fresh interpreter (the console script's `main`): importing
    railjax starts no JAX backend (no import-time computation); conicity.json has one entry per
    gauge (gauge_mm, equivalent_conicity keyed by the amplitude in mm, two_point_contact_y_mm),
    settings and provenance; conicity.png is written. A bad --inclination is a one-line ValueError."""
    out = tmp_path / "con"
    argv = ["conicity", "--wheel", "S1002", "--rail", "60E1", "--inclination", "40",
            "--gauge-mm", "1432", "1435", "1440", "--amplitude-mm", "3", "4", "--out", str(out)]
    code = ("import sys, railjax, railjax.conicity; from jax._src import xla_bridge; "
            "assert not xla_bridge._backends, 'backend started at import'; "
            f"from railjax.cli import main; sys.exit(main({argv!r}))")
    run = subprocess.run([sys.executable, "-c", code], env=_env(), capture_output=True, text=True, timeout=180)
    assert run.returncode == 0, run.stderr
    doc = json.loads((out / "conicity.json").read_text())
    assert [r["gauge_mm"] for r in doc["results"]] == [1432.0, 1435.0, 1440.0]
    for r in doc["results"]:
        assert set(r) == {"gauge_mm", "equivalent_conicity", "two_point_contact_y_mm", "two_point_contact_y_mm_by_side"}
        assert set(r["equivalent_conicity"]) == {"3", "4"}
        sides = r["two_point_contact_y_mm_by_side"]
        assert set(sides) == {"left", "right"}
        assert isinstance(r["two_point_contact_y_mm"], float)
        assert r["two_point_contact_y_mm"] == min(sides.values())
        assert sides["left"] == pytest.approx(sides["right"], abs=1e-6)  # S1002 on 60E1: a symmetric pair
    # narrower gauge, the flange nearer (the wheel's flange root reaches the rail sooner)
    onsets = [r["two_point_contact_y_mm"] for r in doc["results"]]
    assert onsets[0] < onsets[1] < onsets[2]
    assert 0.15 < doc["results"][1]["equivalent_conicity"]["3"] < 0.2
    assert doc["settings"]["inclination"] == "1:40" and "railjax_version" in doc["provenance"]
    assert (out / "conicity.png").stat().st_size > 1000
    from railjax.cli import _parser
    from railjax.conicity import run_conicity

    bad = _parser().parse_args(argv[:6] + ["30"] + argv[7:])
    with pytest.raises(ValueError, match=r"^--inclination 30 is not allowed; use 40 \(1:40\), 20 \(1:20\) or 0"):
        run_conicity(bad)
