"""Equations of motion and integration, checked against analytic limits and symmetries."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import textbook_wheelset

import railjax
from railjax.simulate import STATUS_OK


def _wavelength(traj, wheelset=0, threshold=2e-5):
    """Mean wavelength (m) from the zero crossings of a wheelset's lateral displacement."""
    y = np.asarray(traj.wheelset_y[:, wheelset])
    x = np.asarray(traj.wheelset_x[:, wheelset])
    i = np.where(np.sign(y[:-1]) * np.sign(y[1:]) < 0)[0]
    i = np.array([k for k in i if np.abs(y[max(0, k - 30): k + 30]).max() > threshold])
    crossings = x[i] - y[i] * (x[i + 1] - x[i]) / (y[i + 1] - y[i])
    return 2.0 * np.mean(np.diff(crossings)), len(crossings)


def _free(vehicle, names):
    for n in names:
        vehicle = vehicle.set(n, 0.0)
    return vehicle


PRIMARY = ["primary_kx", "primary_ky", "primary_kz", "primary_cx", "primary_cy", "primary_cz"]
SECONDARY = ["secondary_kx", "secondary_ky", "secondary_kz", "secondary_cx", "secondary_cy", "secondary_cz"]


def test_klingel_wavelength_free_wheelset(straight):
    # Klingel (1883): L = 2 pi sqrt(r0 b / lambda) for a free coned wheelset (no roll effects)
    v = _free(railjax.Vehicle.default("wheelset").set("roll_coefficient", 0.0), PRIMARY)
    traj = railjax.simulate(v, straight, 10.0, duration=12.0, initial_lateral=1e-3, n_save=2401)
    assert traj.message == "ok"
    L, n = _wavelength(traj)
    klingel = 2 * np.pi * np.sqrt(0.43 * 0.75 / 0.15)
    assert n > 10
    assert L == pytest.approx(klingel, rel=0.03)
    assert L == pytest.approx(klingel, rel=1e-3)  # much better than the 3 % asked


def test_klingel_wavelength_with_roll_rate_creepage(straight):
    # With the wheelset roll of pure cones (phi = lambda u / b) the contact point moves laterally
    # by r0 phi_dot too; kinematic rolling then gives L = L_Klingel sqrt(1 + r0 lambda / b)
    # (analytic limit of the creepage xi_y = (u_dot + r0 phi_dot)/V - psi; Wickens 1965).
    v = _free(railjax.Vehicle.default("wheelset"), PRIMARY)
    traj = railjax.simulate(v, straight, 10.0, duration=12.0, initial_lateral=1e-3, n_save=2401)
    L, _ = _wavelength(traj)
    expected = 2 * np.pi * np.sqrt(0.43 * 0.75 / 0.15) * np.sqrt(1 + 0.43 * 0.15 / 0.75)
    assert L == pytest.approx(expected, rel=5e-3)


def test_rigid_bogie_wavelength():
    # Rigid bogie (Wickens 1965; Knothe & Stichel 2017 ch. 5): L = L_Klingel sqrt(1 + (l/b)^2)
    # for f11 = f22 and no roll effects; primary suspension 10x stiffer, free frame
    v = _free(railjax.Vehicle.default("bogie"), SECONDARY)
    for name, value in dict(f11=1e7, f22=1e7, f23=0.0, f33=0.0, roll_coefficient=0.0).items():
        v = v.set(name, value)
    v = v.set("primary_kx", 2.8e8).set("primary_ky", 4e7)
    traj = railjax.simulate(v, railjax.Track.straight(200.0), 10.0, duration=8.0, initial_lateral=1e-3, n_save=2001)
    assert traj.message == "ok"
    L, n = _wavelength(traj)
    expected = 2 * np.pi * np.sqrt(0.43 * 0.75 / 0.15) * np.sqrt(1 + (1.35 / 0.75) ** 2)
    assert n >= 6
    assert L == pytest.approx(expected, rel=0.03)


def test_wheelset_linearises_to_textbook_two_dof_model(straight):
    # m y'' + 2 f22 (y'/V - psi) + k_y y = 0
    # I psi'' + 2 f11 b^2 psi'/V + 2 f11 b lambda y / r0 + k_psi psi = 0
    # (Wickens 1965; Garg & Dukkipati 1984 ch. 7), with k_y = 2 k_py, k_psi = 2 k_px d^2
    v = textbook_wheelset()
    V = 40.0
    dyn = railjax.VehicleDynamics.build(v, straight, V, flange="hard")
    J = np.asarray(jax.jacfwd(lambda y: dyn(0.0, y))(jnp.zeros(6)))
    m, I, f11, f22 = 1850.0, 717.0, 1e7, 1e7
    b, lam, r0, d = 0.75, 0.15, 0.43, 0.813
    ky, kpsi = 2 * 4e6, 2 * 2.8e7 * d**2
    # state: (y, psi, z, y', psi', z'); rows 3, 4 are y'', psi''
    expected = np.zeros((2, 6))
    expected[0, [0, 1, 3]] = [-ky / m, 2 * f22 / m, -2 * f22 / (m * V)]
    expected[1, [0, 1, 4]] = [-2 * f11 * b * lam / (r0 * I), -kpsi / I, -2 * f11 * b**2 / (V * I)]
    np.testing.assert_allclose(J[3:5], expected, rtol=1e-9, atol=1e-9)
    # lateral/yaw decoupled from the vertical motion at the centred equilibrium
    assert np.all(J[5, [0, 1, 3, 4]] == 0.0)


def test_static_wheel_loads_sum_to_total_weight(coach, straight):
    traj = railjax.simulate(coach, straight, 20.0, duration=1.0, n_save=11)
    weight = (42400 + 2 * 3100 + 4 * 1850) * 9.81
    total = np.asarray(traj.wheel_loads).sum(axis=(1, 2))
    np.testing.assert_allclose(total, weight, rtol=1e-9)


def test_loads_settle_to_the_weight_on_uneven_support(coach):
    # a stiffer, uneven support (2 k0 left / 3 k0 right, the review's case) changes the static
    # deflection, not the total load, and does not split the static load: each wheelset is
    # free to roll on its two rail springs, so with no roll moment the roll balance gives
    # N_l = N_r = Q0 (Knothe & Stichel 2017, sec. 6.1: wheel loads from the vehicle's own
    # equilibrium; the track springs in series with it only set the deflection)
    tr = railjax.Track.straight(200.0)
    ramp = np.clip((tr.x - 40.0) / 20.0, 0.0, 1.0)
    tr = railjax.Track(**{
        **{f: getattr(tr, f) for f in tr.__dataclass_fields__},
        "stiffness_left": tr.stiffness_left * (1.0 + 1.0 * ramp),
        "stiffness_right": tr.stiffness_right * (1.0 + 2.0 * ramp),
    })
    traj = railjax.simulate(coach, tr, 5.0, duration=30.0, n_save=31)
    weight = (42400 + 2 * 3100 + 4 * 1850) * 9.81
    total = np.asarray(traj.wheel_loads).sum(axis=(1, 2))
    assert total[-1] == pytest.approx(weight, rel=2e-3)
    assert np.all(np.asarray(traj.wheelset_x)[-1] > 60.0)  # every wheelset on the stiff part
    np.testing.assert_allclose(np.asarray(traj.wheel_loads)[-1] / (weight / 8), 1.0, rtol=0.01)


def test_rest_stays_at_rest_on_ideal_track(coach, straight):
    traj = railjax.simulate(coach, straight, 50.0, duration=2.0, n_save=11)
    assert traj.message == "ok"
    assert float(jnp.max(jnp.abs(traj.state))) < 1e-12


def test_mirrored_initial_condition_gives_mirrored_response(coach, straight):
    plus = railjax.simulate(coach, straight, 50.0, duration=1.0, initial_lateral=3e-3, initial_yaw=1e-3, n_save=51)
    minus = railjax.simulate(coach, straight, 50.0, duration=1.0, initial_lateral=-3e-3, initial_yaw=-1e-3, n_save=51)
    np.testing.assert_allclose(plus.wheelset_y, -minus.wheelset_y, atol=1e-12)
    np.testing.assert_allclose(plus.wheel_loads, minus.wheel_loads[..., ::-1], rtol=1e-9)
    assert float(jnp.max(jnp.abs(plus.wheelset_y[1:] - plus.wheelset_y[0]))) > 1e-4  # it moved


def _fixed(dt=1e-3):
    return railjax.SolverOptions(fixed_step=dt)


def test_gradient_of_trajectory_matches_finite_differences(straight):
    v0 = railjax.Vehicle.default("wheelset")

    def objective(k, lam):
        v = v0.set("primary_ky", k).set("conicity", lam)
        traj = railjax.simulate(v, straight, 30.0, duration=0.5, initial_lateral=2e-3, n_save=51, options=_fixed())
        return jnp.sum(traj.wheelset_y**2) * 1e4

    k, lam = 4e6, 0.15
    gk, gl = jax.grad(objective, argnums=(0, 1))(k, lam)
    hk, hl = 1e-4 * k, 1e-5
    fk = (objective(k + hk, lam) - objective(k - hk, lam)) / (2 * hk)
    fl = (objective(k, lam + hl) - objective(k, lam - hl)) / (2 * hl)
    assert abs(float(gk)) > 0 and abs(float(gl)) > 0
    assert float(gk) == pytest.approx(float(fk), rel=1e-5)
    assert float(gl) == pytest.approx(float(fl), rel=1e-5)


def test_vmap_over_parameters_equals_python_loop(straight):
    v0 = railjax.Vehicle.default("wheelset")
    ks = jnp.array([2e6, 4e6, 8e6])

    def run(k):
        v = v0.set("primary_ky", k)
        return railjax.simulate(v, straight, 30.0, duration=0.5, initial_lateral=2e-3, n_save=51).wheelset_y

    batched = jax.vmap(run)(ks)
    looped = jnp.stack([run(k) for k in ks])
    np.testing.assert_allclose(batched, looped, rtol=1e-9, atol=1e-13)
    assert float(jnp.max(jnp.abs(batched[0] - batched[2]))) > 1e-6


def test_solver_failure_is_reported_not_raised(straight):
    v = railjax.Vehicle.default("wheelset")
    opts = railjax.SolverOptions(max_steps=20)
    traj = railjax.simulate(v, straight, 30.0, duration=0.5, initial_lateral=2e-3, n_save=51, options=opts)
    assert int(traj.status) == 1 and traj.message == "solver stopped: max_steps reached"


def test_failed_lane_does_not_poison_the_others(straight):
    v = railjax.Vehicle.default("wheelset")
    y0s = jnp.array([1e-3, jnp.nan, 2e-3])

    # a NaN state makes diffrax's step size NaN, which dtmin does not catch: that lane runs to
    # max_steps (200000 by default, 40 s here); 2000 is 16 times the 120 steps the good lanes take
    options = railjax.SolverOptions(max_steps=2_000)

    def run(a):
        return railjax.simulate(v, straight, 30.0, duration=0.5, initial_lateral=a, n_save=51, options=options)

    batch = jax.vmap(run)(y0s)
    status = np.asarray(batch.status)
    assert status[0] == STATUS_OK and status[2] == STATUS_OK and status[1] != STATUS_OK
    single = run(2e-3)
    np.testing.assert_allclose(batch.wheelset_y[2], single.wheelset_y, rtol=1e-9, atol=1e-13)


def test_coach_crosses_default_turnout(coach, turnout):
    traj = railjax.simulate(coach, turnout, railjax.kmh_to_ms(200.0))
    assert traj.message == "ok"
    assert traj.wheelset_y.shape[1] == 4 and traj.wheel_loads.shape[1:] == (4, 2)
    # the whole vehicle crossed: the front wheelset ends at the end of the data
    assert float(traj.wheelset_x[-1, 0]) == pytest.approx(turnout.x_end, abs=1e-6)
    assert float(traj.wheelset_x[0, -1]) == pytest.approx(turnout.x_start, abs=1e-6)
    # the turnout excites the vehicle: wheel loads rise above static (switch and crossing)
    ratio = np.asarray(traj.wheel_loads).max() / float(traj.static_wheel_load)
    assert ratio > 1.1 and ratio < 3.5  # peak wheel load between 1.1 and 3.5 x static
    assert np.all(np.isfinite(np.asarray(traj.flange_margin)))


def test_coach_has_27_degrees_of_freedom(coach, straight):
    dyn = railjax.VehicleDynamics.build(coach, straight, 50.0)
    assert dyn.n_dof == 27
    assert dyn.layout.dof_names[:5] == ("body y", "body z", "body roll", "body pitch", "body yaw")


def test_body_roll_stiffness_includes_the_pendulum_term(coach):
    # Preloaded secondary springs below the body centre: roll stiffness
    # 4 k_z d_s^2 + 4 k_y h^2 - m g h (gravitational/"pendulum" term; Knothe & Stichel 2017, ch. 6)
    from railjax.stability import jacobian

    dyn = railjax.VehicleDynamics.build(coach, railjax.Track.straight(20.0, dx=1.0), 50.0)
    J = np.asarray(jacobian(coach, 50.0))
    i = dyn.layout.dof_index("body", "roll")
    stiffness = -J[27 + i, i] * 7.06e5
    expected = 4 * 1.48e5 * 0.978**2 + 4 * 2.05e5 * 1.1**2 - 42400 * 9.81 * 1.1
    assert stiffness == pytest.approx(expected, rel=1e-9)


def test_spin_creep_terms_of_the_linear_wheelset(straight):
    # Kalker's linear law F_y = -f22 xi_y - f23 phi, M_z = f23 xi_y - f33 phi in the linear
    # wheelset (Garg & Dukkipati 1984, ch. 7): m y'' + 2 f22 (y'/V - psi) + 2 f23 psi'/V + k_y y = 0,
    # I psi'' - 2 f23 (y'/V - psi) + 2 (f11 b^2 + f33) psi'/V + 2 f11 b lambda y / r0 + k_psi psi = 0
    f23, f33 = 2.0e4, 80.0
    v = textbook_wheelset(f23=f23, f33=f33)
    V = 40.0
    dyn = railjax.VehicleDynamics.build(v, straight, V, flange="hard")
    J = np.asarray(jax.jacfwd(lambda y: dyn(0.0, y))(jnp.zeros(6)))
    m, I, f11, f22, b, d = 1850.0, 717.0, 1e7, 1e7, 0.75, 0.813
    kpsi = 2 * 2.8e7 * d**2
    assert J[3, 4] == pytest.approx(-2 * f23 / (m * V), rel=1e-9)
    assert J[4, 3] == pytest.approx(2 * f23 / (V * I), rel=1e-9)
    assert J[4, 1] == pytest.approx(-(kpsi + 2 * f23) / I, rel=1e-9)
    assert J[4, 4] == pytest.approx(-2 * (f11 * b**2 + f33) / (V * I), rel=1e-9)
    assert J[3, 3] == pytest.approx(-2 * f22 / (m * V), rel=1e-9)


def test_gravitational_stiffness_of_the_contact_angle(straight):
    # Wickens (1965): the contact-angle difference gamma_l - gamma_r = 2 eps u / b tilts the normal
    # loads and gives a lateral gravitational stiffness W eps / b (W = axle load = 2 Q0), here with
    # the exact 1 / cos^2(gamma0) of -N_l tan(gamma_l) + N_r tan(gamma_r) (N the vertical wheel
    # loads, balanced by the contact normals' vertical components), gamma0 the tread contact angle
    eps = 3.0
    base = railjax.VehicleDynamics.build(textbook_wheelset(), straight, 40.0, flange="hard")
    dyn = railjax.VehicleDynamics.build(textbook_wheelset(contact_angle_coefficient=eps), straight, 40.0, flange="hard")
    jac = lambda d: np.asarray(jax.jacfwd(lambda y: d(0.0, y))(jnp.zeros(6)))  # noqa: E731
    q0 = float(base.vehicle.static_wheel_load)
    extra = -(jac(dyn)[3, 0] - jac(base)[3, 0]) * 1850.0
    gamma0 = float(base.vehicle.contact_angle)
    assert gamma0 == pytest.approx(0.025)
    assert extra == pytest.approx(2 * q0 * eps / np.cos(gamma0) ** 2 / 0.75, rel=1e-9)


def test_flange_force_loads_the_flanging_wheel(straight):
    # roll-moment balance of the wheelset with its roll constrained (docs/model.md section 3):
    # b (N_l - N_r) + r0 F_flange = 0 with the flange force at the contact height r0 below the axle
    v = _free(textbook_wheelset(), PRIMARY)
    dyn = railjax.VehicleDynamics.build(v, straight, 40.0, flange="hard")
    y = jnp.zeros(6).at[0].set(6e-3)  # 1 mm beyond the 5 mm flangeway clearance, to the left
    _, c = dyn.evaluate(0.0, y)
    force = float(c.flange[0, 0])
    assert force == pytest.approx(-1.4654e7 * 1e-3, rel=1e-9)
    n_l, n_r = (float(n) for n in c.normal_load[0])
    assert n_l - n_r == pytest.approx(-0.43 * force / 0.75, rel=1e-9)
    assert n_l + n_r == pytest.approx(2 * float(v.static_wheel_load), rel=1e-9)


def test_centred_spin_force_follows_the_tread_contact_angle_not_the_conicity(straight):
    # Kalker's linear theory (Kalker 1967; Garg & Dukkipati 1984 ch. 4): a centred wheel with
    # contact angle gamma0 has spin phi = -s gamma0 / r0 and lateral creep force F_y = f23 s gamma0 / r0.
    # gamma0 is the tread's (a few hundredths of a radian), not the equivalent conicity: tied to
    # lambda = 0.15 it was 8.3 kN per wheel, a third of mu N, which Vermeulen-Johnson pre-saturated
    # by 11 % and so moved the nonlinear critical speed (review of issue 10, item 4)
    forces = []
    for lam in (0.1, 0.15, 0.3):
        v = railjax.Vehicle.default("wheelset").set("conicity", lam)
        _, c = railjax.VehicleDynamics.build(v, straight, 40.0).evaluate(0.0, jnp.zeros(6))
        forces.append(np.asarray(c.creep_lateral[0]))
    np.testing.assert_allclose(forces[0], forces[1], rtol=1e-12)
    np.testing.assert_allclose(forces[0], forces[2], rtol=1e-12)
    # f23 scales with the contact normal force Q0 / cos(gamma0) (Hertz: f23 ~ N)
    f23 = float(railjax.contact.reference_creep_coefficients(v).f23) / np.cos(0.025)
    expected = f23 * np.sin(0.025) / 0.43
    np.testing.assert_allclose(forces[0], [expected, -expected], rtol=1e-9)
    tau = expected / (0.35 * float(v.static_wheel_load))
    assert tau < 0.07  # Vermeulen-Johnson factor 1 - tau/3 + tau^2/27 > 0.977 at the centre


def test_landmark_times_are_when_each_wheelset_reaches_each_landmark(coach, turnout):
    # SolverOptions(landmark_steps=True) steps onto these: x0 + x_w + V t - a t^2 / 2 = x_L,
    # checked through the dynamics' own position_at, with and without deceleration
    from railjax.simulate import landmark_times
    from railjax.vehicle import VehicleDynamics

    for decel in (0.0, 0.8):
        dyn = VehicleDynamics.build(coach, turnout, 80.0, deceleration=decel)
        times = np.asarray(landmark_times(dyn))
        offsets = np.asarray(dyn.body_x_offsets())[np.asarray(dyn.layout.wheelsets)]
        marks = [x for _, x in turnout.landmarks]
        assert times.shape == (len(marks) * offsets.size,) and np.all(np.diff(times) >= 0)
        reached = np.asarray(dyn.position_at(jnp.asarray(times)))[:, None] + offsets[None, :]  # (time, wheelset)
        for m in marks:
            for w in range(offsets.size):
                assert np.min(np.abs(reached[:, w] - m)) < 1e-9
