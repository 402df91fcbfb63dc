"""Multi-point contact tier: patches against CONTACT's exact solution, static balance, gauge, symmetry.

References:
  * CONTACT (E. Vollebregt, github eve70a/CONTACT, `examples/mbench_a22_left|right.ref_out`):
    its exact solution of the Manchester contact benchmark, case A-2.2 (Shackleton & Iwnicki,
    VSD 46, 2008): S1002 on UIC60 (the rail file already canted 1:40), 21 lateral positions
    0-10 mm, yaw 2.4 mrad per mm, 10 kN per wheel, V = 2 m/s, mu = 0.3, G = 82 GPa, nu = 0.28;
    numbers in tests/data/contact_reference/ (tests/_contact_reference.py).
  * A static load balance: a coach at rest carries its weight equally on its eight wheels.
  * Geometry: a gauge deviation moves each rail by half of it (MODEL.md section 5).
"""

from __future__ import annotations

from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import _contact_reference as reference
import railjax
from railjax.contact import read_rail_profile, read_wheel_profile
from railjax.contact._patches import PatchTable, quasi_static_wheelset
from railjax.vehicle._dynamics import VehicleDynamics

BENCHMARK = Path(__file__).resolve().parent / "data"  # the benchmark's profile files (tests/data/SOURCES.md)
SHEAR, POISSON = 82e9, 0.28


def _a22(law):
    """railjax's patches on the benchmark's profiles, each case solved as CONTACT poses it
    (each wheel carries 10 kN; the wheelset spins at CONTACT's prescribed rate); the mirrored
    reference (wheelset displaced to the left, the left wheel flanging from 6.5 mm). The table's
    reference load and material are the benchmark's (`PatchTable.build`)."""
    wheel = read_wheel_profile(BENCHMARK / "MBench_S1002_v3.prw")
    rail = read_rail_profile(BENCHMARK / "MBench_UIC60_v3.prr")
    table = _a22_table(wheel, rail)
    wheels = reference.mirror(reference.a22_wheels())
    patches = reference.mirror(reference.a22_patches())
    cases = np.unique(wheels["case"])

    def pick(col, case, side="left"):
        return wheels[col][(wheels["case"] == case) & (wheels["wheel"] == side)][0]

    y = np.array([pick("y_mm", c) for c in cases]) * 1e-3
    yaw = np.array([pick("yaw_rad", c) for c in cases])
    spin = np.abs([pick("wheelset_spin_rad_s", c) for c in cases])
    eq = jax.jit(lambda y, yaw, spin: quasi_static_wheelset(
        table, y, yaw, speed=2.0, spin=spin, youngs_modulus=2 * SHEAR * (1 + POISSON), poisson_ratio=POISSON,
        friction=0.3, creep_law=law, wheel_loads=(1e4, 1e4)))(y, yaw, spin)
    on_rail = -np.asarray(eq.contact.force)
    ref = np.array([[[pick(f"f{k}_on_rail_n", c, side) for k in "xyz"] for side in ("left", "right")] for c in cases])
    ref_patch = [[patches["y_rail_mm"][(patches["case"] == c) & (patches["wheel"] == side)] for side in ("left", "right")]
                 for c in cases]
    flange = np.zeros((len(cases), 2), bool)
    flange[:, 0] = y >= 0.0065 - 1e-9  # CONTACT's flange contact: the flanging wheel from 6.5 mm
    tol = np.where(flange, 0.15, 0.10)[..., None]
    err = np.abs(on_rail[..., :2] - ref[..., :2])
    within = np.all(err <= np.maximum(tol * np.abs(ref[..., :2]), 150.0), axis=-1)
    return dict(y=y, eq=eq, on_rail=on_rail, ref=ref, ref_patch=ref_patch, flange=flange, within=within)


_TABLES = {}


def _a22_table(wheel, rail):
    if not _TABLES:
        _TABLES["a22"] = PatchTable.build(wheel, rail, inclination=0.0, radius=0.46, nominal_gauge=1.435,
                                          flange_back_spacing=1.36, reference_load=1e4,
                                          youngs_modulus=2 * SHEAR * (1 + POISSON), poisson_ratio=POISSON)
    return _TABLES["a22"]


@pytest.fixture(scope="module")
def a22():
    return _a22("vermeulen_johnson")


@pytest.fixture(scope="module")
def a22_fastsim():
    return _a22("fastsim")


def _misses(case):
    return sorted((round(float(case["y"][i]) * 1e3, 1), ("left", "right")[j]) for i, j in zip(*np.nonzero(~case["within"])))


def test_a22_cases_are_solved_with_each_wheel_carrying_its_load(a22):
    assert float(np.max(a22["eq"].residual)) < 1e-3  # N, of 10 kN
    np.testing.assert_allclose(a22["on_rail"][..., 2], -1e4, atol=1e-3)


def test_a22_patch_positions_on_the_rail_against_contact(a22):
    """Every CONTACT patch has a loaded railjax patch within 1 mm on the rail profile, except the
    two most nearly conformal tread cases (|y| < 1 mm, where S1002 on UIC60 has several gap
    minima within the elastic approach: railjax is 1.1 and 2.3 mm off there, stated in
    docs/model.md)."""
    normal = np.asarray(a22["eq"].contact.normal)
    y_rail = np.asarray(a22["eq"].contact.patches.rail_coordinate) * 1e3
    worst = []
    for i, y in enumerate(a22["y"]):
        for j in range(2):
            mine = y_rail[i, j][normal[i, j] > 0.05 * normal[i, j].sum()]
            for r in a22["ref_patch"][i][j]:
                worst.append((abs(y) < 1e-3, float(np.min(np.abs(mine - r)))))
    far = [d for conformal, d in worst if not conformal]
    near = [d for conformal, d in worst if conformal]
    assert max(far) < 1.0, max(far)
    assert max(near) < 2.5, max(near)


def test_a22_forces_on_the_rails_against_contact(a22):
    """Total longitudinal and lateral force of each wheel on its rail, Vermeulen-Johnson: the
    median error over the tread wheels (34) and the flange wheels (8), against CONTACT's exact
    solution (errors relative to max(|F|, 150 N)). Measured: F_y 0.8 % tread (largest 102 %, at
    y = 5 mm, where the tread and the flange root share the load), 1.3 % flange (largest 2 %);
    F_x 6.3 % tread (largest 13 %), 12.7 % flange (largest 16 %: the law's saturation has no
    spin, the flange's is 1.9 1/m). The law misses the tolerance on 3 of the 42 wheels (y = 5,
    6.5 and 7 mm on the flanging side); FASTSIM holds it on all (below)."""
    err = np.abs(a22["on_rail"] - a22["ref"]) / np.maximum(np.abs(a22["ref"]), 150.0)
    tread, flange = err[~a22["flange"]], err[a22["flange"]]
    assert np.median(tread[:, 1]) < 0.02 and np.median(flange[:, 1]) < 0.04
    assert np.median(tread[:, 0]) < 0.10 and np.median(flange[:, 0]) < 0.16


def test_a22_fastsim_holds_the_benchmark_tolerance_on_all_42_wheels(a22_fastsim):
    """FASTSIM (Kalker 1982), the law for the flange's large spin: total F_x and F_y of each
    wheel on its rail within 10 % (tread) / 15 % (flange) of CONTACT or 150 N on all 42 wheels
    (issue 26's criterion). The closest: y = 5 mm on the flanging side, F_y -8 N against
    CONTACT's 132 N, where the flange root (8.2 kN) and the tread (1.4 kN), 10 mm apart, share
    the wheel's load; the share is set by the patches' elastic interaction (Boussinesq, the
    flange root's load taking 2.3 um of the tread's approach, `_patches._interaction`: without
    it the tread carried 1.76 kN and F_y was -74 N, outside). The centred conformal tread:
    F_x 11 N against CONTACT's 0.3 N (the strip-weighted rolling radius, `contact/_patches.py`;
    with the region's mean radius it was 199 N). Medians over the 34 tread / 8 flange wheels:
    F_x 6.9 % / 7.7 %, F_y 0.9 % / 0.5 %; the largest tread F_x error 15 %."""
    assert _misses(a22_fastsim) == []
    err = np.abs(a22_fastsim["on_rail"] - a22_fastsim["ref"]) / np.maximum(np.abs(a22_fastsim["ref"]), 150.0)
    tread, flange = err[~a22_fastsim["flange"]], err[a22_fastsim["flange"]]
    assert np.median(tread[:, 0]) < 0.08 and np.median(flange[:, 0]) < 0.09
    assert np.median(tread[:, 1]) < 0.01 and np.median(flange[:, 1]) < 0.01
    assert np.max(tread[:, 0]) < 0.20
    assert np.max(flange[:, :2]) < 0.11


def test_the_patches_interaction_against_the_surface_displacement_outside_a_hertz_contact():
    """The influence coefficient of one patch's load on another's approach (`_interaction`)
    against the exact surface displacement of an elastic half-space under a Hertz pressure
    p0 (1 - r^2 / a^2)^(1/2) on a circle of radius a (Johnson 1985, sec. 3.4, eq. 3.41:
    pi p0 (2 a^2 - r^2) / (4 a) inside, p0 / (2 a) [(2 a^2 - r^2) asin(a / r) + r a (1 - a^2 / r^2)^(1/2)]
    outside, times (1 - nu^2) / E for each body): both bodies yielding for two patches on one rail,
    the wheel alone for two rail bodies. Exact at the centre (its regularisation); 4.8 % low at
    r = 2a, 0.8 % at 5a, 0.2 % at 10a (Boussinesq's far field); A-2.2's y = 5 mm has r / a = 6."""
    from railjax.contact._patches import _interaction

    e, nu, load, a = 2.1e11, 0.28, 1e4, 3e-3
    e_star = e / (2 * (1 - nu ** 2))
    p0 = 3 * load / (2 * np.pi * a * a)

    def johnson(r):  # one body
        if r <= a:
            return (1 - nu ** 2) * np.pi * p0 * (2 * a * a - r * r) / (4 * a * e)
        return (1 - nu ** 2) * p0 / (2 * a * e) * ((2 * a * a - r * r) * np.arcsin(a / r) + r * a * np.sqrt(1 - (a / r) ** 2))

    for bodies, yielding in (((0, 0), 2), ((0, 1), 1)):
        for ratio, tol in ((0.0, 1e-12), (2.0, 0.05), (5.0, 0.008), (10.0, 0.002)):
            r = ratio * a
            coefficient = _interaction(bodies, jnp.zeros(2), jnp.asarray([0.0, r]), jnp.zeros(2), jnp.full(2, a * a), e_star)
            assert float(coefficient[0, 0]) == 0.0
            got = float(coefficient[0, 1]) * load
            assert abs(got / (yielding * johnson(r)) - 1) < tol, (bodies, ratio, got, yielding * johnson(r))


def test_the_interactions_small_systems_against_numpy():
    """The unrolled elimination of the patches' interaction (`_patches._eliminate`, on lists of
    the patches' arrays) against LAPACK's (numpy.linalg.solve) on a batch of the systems it
    meets: the identity plus off-diagonal couplings summing to at most 0.6 per row, P = 2 (a
    plain rail's tread and flange) and 6."""
    from railjax.contact._patches import _eliminate

    rng = np.random.default_rng(0)
    for p in (2, 6):
        m = np.eye(p) + rng.uniform(0.0, 0.6 / (p - 1), (50, p, p)) * (1 - np.eye(p))
        b = rng.normal(size=(50, p))
        rows = [[jnp.asarray(m[:, i, j]) for j in range(p)] for i in range(p)]
        x = np.stack([np.asarray(v) for v in _eliminate(rows, [jnp.asarray(b[:, i]) for i in range(p)])], axis=-1)
        np.testing.assert_allclose(x, np.linalg.solve(m, b[..., None])[..., 0], rtol=1e-12, atol=1e-12)


def test_the_linear_laws_vertical_force_polynomial_equals_the_creep_law():
    """`_patches._linear_vertical`, the normal solve's vertical force of a patch under Kalker's
    linear law as c s^(3/2) + alpha s of its scaled approach s, against the same force from the
    creep law itself (`_tangential`, linear: Kalker's f22, f23 of the patch's ellipse at its
    load, N cos(theta) + side F_e sin(theta)), on tread and flange patches of both sides from
    the table (flange: sin(theta) ~ 0.9, where the creep force's vertical share is a third of
    the normal force's) at loads from a few N to 150 kN, and at s = 0 (a patch that opens)."""
    from railjax.contact._creep import Creepages
    from railjax.contact._hertz import reduced_modulus
    from railjax.contact._kalker import pow15
    from railjax.contact._patches import PatchTable, _linear_vertical, _tangential

    table = PatchTable.default()
    d = jnp.asarray([[0.0, -0.004], [0.0062, 0.0085]])  # tread-only; the flange root and flank loaded
    phi = jnp.asarray([[0.0, 0.001], [-0.002, 0.004]])
    pts = table(d, phi)
    side = jnp.asarray([1.0, -1.0])[:, None]
    rng = np.random.default_rng(1)
    creep = Creepages(*(jnp.asarray(rng.normal(scale=sc, size=pts.angle.shape)) for sc in (2e-3, 3e-3, 0.5)))
    e, nu = 2.1e11, 0.28
    e_star = reduced_modulus(e, nu)
    c, alpha = _linear_vertical(jnp.cos(pts.angle), jnp.sin(pts.angle), side, pts, creep, e, nu, None)
    for load in (0.0, 5.0, 1e4, 6.9e4, 1.5e5):
        scaled = jnp.full(pts.angle.shape, (load / float(e_star)) ** (2.0 / 3.0))
        normal = e_star * pow15(scaled)
        f, _ = _tangential(normal, scaled, creep, pts, e, nu, 0.3, "linear")
        expected = normal * jnp.cos(pts.angle) + side * f.lateral * jnp.sin(pts.angle)
        np.testing.assert_allclose(np.asarray(c * pow15(scaled) + alpha * scaled), np.asarray(expected),
                                   rtol=1e-12, atol=1e-9)


# --------------------------------------------------------------------------------------------
# the tier in the equations of motion
# --------------------------------------------------------------------------------------------

_evaluate = eqx.filter_jit(lambda dyn, t, y: dyn.evaluate(t, y))


@pytest.fixture(scope="module")
def coach():
    vehicle = railjax.Vehicle.default("coach")
    return VehicleDynamics.build(vehicle, railjax.Track.straight(200.0), 50.0, contact="multipoint")


def test_coach_at_rest_carries_its_weight_equally_on_its_eight_wheels(coach):
    """Static load balance: 56 t of coach (body, two bogies, four wheelsets) over eight wheels,
    Q0 = m g / 8 on each, and no wheelset accelerates: to 1e-4 (the centred tread's spin creep
    force, +-354 N laterally, has a vertical share of 1.6 N that the static reference height,
    `VehicleDynamics.reference_height`, leaves out: 0.002 m/s^2 on each wheelset)."""
    v = coach.vehicle
    assert coach.n_dof == 31  # the paper's 27 and each wheelset's roll
    f, state = _evaluate(coach, 0.0, jnp.zeros(2 * coach.n_dof))
    total = float(v.body_mass + 2 * v.bogie_mass + 4 * v.wheelset_mass) * float(v.gravity)
    np.testing.assert_allclose(np.asarray(state.normal_load), total / 8, rtol=1e-4)
    np.testing.assert_allclose(np.asarray(state.wheel_lateral), np.asarray(state.wheel_lateral)[:, ::-1] * -1, atol=1e-6)
    assert float(jnp.max(jnp.abs(f[coach.n_dof:]))) < 0.01  # m/s^2 or rad/s^2


def test_mirrored_state_gives_mirrored_forces(coach):
    """Mirror symmetry of the assembled tier: (u, yaw, roll) -> -(u, yaw, roll) swaps the wheels
    and turns every lateral force."""
    lay = coach.layout
    n = coach.n_dof
    y = jnp.zeros(2 * n)
    for name, value in (("y", 0.0068), ("yaw", 0.004), ("roll", 0.002)):
        y = y.at[lay.dof_index("wheelset 1", name)].set(value)
    y = y.at[n + lay.dof_index("wheelset 1", "y")].set(0.05)
    f, a = _evaluate(coach, 0.0, y)
    g, b = _evaluate(coach, 0.0, -y)
    np.testing.assert_allclose(np.asarray(b.normal_load), np.asarray(a.normal_load)[:, ::-1], rtol=1e-9)
    np.testing.assert_allclose(np.asarray(b.wheel_lateral), -np.asarray(a.wheel_lateral)[:, ::-1], rtol=1e-9, atol=1e-6)
    assert float(np.max(np.asarray(a.normal_load))) > 1.2 * float(coach.vehicle.static_wheel_load)  # flange contact


def test_a_gauge_deviation_moves_each_rail_by_half_of_it():
    """On a track 2 mm wider, a wheelset 1 mm further to the left has its left wheel where it
    was on the nominal gauge relative to the left rail: the same patches and forces (no blending
    between gauge nodes), to 1e-4 of the wheel load, the share of the axle's spin: the free wheelset spins so that
    both wheels' longitudinal creep forces put no torque on it, and the right wheel has moved
    2 mm off its rail."""
    vehicle = railjax.Vehicle.default("wheelset")
    results = []
    for gauge, u in ((1.435, 0.0061), (1.437, 0.0071)):
        dyn = VehicleDynamics.build(vehicle, railjax.Track.straight(100.0, gauge=gauge), 50.0, contact="multipoint")
        y = jnp.zeros(2 * dyn.n_dof).at[dyn.layout.dof_index("wheelset 1", "y")].set(u)
        results.append(_evaluate(dyn, 0.0, y)[1])
    a, b = results
    assert float(a.normal_load[0, 0]) > 1.5 * float(vehicle.static_wheel_load)  # in flange contact
    np.testing.assert_allclose(np.asarray(b.normal_load)[:, 0], np.asarray(a.normal_load)[:, 0], rtol=1e-4)
    np.testing.assert_allclose(np.asarray(b.wheel_lateral)[:, 0], np.asarray(a.wheel_lateral)[:, 0],
                               atol=1e-4 * float(a.normal_load[0, 0]))
    # the right wheel did move: its force changes by far more than the tolerance above (0.01 N)
    assert abs(float(b.wheel_lateral[0, 1] - a.wheel_lateral[0, 1])) > 0.1


def test_derivatives_through_two_point_contact_equal_finite_differences():
    """Forward-mode derivatives of the wheelset's accelerations through a state where the tread
    and the flange root both carry load (u = 5.43 mm: the patches share the wheel's load), with
    respect to its lateral displacement and to Young's modulus, against central differences:
    the implicit derivative of the support-patch balance and the patch table's are exact. (Off
    the table's nodes: the bicubic patch is C1, so a central difference across a node carries
    an error of order h / cell times the jump of the second derivative, 1e-4 here; within a cell
    its error is h^2 f''' / 6, 7e-6 of the derivative with h = 2e-7 m on the unsmoothed table,
    4e-7 with the h = 5e-8 m used.)"""
    vehicle = railjax.Vehicle.default("wheelset")
    dyn = VehicleDynamics.build(vehicle, railjax.Track.straight(100.0), 50.0, contact="multipoint",
                                creep_law="vermeulen_johnson")
    lay = dyn.layout
    n = dyn.n_dof
    iy = lay.dof_index("wheelset 1", "y")
    y0 = jnp.zeros(2 * n).at[iy].set(0.00543).at[n + iy].set(0.02).at[lay.dof_index("wheelset 1", "yaw")].set(0.002)
    normal = np.asarray(eqx.filter_jit(lambda d, y: d.patches(
        0.00543 * jnp.asarray([1.0, -1.0]), jnp.zeros(2)))(dyn, y0).height)
    assert abs(normal[0, 0] - normal[0, 1]) < 60e-6  # the flange root within the tread's elastic approach

    def accel(d, y):
        return d.evaluate(0.0, y)[0][n:]

    f = eqx.filter_jit(accel)
    tangent = jnp.zeros(2 * n).at[iy].set(1.0)
    _, ad_u = eqx.filter_jit(lambda d, y: jax.jvp(lambda yy: accel(d, yy), (y,), (tangent,)))(dyn, y0)
    h = 5e-8
    fd_u = (f(dyn, y0 + h * tangent) - f(dyn, y0 - h * tangent)) / (2 * h)
    np.testing.assert_allclose(np.asarray(ad_u), np.asarray(fd_u), rtol=1e-6, atol=1e-8 * float(jnp.max(jnp.abs(fd_u))))

    def with_e(e):
        return eqx.tree_at(lambda d: d.vehicle, dyn, dyn.vehicle.set("youngs_modulus", e))

    e0 = float(vehicle.youngs_modulus)
    _, ad_e = eqx.filter_jit(lambda y, e: jax.jvp(lambda ee: accel(with_e(ee), y), (e,), (jnp.ones(()),)))(y0, jnp.asarray(e0))
    he = 1e-4 * e0
    fd_e = (f(with_e(e0 + he), y0) - f(with_e(e0 - he), y0)) / (2 * he)
    assert float(jnp.max(jnp.abs(fd_e))) > 0
    np.testing.assert_allclose(np.asarray(ad_e), np.asarray(fd_e), rtol=1e-6, atol=1e-8 * float(jnp.max(jnp.abs(fd_e))))


@pytest.mark.slow
def test_wheelset_pressed_laterally_transfers_load_by_the_roll_balance():
    """A free wheelset pressed towards its left rail by a lateral force H at its centre, on rigid
    rails: its lateral contact forces, applied about r0 below the centre, roll it onto the
    flanging wheel, Delta Q = Q_l - Q_r growing as d(Delta Q)/dH = r0 / b (Knothe & Stichel 2017,
    the wheelset's roll balance; Iwnicki (ed.) 2006, ch. 4) — within 10 % (the flange patch lies
    13 mm further from the axle and 30 mm nearer the centre than r0 and b: +8 %)."""
    table = PatchTable.default()
    v = railjax.Vehicle.default("wheelset")
    H = jnp.asarray([60e3, 120e3])
    eq = jax.jit(lambda H: quasi_static_wheelset(
        table, 0.0, 0.0, speed=2.0, spin=2.0 / 0.43, youngs_modulus=v.youngs_modulus, poisson_ratio=v.poisson_ratio,
        friction=0.3, creep_law="vermeulen_johnson", axle_load=2 * v.static_wheel_load, lateral_force=H))(H)
    assert float(np.max(eq.residual)) < 1e-3
    fz = np.asarray(eq.contact.force[..., 2])
    np.testing.assert_allclose(-np.asarray(eq.contact.force[..., 1]).sum(-1), np.asarray(H), rtol=1e-9)
    assert np.all(np.asarray(eq.u) > 0.006)  # in flange contact
    slope = np.diff(fz[:, 0] - fz[:, 1])[0] / float(np.diff(H)[0])
    assert slope == pytest.approx(0.43 / 0.75, rel=0.10)
