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

from typing import NamedTuple

import jax.numpy as jnp
from jaxtyping import Array, Float


class Stencil(NamedTuple):
    """Where query points x fall on a uniform grid of n samples: s = (x - x_start) / dx, the
    interval index i with t = s - i in [0, 1], and the rows (i - 1, i, i + 1, i + 2) of its
    four-sample stencil, clamped to the data (the first / last sample repeated beyond it).
    One stencil serves every field sampled on the grid (`Track.at` looks up eight)."""

    s: Array
    inside: Array
    t: Array
    rows: tuple
    n: int
    dx: float
    cubic: tuple  # the cubic Hermite basis at t: weights of (p1, m1, p2, m2) in f, df/dt, d2f/dt2
    quintic: tuple  # the quintic's: weights of (p1 - p2, m1, m2, c1, c2) in df, d2f and of all six in f


def stencil(n: int, x_start, dx, x) -> Stencil:
    s = (jnp.asarray(x) - x_start) / dx
    inside = (s >= 0.0) & (s <= n - 1)
    s_c = jnp.clip(s, 0.0, n - 1 - 1e-12)
    i = jnp.floor(s_c).astype(jnp.int32)
    rows = (jnp.maximum(i - 1, 0), i, jnp.minimum(i + 1, n - 1), jnp.minimum(i + 2, n - 1))
    t = s_c - i
    t2 = t * t
    t3 = t2 * t
    t4 = t3 * t
    t5 = t4 * t
    cubic = (
        (2 * t3 - 3 * t2 + 1, t3 - 2 * t2 + t, -2 * t3 + 3 * t2, t3 - t2),
        (6 * t2 - 6 * t, 3 * t2 - 4 * t + 1, -6 * t2 + 6 * t, 3 * t2 - 2 * t),
        (12 * t - 6, 6 * t - 4, -12 * t + 6, 6 * t - 2),
    )
    # quintic basis: value at 0 / 1, slope at 0 / 1, second derivative at 0 / 1
    quintic = (
        (1 - 10 * t3 + 15 * t4 - 6 * t5, 10 * t3 - 15 * t4 + 6 * t5, t - 6 * t3 + 8 * t4 - 3 * t5,
         -4 * t3 + 7 * t4 - 3 * t5, 0.5 * t2 - 1.5 * t3 + 1.5 * t4 - 0.5 * t5, 0.5 * t3 - t4 + 0.5 * t5),
        (-30 * t2 + 60 * t3 - 30 * t4, 1 - 18 * t2 + 32 * t3 - 15 * t4, -12 * t2 + 28 * t3 - 15 * t4,
         t - 4.5 * t2 + 6 * t3 - 2.5 * t4, 1.5 * t2 - 4 * t3 + 2.5 * t4),
        (-60 * t + 180 * t2 - 120 * t3, -36 * t + 96 * t2 - 60 * t3, -24 * t + 84 * t2 - 60 * t3,
         1 - 9 * t + 18 * t2 - 10 * t3, 3 * t - 12 * t2 + 10 * t3),
    )
    return Stencil(s, inside, t, rows, n, dx, cubic, quintic)


def _points(values, st: Stencil):
    return tuple(values.at[r].get(mode="promise_in_bounds") for r in st.rows)  # rows are clamped


def _dot(weights, points):
    out = weights[0] * points[0]
    for w, p in zip(weights[1:], points[1:]):
        out = out + w * p
    return out


def _outside(values, st: Stencil, f, df, d2f):
    f = jnp.where(st.s < 0.0, values[0], jnp.where(st.s > st.n - 1, values[-1], f))
    return f, jnp.where(st.inside, df / st.dx, 0.0), jnp.where(st.inside, d2f / st.dx**2, 0.0)


def cubic_at(values: Float[Array, "n"], st: Stencil) -> tuple[Array, Array, Array]:
    """`hermite_uniform` on a precomputed `stencil`."""
    p0, p1, p2, p3 = _points(values, st)
    nodes = (p1, 0.5 * (p2 - p0), p2, 0.5 * (p3 - p1))  # values and slopes m at both ends
    f, df, d2f = (_dot(w, nodes) for w in st.cubic)
    return _outside(values, st, f, df, d2f)


def quintic_at(values: Float[Array, "n"], st: Stencil) -> tuple[Array, Array, Array]:
    """`hermite_uniform_c2` on a precomputed `stencil`."""
    p0, p1, p2, p3 = _points(values, st)
    m1, m2 = 0.5 * (p2 - p0), 0.5 * (p3 - p1)
    c1, c2 = p2 - 2.0 * p1 + p0, p3 - 2.0 * p2 + p1
    f = _dot(st.quintic[0], (p1, p2, m1, m2, c1, c2))
    df, d2f = (_dot(w, (p1 - p2, m1, m2, c1, c2)) for w in st.quintic[1:])
    return _outside(values, st, f, df, d2f)


def hermite_uniform(values: Float[Array, "n"], x_start, dx, x) -> tuple[Array, Array, Array]:
    """Value, first and second derivative of the C1 cubic through `values` at x (m).

    **Arguments:** values sampled at x_start + k dx (k = 0..n-1); x: query points (any shape).
    **Returns:** (f, df/dx, d2f/dx2) with the shape of x.
    """
    return cubic_at(values, stencil(values.shape[0], x_start, dx, x))


def hermite_uniform_c2(values: Float[Array, "n"], x_start, dx, x) -> tuple[Array, Array, Array]:
    """Value, first and second derivative of the C2 quintic through `values` at x (m).

    On [p1, p2] with t in [0, 1]: f = sum of the quintic Hermite basis functions times
    (p1, m1, c1) at t = 0 and (p2, m2, c2) at t = 1 (module docstring). Same arguments and
    returns as `hermite_uniform`.
    """
    return quintic_at(values, stencil(values.shape[0], x_start, dx, x))
