"""Problem data shared by the peer implementations, as plain numpy arrays.

Everything a peer needs to integrate the *same* equations of motion as railjax's
`VehicleDynamics.evaluate` (src/railjax/vehicle/_dynamics.py, docs/model.md sections 2-4):

* `Problem`: vehicle parameters (read by name from a `railjax.Vehicle`), the layout's topology
  (bodies, degrees of freedom, suspension elements from `railjax.vehicle.make_layout`), the
  suspension attachment points, stiffnesses, dampings and preloads, the mass vector, the Kalker
  reference coefficients f_ij(Q0) (`railjax.contact.reference_creep_coefficients`, precomputed
  once as constants) and the track data of the turnout, packed into a few flat float/int arrays
  so that a numba function is called with few arguments (numba's dispatch cost grows with the
  number of arguments: about 0.3 us each).
* `realisation_arrays`: the per-realisation track fields (gauge and check-rail clearances) of
  `generator.realisation(turnout, key, k)`, converted to numpy.
* `save_times`: the saved instants of railjax's Monte Carlo (n_save equally spaced instants over
  the crossing), at which every peer evaluates the flange margins.

Only the static, geometric set-up is done here with numpy; the equations themselves are in
`numba_rk4.py` (hand port) and, for the lax.scan peer, railjax's own `VehicleDynamics`.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

import railjax
from railjax.contact import reference_creep_coefficients
from railjax.simulate import default_duration
from railjax.vehicle import make_layout

# ----------------------------------------------------------------------------- flat-array layout
# P: float parameters (scalars first, then the wheelset x offsets and the mass vector)
P_SPEED, P_X0, P_DECEL = 0, 1, 2
P_B, P_R0, P_LAM, P_EPS, P_SIGMA = 3, 4, 5, 6, 7
P_KF, P_CF, P_DELTA, P_FACE = 8, 9, 10, 11
P_Q0, P_MU = 12, 13
P_F11, P_F22, P_F23, P_F33 = 14, 15, 16, 17  # Kalker coefficients at Q0 (reference)
P_E11, P_E22, P_E23, P_E33 = 18, 19, 20, 21  # load exponents (2/3, 2/3, 1, 4/3; 0 when fixed)
P_XSTART, P_DX, P_DAMP, P_RHD, P_KREF_L, P_KREF_R = 22, 23, 24, 25, 26, 27
P_GAMMA0 = 28  # tread contact angle
# profile tier: the contact table's grids (y0, y step, gauge0, gauge step), Kalker's table axis
# (s0, spacing), (Q0 / E*)^(2/3) (a b = area factor x this at Q0) and the shear modulus G
P_Y0, P_YSTEP, P_G0, P_GSTEP, P_KS0, P_KH, P_AB0, P_GMOD = 29, 30, 31, 32, 33, 34, 35, 36
P_NSCALAR = 37  # then: W wheelset x offsets, n_dof masses

# I: integers (sizes and flags first, then the index lists)
I_NDOF, I_NB, I_NW, I_NE, I_SMOOTH, I_SATURATE, I_NSAMP = 0, 1, 2, 3, 4, 5, 6
I_NY, I_NG, I_NKS = 7, 8, 9  # the profile tables' sizes (the tier itself: G is None for the conical)
I_NSCALAR = 10  # then: dof_body (n), dof_component (n), wheelset bodies (W), element lower (ne), upper (ne),
# each wheelset's lateral degree of freedom (W)

# G: the profile tier's tables (`railjax.contact.ProfileGeometry`, one inclination), a tuple
# (running table (cells, F, 16) in `_cell_table` layout; two-point onset (n_gauge, 2, 2):
# [gauge node, value | slope, side]; Kalker's C_ij at the vehicle's nu (n_s, 4)); None for the
# conical tier
F_DELTA_R, F_GAMMA, F_KALKER_S, F_HERTZ_AREA, F_ROLL, F_RISE = 0, 2, 4, 6, 8, 9  # running table's fields

# E: per suspension element, 13 floats: r_lower (3), r_upper (3), k (3), c (3), preload
E_RLO, E_RUP, E_K, E_C, E_PRE = 0, 3, 6, 9, 12

# Tc: common track rows; Tr: per-realisation track rows
TC_ALIGN, TC_ZL, TC_ZR, TC_KL, TC_KR = 0, 1, 2, 3, 4
TR_GAUGE, TR_CCL, TR_CCR = 0, 1, 2

# wheelset scratch row (Q_*: columns of the per-wheelset scratch)
Q_U, Q_UD, Q_PSI, Q_PSID, Q_ROLL, Q_ROLLRATE, Q_CLL, Q_CLR = 0, 1, 2, 3, 4, 5, 6, 7
Q_VERT, Q_VERTRATE, Q_KL, Q_KR, Q_V = 8, 9, 10, 11, 12
Q_TABLE = 13  # profile tier: the running table's fields at the wheelset (F_* order), then the roll and rise rates
Q_FORCES = Q_TABLE + 12  # the safety quantities' contact forces: Y left, Y right (N), Q left, Q right (N)
Q_NCOL = Q_FORCES + 4

DEFAULT_SPEED = railjax.kmh_to_ms(300.0)
DEFAULT_SUBSTEPS = 2
"""RK4 steps per save interval (step duration / 1000 / 2 = 0.84 ms at 300 km/h) of equal accuracy to
railjax's Monte-Carlo default: the largest step whose largest min-margin error against rtol 1e-9
is at most railjax default's (benchmarks/monte_carlo.py, accuracy table)."""
N_SAVE = 1001  # railjax.monte_carlo's default number of saved instants


@dataclasses.dataclass(frozen=True)
class Problem:
    """One vehicle at one speed over one (unperturbed) turnout, as flat numpy arrays."""

    P: np.ndarray  # float64 (P_NSCALAR + W + n_dof,)
    I: np.ndarray  # int64
    E: np.ndarray  # float64 (ne, 13)
    Tc: np.ndarray  # float64 (5, n_samples): alignment, z_left, z_right, k_left, k_right
    Tr0: np.ndarray  # float64 (3, n_samples): gauge, check clearance left/right (unperturbed)
    y0: np.ndarray  # float64 (2 n_dof,), initial state (static equilibrium)
    duration: float  # s
    speed: float  # m/s
    n_dof: int
    n_wheelsets: int
    n_bodies: int
    vehicle: object  # the railjax.Vehicle the arrays were built from
    turnout: object  # the railjax.Track
    creep_law: str
    flange: str
    G: tuple | None = None  # the profile tier's tables (see G above); None for the conical tier
    contact: str = "conical"


def _f(x) -> float:
    return float(np.asarray(x))


def build_problem(vehicle, turnout, speed=DEFAULT_SPEED, *, duration=None, creep_law="linear", flange="smooth",
                  contact="conical") -> Problem:
    """Flat arrays of `vehicle` (any layout) running at `speed` (m/s) over `turnout`.

    Parameters are read by name (`vehicle.get`); the topology is railjax's layout table; the
    start position is railjax's (`x0 = x_start + rear overhang`, `VehicleDynamics.build`);
    duration defaults to `railjax.simulate.default_duration`. contact="profile": railjax's
    default profile table for the turnout (`resolve_profile`, S1002 / 60E1; one inclination).
    """
    if creep_law not in ("linear", "vermeulen_johnson"):
        raise ValueError(f"creep_law = {creep_law!r} is not allowed")
    if flange not in ("smooth", "hard"):
        raise ValueError(f"flange = {flange!r} is not allowed")
    if contact not in ("conical", "profile"):
        raise ValueError(f"contact = {contact!r} is not allowed")
    g = vehicle.get
    lay = make_layout(vehicle.layout)
    nb = len(lay.bodies)
    ws = np.asarray(lay.wheelsets, dtype=np.int64)
    dof_body = np.asarray(lay.dof_body, dtype=np.int64)
    dof_comp = np.asarray(lay.dof_component, dtype=np.int64)
    n = len(dof_body)
    W = len(ws)

    # body x offsets: bogie_sign * half_bogie_distance + axle_sign * half_wheelbase
    hbd, hwb = _f(g("half_bogie_distance")), _f(g("half_wheelbase"))
    offsets = np.array([b.bogie_sign * hbd + b.axle_sign * hwb for b in lay.bodies])
    x0 = turnout.x_start + (-np.min(offsets[ws]))  # rear wheelset at the track start

    # mass vector (diagonal), components y z roll pitch yaw of each body kind
    inertia = {
        "body": [g("body_mass")] * 3 + [g("body_roll_inertia"), g("body_pitch_inertia"), g("body_yaw_inertia")],
        "bogie": [g("bogie_mass")] * 3 + [g("bogie_roll_inertia"), g("bogie_pitch_inertia"), g("bogie_yaw_inertia")],
        "wheelset": [g("wheelset_mass")] * 3 + [g("wheelset_roll_inertia")] * 2 + [g("wheelset_yaw_inertia")],
    }
    mass = np.array([_f(inertia[lay.bodies[i].inertia_of][c]) for i, c in zip(dof_body, dof_comp)])

    # suspension elements: attachment points on the lower / upper body, k, c, preload
    grav = _f(g("gravity"))
    primary_preload = grav * (0.5 * _f(g("body_mass")) + _f(g("bogie_mass"))) / 4.0
    secondary_preload = grav * _f(g("body_mass")) / 4.0
    E = np.zeros((len(lay.elements), 13))
    for j, e in enumerate(lay.elements):
        dx = offsets[e.lower] - offsets[e.upper]
        if e.kind == "primary":
            d = e.side * _f(g("primary_half_spacing"))
            E[j, E_RLO:E_RLO + 3] = (0.0, d, 0.0)
            E[j, E_RUP:E_RUP + 3] = (dx, d, -_f(g("bogie_to_primary_height")))
            E[j, E_K:E_K + 3] = [_f(g(f"primary_k{a}")) for a in "xyz"]
            E[j, E_C:E_C + 3] = [_f(g(f"primary_c{a}")) for a in "xyz"]
            E[j, E_PRE] = primary_preload
        else:
            d = e.side * _f(g("secondary_half_spacing"))
            E[j, E_RLO:E_RLO + 3] = (0.0, d, _f(g("secondary_to_bogie_height")))
            E[j, E_RUP:E_RUP + 3] = (dx, d, -_f(g("body_to_secondary_height")))
            E[j, E_K:E_K + 3] = [_f(g(f"secondary_k{a}")) for a in "xyz"]
            E[j, E_C:E_C + 3] = [_f(g(f"secondary_c{a}")) for a in "xyz"]
            E[j, E_PRE] = secondary_preload
    lower = np.array([e.lower for e in lay.elements], dtype=np.int64)
    upper = np.array([e.upper for e in lay.elements], dtype=np.int64)

    # Kalker coefficients at the static load (constants); exponents of the Hertz load scaling
    ref = reference_creep_coefficients(vehicle)
    fixed = [g(name) is not None for name in ("f11", "f22", "f23", "f33")]
    powers = [0.0 if fx else p for fx, p in zip(fixed, (2.0 / 3.0, 2.0 / 3.0, 1.0, 4.0 / 3.0))]

    P = np.zeros(P_NSCALAR + W + n)
    P[P_SPEED], P[P_X0], P[P_DECEL] = float(speed), x0, 0.0
    P[P_B], P[P_R0] = _f(g("contact_half_distance")), _f(g("wheel_radius"))
    P[P_LAM], P[P_EPS], P[P_SIGMA] = _f(g("conicity")), _f(g("contact_angle_coefficient")), _f(g("roll_coefficient"))
    P[P_GAMMA0] = _f(g("contact_angle"))
    P[P_KF], P[P_CF], P[P_DELTA] = _f(g("flange_stiffness")), _f(g("flange_damping")), _f(g("flange_smoothing"))
    P[P_FACE] = _f(g("flange_face_distance"))
    P[P_Q0], P[P_MU] = _f(vehicle.static_wheel_load), _f(g("friction_coefficient"))
    P[P_F11:P_F33 + 1] = [_f(c) for c in ref]
    P[P_E11:P_E33 + 1] = powers
    P[P_XSTART], P[P_DX] = float(turnout.x_start), float(turnout.dx)
    P[P_DAMP], P[P_RHD] = _f(turnout.damping), _f(turnout.rail_half_distance)
    P[P_KREF_L], P[P_KREF_R] = _f(turnout.stiffness_left[0]), _f(turnout.stiffness_right[0])
    P[P_NSCALAR:P_NSCALAR + W] = offsets[ws]
    P[P_NSCALAR + W:] = mass
    G, sizes = _profile_tables(vehicle, turnout, P) if contact == "profile" else (None, (0, 0, 0))

    I = np.concatenate([
        np.array([n, nb, W, len(lay.elements), int(flange == "smooth"), int(creep_law == "vermeulen_johnson"),
                  turnout.n_samples, *sizes], dtype=np.int64),
        dof_body, dof_comp, ws, lower, upper,
        [next(d for d in range(n) if dof_body[d] == w and dof_comp[d] == 1) for w in ws],
    ]).astype(np.int64)

    Tc = np.stack([np.asarray(a, dtype=float) for a in (
        turnout.alignment, turnout.vertical_left, turnout.vertical_right, turnout.stiffness_left, turnout.stiffness_right)])
    Tr0 = np.stack([np.asarray(a, dtype=float) for a in (
        turnout.gauge, turnout.check_clearance_left, turnout.check_clearance_right)])
    # initial state: static equilibrium, zero displacement (railjax.initial_state with no offsets)
    y0 = np.zeros(2 * n)
    if duration is None:
        duration = default_duration(vehicle, turnout, float(speed))
    return Problem(P=P, I=I, E=E, Tc=np.ascontiguousarray(Tc), Tr0=np.ascontiguousarray(Tr0), y0=y0,
                   duration=float(duration), speed=float(speed), n_dof=n, n_wheelsets=W, n_bodies=nb,
                   vehicle=vehicle, turnout=turnout, creep_law=creep_law, flange=flange, G=G, contact=contact)



def _profile_tables(vehicle, turnout, P):
    """The profile tier's tables (G) and sizes (n_y, n_gauge, n_s); fills P's profile scalars.

    railjax's own default table (`resolve_profile`) and Kalker's table (`kalker_table`) as data:
    the peer ports the lookups (bicubic patch, cubic Hermite in gauge, linear in the Kalker
    abscissa), not the profiles' contact search."""
    from railjax.contact._hertz import reduced_modulus
    from railjax.contact._kalker import _NU, kalker_table
    from railjax.vehicle._dynamics import resolve_profile

    prof = resolve_profile("profile", None, turnout)
    if prof.varies_with_inclination:
        raise NotImplementedError("the peer reads one rail inclination (the default turnout's)")
    running = np.ascontiguousarray(np.asarray(prof.coefficients[0], dtype=float))  # (cells, F, 16)
    two_point = np.ascontiguousarray(np.asarray(prof.two_point[0], dtype=float))  # (n_gauge, 2, 2)
    s_axis, coeffs = kalker_table()
    nu = min(max(float(vehicle.get("poisson_ratio")), 0.0), 0.5)
    hat = np.maximum(0.0, 1.0 - np.abs(nu - np.asarray(_NU)) / 0.25)  # linear in nu, as kalker_at_abscissa
    kalker = np.ascontiguousarray((hat[None, :, None] * coeffs).sum(axis=1))  # (n_s, 4)
    E, q0 = float(vehicle.get("youngs_modulus")), float(np.asarray(vehicle.static_wheel_load))
    P[P_Y0], P[P_YSTEP], P[P_G0], P[P_GSTEP] = prof.y0, prof.y_step, prof.gauge0, prof.gauge_step
    P[P_KS0], P[P_KH] = float(s_axis[0]), float(s_axis[1] - s_axis[0])
    P[P_AB0] = np.cbrt(q0 / float(reduced_modulus(E, nu))) ** 2
    P[P_GMOD] = E / (2.0 * (1.0 + nu))
    return (running, two_point, kalker), (prof.n_y, prof.n_gauge, len(s_axis))


def initial_state_check(problem: Problem) -> None:
    """Assert the peers' initial state is railjax's `initial_state` (static equilibrium)."""
    dyn = railjax.VehicleDynamics.build(problem.vehicle, problem.turnout, problem.speed, contact=problem.contact)
    np.testing.assert_array_equal(np.asarray(railjax.initial_state(dyn)), problem.y0)


def realisation_arrays(turnout, key, indices, generator=None) -> np.ndarray:
    """Track rows (gauge, check clearance left, right) of realisations `indices`, (n, 3, n_samples).

    Exactly railjax's realisations: `generator.realisation(turnout, key, k)` (fold_in(key, k)),
    vmapped and converted to numpy.
    """
    generator = railjax.IndependentNormalGauge() if generator is None else generator
    return np.ascontiguousarray(_realisations(turnout, generator, key, jnp.asarray(np.asarray(indices))))


def realisation_chunks(turnout, key, n, batch_size, generator=None) -> np.ndarray:
    """`realisation_arrays` of realisations 0..n-1, generated in chunks of `batch_size` (one
    compiled shape, the tail padded and cut, as railjax.monte_carlo does)."""
    out = [realisation_arrays(turnout, key, np.arange(s, s + batch_size), generator)[: n - s]
           for s in range(0, n, batch_size)]
    return np.ascontiguousarray(np.concatenate(out))


@jax.jit
def _realisations(turnout, generator, key, indices):
    def one(k):
        t = generator.realisation(turnout, key, k)
        return jnp.stack([t.gauge, t.check_clearance_left, t.check_clearance_right])

    return jax.vmap(one)(indices)


def save_times(duration: float, n_save: int = N_SAVE) -> np.ndarray:
    """Saved instants t_k = duration * k / (n_save - 1), s (all peers use this formula)."""
    return duration * np.arange(n_save) / (n_save - 1)
