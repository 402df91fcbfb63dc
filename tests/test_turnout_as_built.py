"""The default turnout as built through the public interface: `VehicleDynamics.build`,
`simulate` and `monte_carlo` with `rails=...` (vehicle/_section_contact.py `resolve_rails`).

References:
  * the sections' own contact model, `SectionsContact` given to `VehicleDynamics` directly
    (tests/test_section_dynamics.py): the public path must be the same model;
  * the rigid rise of the S1002 wheel along the built crossing (`SectionContact.rise`,
    tests/test_turnout_sections.py: centred, +1.02 mm on the wing rail, -0.54 mm at the transfer
    to the nose, a dip of 1.56 mm) for the wheelset's rise rolled slowly over it, within the
    change of its elastic approaches (Hertz, Johnson 1985 eq. 4.40, and the rail spring);
  * `Turnout.default()` itself, for the as-built track's fields.
"""

from __future__ import annotations

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import railjax
from railjax.contact import s1002
from railjax.contact._hertz import reduced_modulus
from railjax.vehicle._dynamics import _sides
from railjax.contact._section_table import SectionPatchTable
from railjax.contact._sections_contact import SectionContact
from railjax.simulate import SolverOptions, _simulate
from railjax.track import NO_CHECK_RAIL
from railjax.track._sections import SectionRail
from railjax.track._turnout_sections import DEFAULT_TURNOUT_SECTIONS, default_turnout_sections
from railjax.vehicle import VehicleDynamics
from railjax.vehicle._section_contact import SectionsContact

jax.config.update("jax_enable_x64", True)

NOSE = DEFAULT_TURNOUT_SECTIONS["crossing_nose"]
PANEL = (59.4, 62.6)  # m: the crossing's varying stations (from the plain rail before the knuckle to plain after the nose)
PANEL_GRID = dict(x_range=PANEL, d_range=(-0.010, 0.012), d_step=5e-4, roll_max=0.006, roll_step=3e-3, along_x=False)


@pytest.fixture(scope="module")
def built():
    return default_turnout_sections()


@pytest.fixture(scope="module")
def panel(built):
    """The built default turnout's crossing panel (its stations within PANEL, a coarser node grid
    than the default's: the test's cost), the left rail plain over the panel, the check rail."""
    plain = built.left.profiles[0]
    left = SectionRail.placed_like_plain(list(PANEL), (plain, plain), plain, name="left rail",
                                         inclination=DEFAULT_TURNOUT_SECTIONS["inclination"])
    vehicle = railjax.Vehicle.default("wheelset")
    return SectionPatchTable.build(left, built.right, check_left=built.left_check, radius=float(vehicle.wheel_radius),
                                   half_distance=float(vehicle.contact_half_distance), **PANEL_GRID)


def _straight(x_start=59.3, length=2.5):
    """Tangent track at the nominal gauge over the crossing: the sections' geometry alone (d = 0 at u = 0)."""
    return railjax.Track.straight(length, x_start=x_start, dx=0.05)


def test_as_built_track_leaves_out_only_the_dip_and_the_check_rail_field():
    """`Turnout.default(as_built=True)`: the default's gauge, alignment, stiffness, damping and
    landmarks bit for bit; no synthetic crossing dip (vertical_right 0) and no check-rail field
    (the sections carry both); `Turnout.default()` keeps its dip (1 mm) and 3 mm check rail."""
    plain, built = railjax.Turnout.default(), railjax.Turnout.default(as_built=True)
    for f in ("gauge", "alignment", "vertical_left", "stiffness_left", "stiffness_right", "check_clearance_left", "damping"):
        np.testing.assert_array_equal(np.asarray(getattr(built, f)), np.asarray(getattr(plain, f)), err_msg=f)
    assert built.landmarks == plain.landmarks and built.x_start == plain.x_start and built.dx == plain.dx
    assert np.all(np.asarray(built.vertical_right) == 0.0)
    assert np.all(np.asarray(built.check_clearance_right) == NO_CHECK_RAIL)
    assert np.asarray(plain.vertical_right).min() == pytest.approx(-1.0e-3)
    assert np.asarray(plain.check_clearance_right).min() == pytest.approx(3.0e-3)


def test_public_path_equals_the_direct_sections_contact(panel):
    """`VehicleDynamics.build(..., contact="multipoint", rails=table)` is `SectionsContact(table)`
    given to the dynamics directly (tests/test_section_dynamics.py's path): the same right-hand
    side bit for bit, the same Omega margins (`SectionsContact.side_margins`), and the margins'
    rates (the Monte Carlo's refinement signal) equal to the forward-mode derivative of the
    margins along (1, dq/dt)."""
    vehicle = railjax.Vehicle.default("wheelset")
    track = railjax.Turnout.default(as_built=True)
    pub = VehicleDynamics.build(vehicle, track, 50.0, contact="multipoint", rails=panel, x0=60.9)
    direct = eqx.tree_at(lambda d: d.model, VehicleDynamics.build(vehicle, track, 50.0, contact="conical", x0=60.9),
                         SectionsContact(panel))
    assert isinstance(pub.model, SectionsContact) and pub.contact == "sections" and pub.patches is panel
    lay = pub.layout
    n = lay.n_dof
    y = np.zeros(pub.state_size)
    for name, value in (("y", 1.5e-3), ("yaw", 1e-3), ("roll", -2e-4), ("z", 1e-5)):
        y[lay.dof_index("wheelset 1", name)] = value
    y[n + lay.dof_index("wheelset 1", "y")] = 0.02
    y = jnp.asarray(y)
    @eqx.filter_jit
    def evaluate(d, t, y):
        m, r = d.side_margins_and_rates(t, y)
        jvp = jax.jvp(lambda tt, q: d.side_margins(tt, q), (t, y[:n]), (jnp.ones(()), y[n:2 * n]))
        x_ws = d.position_at(t) + d.body_x_offsets()[lay.wheelsets]
        tp = d.track.at(x_ws)
        onset, check = d.model.side_limits(d, tp, x_ws)  # the sections' limits along x, not the Track's
        u = y[np.array([lay.dof_index(lay.bodies[w].name, "y") for w in lay.wheelsets])] - tp.alignment
        own = _sides(onset, check, u)
        return d(t, y), own, jvp, m, r

    t = jnp.asarray(0.004)
    rhs, own, (margins, slope), m, r = evaluate(pub, t, y)
    np.testing.assert_array_equal(np.asarray(rhs), np.asarray(eqx.filter_jit(lambda d, t, y: d(t, y))(direct, t, y)))
    np.testing.assert_array_equal(np.asarray(margins), np.asarray(own))
    np.testing.assert_allclose(np.asarray(m), np.asarray(margins), rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.asarray(r), np.asarray(slope), rtol=1e-9, atol=1e-12)


@pytest.mark.slow
def test_wheelset_over_the_built_crossing_dips_as_its_geometry(panel, built):
    """A wheelset rolled at 10 km/h (quasi-statically: its bounce on the rail springs is some
    50 Hz, the dip some 1 m long, 0.4 s) from 59.3 m (plain rail, ahead of the knuckle) along the built crossing at the nominal gauge, through
    `simulate(..., contact="multipoint", rails=table)`: the solver finishes, all finite; its rise
    against its start on the plain rail follows the rigid centre rise (the mean of the two wheels'
    touch heights at the wheelset's lateral displacement and roll; the right wheel's own dip 1.56 mm,
    tests/test_turnout_sections.py) within the change of the wheels' elastic approaches and rail
    deflections against the plain rail's (their sum halved, as the centre takes half of each
    wheel's) and 5 um (the table's interpolation between its nodes and stations, and the 10 km/h
    run's own dynamics)."""
    vehicle = railjax.Vehicle.default("wheelset")
    track = _straight()
    speed = 10 / 3.6
    traj = railjax.simulate(vehicle, track, speed, contact="multipoint", rails=panel, n_save=126)
    assert traj.message == "ok"
    assert np.all(np.isfinite(np.asarray(traj.wheel_loads))) and np.all(np.isfinite(np.asarray(traj.wheel_lateral)))
    dyn = VehicleDynamics.build(vehicle, track, speed, contact="multipoint", rails=panel)
    lay = dyn.layout
    iz, ir = lay.dof_index("wheelset 1", "z"), lay.dof_index("wheelset 1", "roll")
    x = np.asarray(traj.wheelset_x)[:, 0]
    z, roll = np.asarray(traj.state)[:, iz], np.asarray(traj.state)[:, ir]
    contact = eqx.filter_jit(jax.vmap(lambda t, y: dyn.model.patch_contact(dyn, t, y), in_axes=(0, 0)))(traj.t, traj.state)
    e_star = reduced_modulus(vehicle.youngs_modulus, vehicle.poisson_ratio)
    normal = np.maximum(np.asarray(contact.normal)[:, 0], 0.0)  # (T, 2, P)
    kap, ang = np.asarray(contact.patches.approach_factor)[:, 0], np.asarray(contact.patches.angle)[:, 0]
    delta = (kap * (normal / float(e_star)) ** (2 / 3) / np.cos(ang)).max(-1)  # (T, 2): each wheel's approach
    w = np.asarray(contact.rail_deflection)[:, 0]
    rigid = [SectionContact.build(r, s1002(), radius=float(vehicle.wheel_radius)) for r in (built.left, built.right)]
    u = np.asarray(traj.wheelset_y)[:, 0]  # each wheel towards its rail: d = s_j u (the nominal gauge)
    k0 = 0  # the start: plain rail
    h0 = [r.height(float(x[k0]), [s * float(u[k0])], [s * float(roll[k0])])[0] for r, s in zip(rigid, (1, -1))]
    rise_right, rows = [], []
    for k in range(len(x)):
        h = [r.height(float(x[k]), [s * float(u[k])], [s * float(roll[k])])[0] - hh for r, hh, s in zip(rigid, h0, (1, -1))]
        rise = 0.5 * (h[0] + h[1])
        allowed = 0.5 * (np.abs(delta[k] - delta[k0]).sum() + np.abs(w[k] - w[k0]).sum()) + 5e-6
        rows.append((x[k], z[k] - z[k0], rise, allowed))
        rise_right.append(rigid[1].rise(float(x[k]), np.array([0.0]))[0])
    rows = np.array(rows)
    bad = np.abs(rows[:, 1] - rows[:, 2]) > rows[:, 3]
    assert not bad.any(), rows[bad][:5]
    # the right wheel's rigid dip from its peak on the wing rail to its low at the transfer: the built design's 1.56 mm
    r = np.array(rise_right)
    k_peak = int(np.argmax(np.where(x < NOSE + 0.2, r, -np.inf)))
    dip = r[k_peak] - r[k_peak:][x[k_peak:] < 61.2].min()
    assert dip == pytest.approx(1.56e-3, abs=0.03e-3), dip
    centre = rows[:, 1]
    centre_dip = centre[k_peak] - centre[k_peak:][x[k_peak:] < 61.2].min()
    assert centre_dip == pytest.approx(0.5 * dip, abs=float(rows[:, 3].max()) * 2), (centre_dip, dip)


def test_named_errors_for_bad_rails():
    """Rails on a tier without patches, an unknown name, the default's rails on the track with the
    synthetic dip, a wrong type, a profile beside rails; the CLI's one-line errors."""
    from railjax import cli

    vehicle = railjax.Vehicle.default("wheelset")
    built_track = railjax.Turnout.default(as_built=True)
    with pytest.raises(ValueError, match=r"rails are not allowed with contact = 'profile'"):
        VehicleDynamics.build(vehicle, built_track, 50.0, contact="profile", rails="default")
    with pytest.raises(ValueError, match=r"rails = 'defualt': no such file or folder; give 'default', 'uk_crossing'"):
        VehicleDynamics.build(vehicle, built_track, 50.0, contact="multipoint", rails="defualt")
    with pytest.raises(ValueError, match=r"rails = 'default' is not allowed on Turnout.default\(\), whose synthetic "
                                         r"crossing dip .* use Turnout.default\(as_built=True\)"):
        VehicleDynamics.build(vehicle, railjax.Turnout.default(), 50.0, contact="multipoint", rails="default")
    with pytest.raises(TypeError, match=r"rails must be one of \('default', 'uk_crossing'\)"):
        VehicleDynamics.build(vehicle, built_track, 50.0, contact="multipoint", rails=42)
    with pytest.raises(ValueError, match=r"profile is not allowed with rails"):
        VehicleDynamics.build(vehicle, built_track, 50.0, contact="multipoint", rails="default",
                              profile=railjax.contact.ProfileGeometry.default())
    with pytest.raises(ValueError, match=r"rails are not allowed with contact = 'conical'"):
        railjax.monte_carlo(vehicle, built_track, [50.0], 2, jax.random.key(0), contact="conical", rails="default")
    for argv, message in (
        (["simulate", "--speed-kmh", "200", "--rails", "default", "--out", "o"],
         "railjax: --rails default is not allowed with --contact conical; the rails as cross-sections run on the "
         "multi-point tier's patches: add --contact multipoint."),
        (["sts", "--rails", "nowhere", "--contact", "multipoint", "--out", "o"],
         "railjax: --rails 'nowhere': no such file or folder; give default, uk_crossing, a folder in the S&C "
         "benchmark's layout (SectionPosition<Name>.txt) or a CONTACT slices file (.slcs)."),
        (["critical-speed", "--rails", "default"],
         "railjax: --rails default is not supported by critical-speed (it runs on ideal tangent track, plain "
         "S1002 / 60E1 or the conicity); the rails as cross-sections are taken by simulate and sts."),
    ):
        with pytest.raises(SystemExit) as info:
            cli.main(argv + ["--quiet"] if argv[0] != "critical-speed" else argv)
        assert str(info.value) == message


@pytest.mark.slow
def test_monte_carlo_on_the_built_crossing(panel):
    """`monte_carlo(..., rails=table)`: the wheelset over the built crossing panel, a few gauge
    realisations: every run ok, finite margins; the frozen-trajectory diagnostic computed; the
    margins to the running rails are the sections' flank onsets (no flank contact of a wheelset
    guided on the nominal gauge at 100 km/h: positive), the check-rail margins reported beside them."""
    vehicle = railjax.Vehicle.default("wheelset")
    track = _straight(x_start=57.0, length=8.0)
    gen = railjax.IndependentNormalGauge(std=1.0e-3, region=(58.0, 64.0))
    r = railjax.monte_carlo(vehicle, track, [100 / 3.6], 4, jax.random.key(0), contact="multipoint", rails=panel,
                            generator=gen, progress=False, keep_traces=False, batch_size=4)
    assert np.all(r.status == 0) and np.all(np.isfinite(r.min_margin))
    assert np.all(r.min_running_margin > 0) and r.min_check_margin.shape == (1, 4)
    assert 0.0 <= r.frozen_trajectory(0)["p_frozen_trajectory"] <= 1.0
    assert r.settings["rails"] == panel.description
