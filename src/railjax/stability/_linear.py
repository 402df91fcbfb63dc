"""Linear stability on ideal tangent track and the linear critical (hunting) speed.

On ideal straight track (no irregularity, flange contact inactive, linear Kalker creep) the
centred state y = 0 is an equilibrium. Its Jacobian J(V, theta) = df/dy is taken by
forward-mode autodiff of the equations of motion; alpha(V, theta) = max Re eig J. The linear
critical speed V_crit is the smallest V in the range with alpha = 0 (crossing from stable to
unstable), and the hunting frequency is |Im lambda| / (2 pi) there (MODEL.md section 7).

Differentiable: V_crit is found by a grid scan and bisection (no gradient), then one Newton
step V = V* - alpha(V*, theta) / [d alpha / dV](V*) whose derivative is the implicit one,
dV_crit/dtheta = -(d alpha / d theta) / (d alpha / d V) (implicit function theorem);
d alpha / d theta flows through `jnp.linalg.eig` (simple eigenvalue derivative).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Complex, Float

from ..params import Vehicle
from ..track import Track
from ..vehicle import VehicleDynamics

def ideal_track() -> Track:
    """Ideal tangent track (constant data: the interpolation holds it beyond its ends)."""
    return Track.straight(20.0, dx=1.0)


def jacobian(vehicle: Vehicle, speed, track: Track | None = None, profile=None) -> Float[Array, "s s"]:
    """Jacobian df/dy of the equations of motion at the centred equilibrium (forward mode).

    profile: None for the conical tier, or a `railjax.contact.ProfileGeometry`: the profile
    tier linearised about the centred wheelset on the nominal gauge (its local conicity, contact-
    angle and roll derivatives there; S1002 / 60E1 has a contact jump near the centre, so these
    are the small-amplitude values, larger than the equivalent conicity at 2-6 mm)."""
    dyn = VehicleDynamics.build(vehicle, ideal_track() if track is None else track, speed, flange="hard", creep_law="linear",
                                contact="conical" if profile is None else "profile", profile=profile)
    n = 2 * dyn.n_dof
    return jax.jacfwd(lambda y: dyn(0.0, y))(jnp.zeros(n))


def eigenvalues(vehicle: Vehicle, speed, profile=None) -> Complex[Array, "s"]:
    """Eigenvalues of the linearised system at speed V (m/s), 1/s."""
    return jnp.linalg.eigvals(jacobian(vehicle, speed, profile=profile))


def max_real_part(vehicle: Vehicle, speed, profile=None) -> Float[Array, ""]:
    """alpha(V) = largest real part of the eigenvalues, 1/s (< 0: asymptotically stable)."""
    return jnp.max(jnp.real(eigenvalues(vehicle, speed, profile)))


@eqx.filter_jit
def root_locus(vehicle: Vehicle, speeds, profile=None) -> Complex[Array, "n s"]:
    """Eigenvalues against speed (rows: speeds in m/s), for root-locus plots."""
    return jax.vmap(lambda v: eigenvalues(vehicle, v, profile))(jnp.asarray(speeds, dtype=float))


class LinearCriticalSpeed(eqx.Module):
    """Result of `linear_critical_speed` (SI units).

    speed: V_crit, m/s (inf where no crossing was found; differentiable where found);
    frequency: hunting frequency at V_crit, Hz; eigenvalue: the critical eigenvalue, 1/s;
    eigenvector: its right eigenvector (state order of `Layout.dof_names`, positions then
    velocities); found: a crossing exists in the range; stable_at_low: alpha < 0 at the lowest
    speed; speed_range: (low, high), m/s.
    """

    speed: Float[Array, ""]
    frequency: Float[Array, ""]
    eigenvalue: Complex[Array, ""]
    eigenvector: Complex[Array, "s"]
    found: Bool[Array, ""]
    stable_at_low: Bool[Array, ""]
    speed_range: tuple = eqx.field(static=True)

    @property
    def message(self) -> str:
        lo, hi = self.speed_range
        if not bool(self.stable_at_low):
            return f"unstable already at the lowest speed of the range, {lo:g} m/s"
        if not bool(self.found):
            return f"stable over the whole range {lo:g}-{hi:g} m/s: no linear critical speed below {hi:g} m/s"
        return f"linear critical speed {float(self.speed):.2f} m/s ({float(self.speed) * 3.6:.1f} km/h), {float(self.frequency):.2f} Hz"


@eqx.filter_jit
def _critical(vehicle, lo, hi, n_grid: int, n_bisect: int, profile=None, track=None):
    def alpha(veh, v, prof, trk):
        return jnp.max(jnp.real(jnp.linalg.eigvals(jacobian(veh, v, trk, profile=prof))))

    grid = jnp.linspace(lo, hi, n_grid)
    frozen, frozen_profile, frozen_track = jax.lax.stop_gradient((vehicle, profile, track))
    alphas = jax.vmap(lambda v: alpha(frozen, v, frozen_profile, frozen_track))(grid)
    crossing = (alphas[:-1] < 0) & (alphas[1:] >= 0)
    found = jnp.any(crossing) & (alphas[0] < 0)
    k = jnp.argmax(crossing)
    a, b = grid[k], grid[k + 1]

    def bisect(_, ab):
        a, b = ab
        m = 0.5 * (a + b)
        neg = alpha(frozen, m, frozen_profile, frozen_track) < 0
        return jnp.where(neg, m, a), jnp.where(neg, b, m)

    a, b = jax.lax.fori_loop(0, n_bisect, bisect, (a, b))
    v_star = jax.lax.stop_gradient(0.5 * (a + b))
    dalpha_dv = jax.lax.stop_gradient(jax.grad(lambda v: alpha(frozen, v, frozen_profile, frozen_track))(v_star))
    # implicit derivative in theta (vehicle, profile table and track data)
    v_crit = v_star - alpha(vehicle, v_star, profile, track) / dalpha_dv
    lam, vec = jnp.linalg.eig(jax.lax.stop_gradient(jacobian(frozen, v_star, frozen_track, profile=frozen_profile)))
    i = jnp.argmax(jnp.real(lam) + 1e-9 * jnp.imag(lam))  # the member of the pair with Im > 0
    return dict(
        speed=jnp.where(found, v_crit, jnp.inf),
        frequency=jnp.where(found, jnp.abs(jnp.imag(lam[i])) / (2 * jnp.pi), jnp.nan),
        eigenvalue=lam[i],
        eigenvector=vec[:, i],
        found=found,
        stable_at_low=alphas[0] < 0,
    )


def linear_critical_speed(vehicle: Vehicle, *, speed_range=(5.0, 200.0), n_grid: int = 40, n_bisect: int = 40,
                          contact: str = "conical", profile=None, track: Track | None = None) -> LinearCriticalSpeed:
    """The linear critical speed V_crit (m/s) of `vehicle` on ideal tangent track.

    **Arguments:** speed_range (m/s): the scanned interval; n_grid: scan points; n_bisect:
    bisection steps in the bracketing interval (resolution (hi - lo)/(n_grid - 1)/2^n_bisect).
    `jax.grad(lambda v: linear_critical_speed(v).speed)(vehicle)` gives dV_crit/dtheta for every
    parameter (implicit differentiation). A vehicle stable over the whole range has
    `found == False` and speed = inf (see `.message`); its gradient is then zero (not
    informative: widen the range). contact="profile" linearises the profile tier (default
    S1002 / 60E1 1:40, or `profile`) about the centred wheelset; `track` (default ideal straight
    track of 1435 mm) sets the gauge at which it is linearised, and the gradient flows into the
    track data too (dV_crit/dG by implicit differentiation).
    """
    lo, hi = (float(s) for s in speed_range)
    if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi):
        raise ValueError(f"speed_range = {speed_range!r} m/s is not allowed; it must be (low, high) with 0 < low < high.")
    if not (isinstance(n_grid, int) and n_grid >= 2):
        raise ValueError(f"n_grid = {n_grid!r} is not allowed; it must be an integer >= 2.")
    from ..vehicle._dynamics import resolve_profile

    profile = resolve_profile(contact, profile, track)
    fields = _critical(vehicle, jnp.asarray(lo), jnp.asarray(hi), n_grid, n_bisect, profile, track)  # lo, hi traced: one compile
    return LinearCriticalSpeed(**fields, speed_range=(lo, hi))
