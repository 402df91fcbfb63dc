"""Interpolation of track data sampled on a uniform grid, usable inside jit.

Two Hermite interpolants on the same four-sample stencil p0..p3 around the interval [p1, p2],
with centred finite differences as node derivatives (grid units):
    m_k = (p_{k+1} - p_{k-1}) / 2,    c_k = p_{k+1} - 2 p_k + p_{k-1}.
* `hermite_uniform`: the cubic through (p, m) at both ends (Catmull-Rom): C1, so an adaptive
  solver meets no kinks in values or slopes; its second derivative jumps at every sample.
* `hermite_uniform_c2`: the quintic through (p, m, c) at both ends: C2, its second derivative is
  continuous. Used where the second derivative enters the equations of motion (the alignment
  curvature enters the wheelset yaw creepage): with the cubic, the curvature jumps at every
  0.1 m sample made Tsit5 reject about two thirds of its steps over the default turnout
  (benchmarks/README.md, "Track interpolation").
Both reproduce quadratics exactly. Outside the data the first or last value is held (zero
derivatives). The Hermite form: Fritsch & Carlson (1980); the quintic basis: e.g. Mortenson,
*Geometric Modeling* (1985), section 3.
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, Float


def _stencil(values, x_start, dx, x):
    n = values.shape[0]
    s = (jnp.asarray(x) - x_start) / dx
    inside = (s >= 0.0) & (s <= n - 1)
    s_c = jnp.clip(s, 0.0, n - 1 - 1e-12)
    i = jnp.floor(s_c).astype(jnp.int32)
    padded = jnp.concatenate([values[:1], values, values[-1:]])
    p = (padded[i], padded[i + 1], padded[i + 2], padded[jnp.minimum(i + 3, n + 1)])
    return s, inside, s_c - i, p


def _outside(values, s, inside, dx, f, df, d2f):
    n = values.shape[0]
    f = jnp.where(s < 0.0, values[0], jnp.where(s > n - 1, values[-1], f))
    return f, jnp.where(inside, df / dx, 0.0), jnp.where(inside, d2f / dx**2, 0.0)


def hermite_uniform(values: Float[Array, "n"], x_start, dx, x) -> tuple[Array, Array, Array]:
    """Value, first and second derivative of the C1 cubic through `values` at x (m).

    **Arguments:** values sampled at x_start + k dx (k = 0..n-1); x: query points (any shape).
    **Returns:** (f, df/dx, d2f/dx2) with the shape of x.
    """
    s, inside, t, (p0, p1, p2, p3) = _stencil(values, x_start, dx, x)
    m1, m2 = 0.5 * (p2 - p0), 0.5 * (p3 - p1)
    t2, t3 = t * t, t * t * t
    f = (2 * t3 - 3 * t2 + 1) * p1 + (t3 - 2 * t2 + t) * m1 + (-2 * t3 + 3 * t2) * p2 + (t3 - t2) * m2
    df = (6 * t2 - 6 * t) * p1 + (3 * t2 - 4 * t + 1) * m1 + (-6 * t2 + 6 * t) * p2 + (3 * t2 - 2 * t) * m2
    d2f = (12 * t - 6) * p1 + (6 * t - 4) * m1 + (-12 * t + 6) * p2 + (6 * t - 2) * m2
    return _outside(values, s, inside, dx, f, df, d2f)


def hermite_uniform_c2(values: Float[Array, "n"], x_start, dx, x) -> tuple[Array, Array, Array]:
    """Value, first and second derivative of the C2 quintic through `values` at x (m).

    On [p1, p2] with t in [0, 1]: f = sum of the quintic Hermite basis functions times
    (p1, m1, c1) at t = 0 and (p2, m2, c2) at t = 1 (module docstring). Same arguments and
    returns as `hermite_uniform`.
    """
    s, inside, t, (p0, p1, p2, p3) = _stencil(values, x_start, dx, x)
    m1, m2 = 0.5 * (p2 - p0), 0.5 * (p3 - p1)
    c1, c2 = p2 - 2.0 * p1 + p0, p3 - 2.0 * p2 + p1
    t2 = t * t
    t3 = t2 * t
    t4 = t3 * t
    t5 = t4 * t
    # basis: value at 0 / 1, slope at 0 / 1, second derivative at 0 / 1
    f = ((1 - 10 * t3 + 15 * t4 - 6 * t5) * p1 + (10 * t3 - 15 * t4 + 6 * t5) * p2
         + (t - 6 * t3 + 8 * t4 - 3 * t5) * m1 + (-4 * t3 + 7 * t4 - 3 * t5) * m2
         + (0.5 * t2 - 1.5 * t3 + 1.5 * t4 - 0.5 * t5) * c1 + (0.5 * t3 - t4 + 0.5 * t5) * c2)
    df = ((-30 * t2 + 60 * t3 - 30 * t4) * (p1 - p2)
          + (1 - 18 * t2 + 32 * t3 - 15 * t4) * m1 + (-12 * t2 + 28 * t3 - 15 * t4) * m2
          + (t - 4.5 * t2 + 6 * t3 - 2.5 * t4) * c1 + (1.5 * t2 - 4 * t3 + 2.5 * t4) * c2)
    d2f = ((-60 * t + 180 * t2 - 120 * t3) * (p1 - p2)
           + (-36 * t + 96 * t2 - 60 * t3) * m1 + (-24 * t + 84 * t2 - 60 * t3) * m2
           + (1 - 9 * t + 18 * t2 - 10 * t3) * c1 + (3 * t - 12 * t2 + 10 * t3) * c2)
    return _outside(values, s, inside, dx, f, df, d2f)
