"""Creepages, Kalker's linear creep forces, and Vermeulen-Johnson saturation.

Conventions (track frame, forces exerted by the rail on the wheel):
    F_x  = -f11 xi_x
    F_y  = -f22 xi_y - f23 phi
    M_z  =  f23 xi_y - f33 phi
(Kalker 1967; Garg & Dukkipati, *Dynamics of Railway Vehicle Systems*, 1984, ch. 4).
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float


class CreepCoefficients(NamedTuple):
    """Kalker's linear creep coefficients: f11, f22 (N), f23 (N m), f33 (N m^2)."""

    f11: Float[Array, "..."]
    f22: Float[Array, "..."]
    f23: Float[Array, "..."]
    f33: Float[Array, "..."]


class Creepages(NamedTuple):
    """Longitudinal and lateral creepage (-) and spin (1/m) of each wheel."""

    longitudinal: Float[Array, "... 2"]
    lateral: Float[Array, "... 2"]
    spin: Float[Array, "... 2"]


class CreepForces(NamedTuple):
    """Creep forces on each wheel, N, and spin moment, N m (rail on wheel, track frame)."""

    longitudinal: Float[Array, "... 2"]
    lateral: Float[Array, "... 2"]
    spin_moment: Float[Array, "... 2"]


_SIDE = np.array([1.0, -1.0])  # left wheel at y = +b, right at y = -b (numpy: importing railjax must not start the JAX backend)


def wheelset_creepages(
    speed, wheel_radius, half_distance, delta_r, gamma, lateral_velocity, roll_rate, yaw, yaw_rate
) -> Creepages:
    """Linearised creepages of a wheelset rolling at speed V (Garg & Dukkipati 1984, eq. 4.x).

    With s = +1 (left) / -1 (right):
        xi_x = -delta_r / r0 - s b psi_dot / V
        xi_y = (u_dot + r0 phi_dot) / V - psi
        phi  = psi_dot / V - s gamma / r0
    u_dot: lateral velocity relative to the track (m/s); phi_dot: roll rate (rad/s);
    psi, psi_dot: yaw and yaw rate relative to the track (rad, rad/s). The wheelset spins at
    V / r0 (its spin is not a degree of freedom).
    """
    lat = (lateral_velocity + wheel_radius * roll_rate) / speed - yaw
    lon = -delta_r / wheel_radius - _SIDE * half_distance * yaw_rate[..., None] / speed
    spin = yaw_rate[..., None] / speed - _SIDE * gamma / wheel_radius
    return Creepages(lon, jnp.broadcast_to(lat[..., None], lon.shape), spin)


def linear_creep_forces(creep: Creepages, coeff: CreepCoefficients) -> CreepForces:
    """Kalker's linear theory: F_x = -f11 xi_x, F_y = -f22 xi_y - f23 phi, M_z = f23 xi_y - f33 phi."""
    fx = -coeff.f11 * creep.longitudinal
    fy = -coeff.f22 * creep.lateral - coeff.f23 * creep.spin
    mz = coeff.f23 * creep.lateral - coeff.f33 * creep.spin
    return CreepForces(fx, fy, mz)


def vermeulen_johnson_factor(linear_force_magnitude, friction_limit):
    """Saturation factor s so that |F| = s |F_lin| <= mu N (Vermeulen & Johnson 1964, in the
    form used with Kalker's coefficients by Shen, Hedrick & Elkins 1983):

        tau = |F_lin| / (mu N);   |F| / |F_lin| = 1 - tau/3 + tau^2/27  (tau < 3),  1/tau  (tau >= 3)

    so |F| = mu N (tau - tau^2/3 + tau^3/27), saturating smoothly (C1) at mu N for tau = 3.
    """
    limit = jnp.maximum(friction_limit, 1e-12)
    tau = linear_force_magnitude / limit
    tau_safe = jnp.maximum(tau, 3.0)
    return jnp.where(tau < 3.0, 1.0 - tau / 3.0 + tau**2 / 27.0, 1.0 / tau_safe)


def saturate(forces: CreepForces, normal_load, friction_coefficient) -> CreepForces:
    """Scale the tangential force (and the spin moment with it) by the Vermeulen-Johnson factor."""
    sq = forces.longitudinal**2 + forces.lateral**2
    positive = sq > 0
    magnitude = jnp.where(positive, jnp.sqrt(jnp.where(positive, sq, 1.0)), 0.0)  # double-where
    s = vermeulen_johnson_factor(magnitude, friction_coefficient * normal_load)
    return CreepForces(forces.longitudinal * s, forces.lateral * s, forces.spin_moment * s)
