"""The profile contact tier inside the equations of motion (issue 11, item 3).

Checks: rest at rest (the centred wheelset on the nominal gauge is an equilibrium); mirror
symmetry (u -> -u mirrors every force); the gradient with respect to the local gauge against
central finite differences; and the linearised profile tier equals the conical tier run with
the profile's own derivatives at the centre (Wickens 1965: conicity lambda = d r_l / du,
contact-angle parameter eps = b d gamma_l / du, roll coefficient sigma = b (d phi / du) / lambda,
tread angle gamma0, and the transverse curvatures of the Hertz contact), so the two tiers are
one set of equations seen through two geometries.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import railjax
from railjax.contact import ProfileGeometry

SPEED = 40.0


@pytest.fixture(scope="module")
def profile():
    return ProfileGeometry.default()


@pytest.fixture(scope="module")
def wheelset():
    return railjax.Vehicle.default("wheelset")


def _dyn(vehicle, gauge=1.435, contact="profile", profile=None):
    track = railjax.Track.straight(20.0, dx=1.0, gauge=gauge)
    return railjax.VehicleDynamics.build(vehicle, track, SPEED, contact=contact, profile=profile)


def test_centred_wheelset_on_nominal_gauge_is_at_rest(wheelset, profile):
    dyn = _dyn(wheelset, profile=profile)
    f, c = dyn.evaluate(0.0, jnp.zeros(6))
    assert float(jnp.max(jnp.abs(f))) < 1e-6
    q0 = float(wheelset.static_wheel_load)
    np.testing.assert_allclose(np.asarray(c.normal_load), q0, rtol=1e-6)
    # Omega ends where the profiles' two-point contact begins (6.28 mm at 1435 mm, test_profiles)
    assert float(c.margin[0]) == pytest.approx(float(profile.two_point_offset(1.435)[0]), rel=1e-9)


def test_mirrored_state_mirrors_the_forces(wheelset, profile):
    dyn = _dyn(wheelset, profile=profile)
    y = jnp.array([2.5e-3, 1e-3, 1e-4, 0.01, -0.02, 0.0])
    mirror = jnp.array([-1.0, -1.0, 1.0, -1.0, -1.0, 1.0])  # y, yaw flip; z stays
    f_p, c_p = dyn.evaluate(0.0, y)
    f_m, c_m = dyn.evaluate(0.0, y * mirror)
    np.testing.assert_allclose(np.asarray(f_m), np.asarray(f_p * mirror), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(np.asarray(c_m.normal_load[0]), np.asarray(c_p.normal_load[0])[::-1], rtol=1e-9)


def test_gauge_gradient_matches_finite_differences(wheelset, profile):
    # the lateral force on a wheelset 3 mm off centre, as a function of the local gauge
    def lateral(gauge):
        return _dyn(wheelset, gauge=gauge, profile=profile).evaluate(0.0, jnp.array([3e-3, 0, 0, 0, 0, 0.0]))[1].lateral_force[0]

    g = 1.4375  # between table nodes
    ad = float(jax.grad(lateral)(g))
    h = 1e-5
    fd = (float(lateral(g + h)) - float(lateral(g - h))) / (2 * h)
    assert ad == pytest.approx(fd, rel=1e-4)
    assert abs(ad) > 1e4  # the gauge acts on the dynamics (N per m of gauge; 93 N per mm here)
    # in the conical tier it does not (the issue this tier resolves): off the flange only the
    # exponentially small tail of the smooth flange spring
    conical = lambda gauge: _dyn(wheelset, gauge=gauge, contact="conical").evaluate(  # noqa: E731
        0.0, jnp.array([3e-3, 0, 0, 0, 0, 0.0]))[1].lateral_force[0]
    assert abs(float(jax.grad(conical)(g))) < 1e-4 * abs(ad)


def test_linearised_profile_tier_is_the_conical_tier_with_the_profiles_derivatives(wheelset, profile):
    u0, g0 = jnp.asarray(0.0), jnp.asarray(1.435)
    c, dc = jax.jvp(lambda u: profile(u, g0), (u0,), (jnp.ones(()),))
    b = float(wheelset.contact_half_distance)
    lam = float(dc.delta_r[0])
    conical = wheelset
    for name, value in dict(
        conicity=lam, contact_angle=float(c.gamma[0]), contact_angle_coefficient=b * float(dc.gamma[0]),
        roll_coefficient=b * float(dc.roll) / lam, wheel_transverse_curvature=max(float(c.wheel_curvature[0]), 0.0),
        rail_transverse_curvature=float(c.wheel_curvature[0] + c.rail_curvature[0]) - max(float(c.wheel_curvature[0]), 0.0),
        wheel_radius=0.43 + float(c.delta_r[0]),
    ).items():
        conical = conical.set(name, value)
    jac = lambda d: np.asarray(jax.jacfwd(lambda y: d(0.0, y))(jnp.zeros(6)))  # noqa: E731
    j_profile = jac(_dyn(wheelset, profile=profile))
    j_conical = jac(_dyn(conical, contact="conical"))
    # lateral and yaw rows: the velocity and yaw columns agree exactly (creep damping, f_ij at the
    # centre); the u column also holds, in the profile tier only, the change of the Hertz ellipse
    # with u (the contact crosses the rail crown) times the centred spin creepage sin(gamma0) / r0,
    # which the conical tier has no parameter for: 2.7 % of the lateral stiffness, 0.4 % of the yaw's
    scale = 1e-6 * np.abs(j_profile[3:5]).max()
    np.testing.assert_allclose(j_profile[3:5, 1:], j_conical[3:5, 1:], rtol=1e-5, atol=scale)
    np.testing.assert_allclose(j_profile[3:5, 0], j_conical[3:5, 0], rtol=0.04)
    assert lam > 0.2  # S1002 / 60E1 1:40 jumps near the centre: small-amplitude conicity 0.27 > lambda_eq(3 mm) 0.18


def test_rail_inclination_along_the_track_selects_the_contact_geometry(wheelset):
    """Track.inclination: 1:40 rails up to 10 m, vertical rails after (as in a turnout's switch or
    crossing panel). The profile tier reads each position's own contact functions: the forces at
    3 m equal those on an all-1:40 track, at 17 m those on an all-vertical track (each with its
    own single-inclination table), and the two differ (the inclination acts on the dynamics)."""
    import equinox as eqx

    base = railjax.Track.straight(20.0, dx=1.0)
    mixed = eqx.tree_at(lambda t: t.inclination, base, jnp.asarray(np.where(base.x < 10.0, 1 / 40, 0.0)), is_leaf=lambda v: v is None)
    dyn = railjax.VehicleDynamics.build(wheelset, mixed, SPEED, contact="profile")
    assert dyn.profile.inclinations == (0.0, 0.025)
    y = jnp.array([3e-3, 0, 0, 0, 0, 0.0])
    forces = {}
    for x, slope in ((3.0, 1 / 40), (17.0, 0.0)):
        t = (x - float(dyn.x0)) / SPEED
        uniform = railjax.Track.straight(20.0, dx=1.0, inclination=slope)
        alone = railjax.VehicleDynamics.build(wheelset, uniform, SPEED, contact="profile", profile=ProfileGeometry.default(slope))
        got, want = dyn.evaluate(t, y)[0], alone.evaluate(t, y)[0]
        np.testing.assert_allclose(np.asarray(got), np.asarray(want), rtol=1e-9, atol=1e-9)
        forces[slope] = float(dyn.evaluate(t, y)[1].lateral_force[0])
    assert abs(forces[0.0] - forces[1 / 40]) > 0.05 * abs(forces[1 / 40])
    # a given table must hold the track's inclinations
    with pytest.raises(ValueError, match=r"rail inclination takes \(0.0, 0.025\), but the profile table holds \(0.025,\)"):
        railjax.VehicleDynamics.build(wheelset, mixed, SPEED, contact="profile", profile=ProfileGeometry.default())


def test_gauge_outside_the_profile_table_is_a_named_error(wheelset, profile):
    """The default table holds gauges 1425-1460 mm (`ProfileGeometry.default`); beyond it the
    contact functions would be held at the table's edge, so a track at 1470 mm would run the
    1460 mm contact (a review measured its 18.60 mm margin, the 1460 mm onset, where the
    profiles give 23.4 mm at 1470). Refused before tracing; in the Monte Carlo the random
    gauge too, to 3 std (the default turnout's gauge 1435-1448.5 mm leaves 3.33 mm of std)."""
    with pytest.raises(ValueError, match=r"gauge, 1470.0 to 1470.0 mm, reaches .*it holds 1425 to 1460 mm"):
        _dyn(wheelset, gauge=1.470, profile=profile)
    _dyn(wheelset, gauge=1.455, profile=profile)  # inside: fine
    with pytest.raises(ValueError, match=r"3 std of the random gauge \(50 mm\).*a gauge std of at most 3.33 mm"):
        railjax.monte_carlo(railjax.Vehicle.default(), railjax.Turnout.default(), [80.0], 4, jax.random.key(0),
                            contact="profile", generator=railjax.IndependentNormalGauge(std=0.05), progress=False)
