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
import numpy as np
from jax import lax
from jaxtyping import Array, Float


# The Hermite basis functions on [0, 1] as polynomial coefficients of (1, t, t^2, ..., t^5), one
# column each, evaluated together by Horner's rule (a few array operations for all of them):
_CUBIC = (  # weights of (p1, m1, p2, m2) in f, df/dt, d2f/dt2
    ((1, 0, -3, 2), (0, 1, -2, 1), (0, 0, 3, -2), (0, 0, -1, 1)),
    ((0, -6, 6), (1, -4, 3), (0, 6, -6), (0, -2, 3)),
    ((-6, 12), (-4, 6), (6, -12), (-2, 6)),
)
_QUINTIC = (  # weights of (p1, p2, m1, m2, c1, c2) in f; of (p1 - p2, m1, m2, c1, c2) in df/dt, d2f/dt2
    ((1, 0, 0, -10, 15, -6), (0, 0, 0, 10, -15, 6), (0, 1, 0, -6, 8, -3), (0, 0, 0, -4, 7, -3),
     (0, 0, 0.5, -1.5, 1.5, -0.5), (0, 0, 0, 0.5, -1, 0.5)),
    ((0, 0, -30, 60, -30), (1, 0, -18, 32, -15), (0, 0, -12, 28, -15), (0, 1, -4.5, 6, -2.5), (0, 0, 1.5, -4, 2.5)),
    ((0, -60, 180, -120), (0, -36, 96, -60), (0, -24, 84, -60), (1, -9, 18, -10), (0, 3, -12, 10)),
)


def _basis_table():
    columns, index = [], []
    for family in (_CUBIC, _QUINTIC):
        rows = []
        for derivative in family:
            rows.append(tuple(range(len(columns), len(columns) + len(derivative))))
            columns.extend(derivative)
        index.append(tuple(rows))
    table = np.zeros((6, len(columns)))
    for k, c in enumerate(columns):
        table[: len(c), k] = c
    return table, index[0], index[1]


_BASIS, _CUBIC_INDEX, _QUINTIC_INDEX = _basis_table()


class Stencil(NamedTuple):
    """Where query points x fall on a uniform grid of n samples: s = (x - x_start) / dx, the
    interval index i with t = s - i in [0, 1], and the rows (i - 1, i, i + 1, i + 2) of its
    four-sample stencil, clamped to the data (the first / last sample repeated beyond it).
    One stencil serves every field sampled on the grid (`Track.at` looks up eight).
    `basis` (x.shape + (29,)): every Hermite basis function at t (`_CUBIC`, `_QUINTIC`)."""

    s: Array
    inside: Array
    t: Array
    rows: tuple
    n: int
    dx: float
    basis: Array


def stencil(n: int, x_start, dx, x) -> Stencil:
    s = (jnp.asarray(x) - x_start) / dx
    inside = (s >= 0.0) & (s <= n - 1)
    s_c = jnp.clip(s, 0.0, n - 1 - 1e-12)
    i = jnp.floor(s_c).astype(jnp.int32)
    rows = (jnp.maximum(i - 1, 0), i, jnp.minimum(i + 1, n - 1), jnp.minimum(i + 2, n - 1))
    t = s_c - i
    tc = t[..., None]
    basis = jnp.asarray(_BASIS[5], dtype=t.dtype)
    for power in range(4, -1, -1):  # Horner: ((c5 t + c4) t + ...) t + c0, every column at once
        basis = basis * tc + _BASIS[power]
    return Stencil(s, inside, t, rows, n, dx, basis)


def _points(values, st: Stencil):
    """The stencil's four samples p0..p3 of stacked fields (n, F), each x.shape + (F,)."""
    rows = jnp.stack(st.rows)  # one gather of the four rows of every column
    p = values.at[rows].get(mode="promise_in_bounds")  # rows are clamped
    return p[0], p[1], p[2], p[3]


def _dot(st: Stencil, columns, points):
    """sum_k basis_k(t) * point_k over the basis functions `columns` of the stencil's table."""
    w = [lax.slice_in_dim(st.basis, k, k + 1, axis=-1) for k in columns]  # x.shape + (1,): one op each
    out = w[0] * points[0]
    for wk, p in zip(w[1:], points[1:]):
        out = out + wk * p
    return out


def _outside(values, st: Stencil, f, df, d2f):
    s, inside = st.s[..., None], st.inside[..., None]
    f = jnp.where(s < 0.0, values[0], jnp.where(s > st.n - 1, values[-1], f))
    return f, jnp.where(inside, df / st.dx, 0.0), jnp.where(inside, d2f / st.dx**2, 0.0)


def _columns(interpolate):
    """Let `interpolate` (written for stacked fields (n, F)) take a single field (n,) too."""

    def wrapped(values, st):
        if values.ndim == 2:
            return interpolate(values, st)
        return tuple(r[..., 0] for r in interpolate(values[:, None], st))

    wrapped.__doc__ = interpolate.__doc__
    return wrapped


@_columns
def cubic_at(values: Float[Array, "n *fields"], st: Stencil) -> tuple[Array, Array, Array]:
    """`hermite_uniform` on a precomputed `stencil`; values (n,) or several fields stacked as
    columns (n, F), each interpolated alike: results with x.shape (+ (F,))."""
    p0, p1, p2, p3 = _points(values, st)
    nodes = (p1, 0.5 * (p2 - p0), p2, 0.5 * (p3 - p1))  # values and slopes m at both ends
    f, df, d2f = (_dot(st, columns, nodes) for columns in _CUBIC_INDEX)
    return _outside(values, st, f, df, d2f)


@_columns
def quintic_at(values: Float[Array, "n *fields"], st: Stencil) -> tuple[Array, Array, Array]:
    """`hermite_uniform_c2` on a precomputed `stencil` (values as for `cubic_at`)."""
    p0, p1, p2, p3 = _points(values, st)
    m1, m2 = 0.5 * (p2 - p0), 0.5 * (p3 - p1)
    c1, c2 = p2 - 2.0 * p1 + p0, p3 - 2.0 * p2 + p1
    f = _dot(st, _QUINTIC_INDEX[0], (p1, p2, m1, m2, c1, c2))
    df, d2f = (_dot(st, columns, (p1 - p2, m1, m2, c1, c2)) for columns in _QUINTIC_INDEX[1:])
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
