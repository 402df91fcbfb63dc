"""The minimum of a sampled smooth signal, refined between the samples.

A crossing's margin is known at discrete instants (saved, or the solver's steps), but its minimum generally
falls between them; taking the smallest sample biases the minimum upwards (by m'' h^2 / 8 for
spacing h) and P_STS with it. With the signal's rate saved too, the cubic Hermite interpolant
through (t_k, m_k, m'_k) is fourth-order accurate, and its minimum on each interval has a
closed form (a root of a quadratic), so the refined minimum converges as h^4 instead of h^2.
"""

from __future__ import annotations

from typing import Callable

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float


def hermite_minimum(ts: Float[Array, "T"], values: Float[Array, "T ..."], rates: Float[Array, "T ..."]) -> Float[Array, "..."]:
    """Minimum over [t_0, t_{T-1}] of the cubic Hermite interpolant of samples and rates.

    On the interval [t_k, t_k + h], with s = (t - t_k) / h in [0, 1]:
        p(s) = m_k + h m'_k s + (3 (m_{k+1} - m_k) - h (2 m'_k + m'_{k+1})) s^2
               + (2 (m_k - m_{k+1}) + h (m'_k + m'_{k+1})) s^3,
    whose interior extrema are the roots of p'(s) = 0. The minimum over the interval is the
    least of p(0), p(1) and p at the roots clipped to [0, 1] (a clipped or complex root only
    repeats an end point, so every candidate is a value of p on the interval).

    **Arguments:** ts (T,) increasing times; values and rates (T, ...) the signal and its time
    derivative at ts (leading axis: time; the other axes are independent signals).
    **Returns:** the minimum of each signal (...); never above the smallest sample.
    """
    h = jnp.diff(ts).reshape((-1,) + (1,) * (values.ndim - 1))
    m0, m1 = values[:-1], values[1:]
    d0, d1 = h * rates[:-1], h * rates[1:]
    c = d0
    b = 3.0 * (m1 - m0) - 2.0 * d0 - d1
    a = 2.0 * (m0 - m1) + d0 + d1

    def p(s):
        return ((a * s + b) * s + c) * s + m0

    disc = jnp.maximum(b * b - 3.0 * a * c, 0.0)
    root = jnp.sqrt(disc)
    cubic = jnp.abs(a) > 1e-12 * (jnp.abs(b) + jnp.abs(c) + 1e-300)
    safe_a = jnp.where(cubic, a, 1.0)
    s1 = jnp.where(cubic, (-b + root) / (3.0 * safe_a), 0.0)
    s2 = jnp.where(cubic, (-b - root) / (3.0 * safe_a), 0.0)
    quadratic = ~cubic & (jnp.abs(b) > 0)
    s3 = jnp.where(quadratic, -c / (2.0 * jnp.where(quadratic, b, 1.0)), 0.0)
    candidates = [m0, m1] + [p(jnp.clip(s, 0.0, 1.0)) for s in (s1, s2, s3)]
    per_interval = jnp.min(jnp.stack(candidates), axis=0)
    return jnp.min(per_interval, axis=0)


class RefinedMinimum(diffrax.AbstractAdaptiveSolver, diffrax.AbstractWrappedSolver):
    """A diffrax solver that carries the refined running minimum of a signal along the solve.

    Wraps `solver` (its steps, error estimates and dense output are unchanged). On every step
    [t0, t1] the signal s(t, y) = (values, rates) is evaluated at `substeps` equally spaced
    points of the step's dense output, and the minimum of the cubic Hermite interpolant through
    them and the step's start (`hermite_minimum`) is folded into the minimum carried in the
    solver state. diffrax keeps a step's solver state only when it accepts the step, so the
    carried minimum is over accepted steps, i.e. over the computed trajectory [t_start, t_end].

    Compared with saving the signal on a fine fixed grid and refining afterwards: no save
    buffer, `substeps` signal evaluations per step (each step's rejected tries included), and
    the refinement follows the step size (finest where the dynamics are sharpest).

    Read the result with `SaveAt(solver_state=True)`: `RefinedMinimum.minimum(sol.solver_state)`.
    """

    solver: diffrax.AbstractAdaptiveSolver
    signal: Callable
    substeps: int = eqx.field(static=True, default=4)
    scan_kind: str | None = None  # passed on to a Runge-Kutta `solver` (diffrax.ForwardMode sets it)

    def _inner(self):
        if self.scan_kind is None or not hasattr(self.solver, "scan_kind"):
            return self.solver
        return eqx.tree_at(lambda s: s.scan_kind, self.solver, self.scan_kind, is_leaf=lambda x: x is None)

    @property
    def term_structure(self):
        return self.solver.term_structure

    @property
    def interpolation_cls(self):  # pyright: ignore
        return self.solver.interpolation_cls

    @property
    def term_compatible_contr_kwargs(self):
        return self.solver.term_compatible_contr_kwargs

    def order(self, terms):
        return self.solver.order(terms)

    def strong_order(self, terms):
        return self.solver.strong_order(terms)

    def error_order(self, terms):
        return self.solver.error_order(terms)

    def init(self, terms, t0, t1, y0, args):
        values, rates = self.signal(t0, y0)
        return self._inner().init(terms, t0, t1, y0, args), values, values, rates

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        inner, minimum, values0, rates0 = solver_state
        y1, y_error, dense_info, inner, result = self._inner().step(terms, t0, t1, y0, args, inner, made_jump)
        interpolation = self.solver.interpolation_cls(t0=t0, t1=t1, **dense_info)
        ts = t0 + (t1 - t0) * jnp.arange(1, self.substeps + 1, dtype=jnp.result_type(t0)) / self.substeps
        ys = jax.vmap(interpolation.evaluate)(ts[:-1])
        ys = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, b[None]]), ys, y1)  # the end: y1 itself
        values, rates = jax.vmap(self.signal)(ts, ys)
        all_ts = jnp.concatenate([jnp.reshape(t0, (1,)).astype(ts.dtype), ts])
        all_values = jnp.concatenate([values0[None], values])
        all_rates = jnp.concatenate([rates0[None], rates])
        minimum = jnp.minimum(minimum, hermite_minimum(all_ts, all_values, all_rates))
        return y1, y_error, dense_info, (inner, minimum, values[-1], rates[-1]), result

    def func(self, terms, t0, y0, args):
        return self.solver.func(terms, t0, y0, args)

    @staticmethod
    def minimum(solver_state):
        """The refined minimum carried in a final solver state (`SaveAt(solver_state=True)`)."""
        return solver_state[1]
