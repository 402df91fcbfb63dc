"""Vertical track support under a wheel.

Default tier: the point stiffness of an infinite Euler-Bernoulli rail on a Winkler foundation
of modulus k (N/m per m of rail). The static deflection under a point load P is
w0 = P beta / (2 k), beta = (k / (4 EI))^(1/4) (Hetenyi 1946; Knothe & Stichel 2017, ch. 8), so

    K = P / w0 = 2 (4 EI)^(1/4) k^(3/4)    [N/m].
"""

from __future__ import annotations

import jax.numpy as jnp

RAIL_60E1_BENDING_STIFFNESS = 2.1e11 * 3.0383e-5
"""EI of a 60E1 rail about its horizontal axis, N m^2 (I_y = 3038.3 cm^4, EN 13674-1; E = 210 GPa)."""


def winkler_point_stiffness(bending_stiffness, foundation_modulus):
    """Point stiffness K = 2 (4 EI)^(1/4) k^(3/4) (N/m) of a rail (EI, N m^2) on a Winkler
    foundation (k, N/m^2). Plain arithmetic: floats stay floats (module constants are computed
    at import without starting the JAX backend), arrays and tracers stay arrays."""
    return 2.0 * (4.0 * bending_stiffness) ** 0.25 * foundation_modulus**0.75


def winkler_foundation_modulus(bending_stiffness, point_stiffness):
    """Inverse of `winkler_point_stiffness`: k = (K / (2 (4 EI)^(1/4)))^(4/3), N/m^2."""
    return (jnp.asarray(point_stiffness) / (2.0 * (4.0 * jnp.asarray(bending_stiffness)) ** 0.25)) ** (4.0 / 3.0)
