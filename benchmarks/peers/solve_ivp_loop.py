"""solve_ivp peer: `scipy.integrate.solve_ivp` in a plain Python loop over realisations.

What a user would write first: the right-hand side is the port `numba_rk4.rhs_alloc`
(identical equations to `railjax.VehicleDynamics.evaluate`), either numba-compiled (the strong
form: the cost left is scipy's Python-level stepping) or, with NUMBA_DISABLE_JIT=1, the same code
interpreted as plain Python (about 0.5 ms per evaluation; benchmarks/monte_carlo.py runs both). Solver: RK45 (Dormand-Prince 5(4), the same
family as railjax's Tsit5) with railjax's Monte-Carlo tolerances (`MC_SOLVER_OPTIONS`: rtol
1e-4, atol 1e-7), railjax's first step (1e-4 s) and largest step (dtmax 5 ms); states at the
saved instants from solve_ivp's dense output (`t_eval`, like diffrax's SaveAt(ts)), margins from
the numba port at those states.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from railjax.montecarlo import MC_SOLVER_OPTIONS

from .common import Problem, save_times
from .numba_rk4 import margins_at, rhs_alloc


def crossing(problem: Problem, Tr: np.ndarray, *, n_save: int = 1001, rtol=None, atol=None, method="RK45"):
    """One realisation: (margins (n_save, W), number of RHS evaluations, success)."""
    rtol = MC_SOLVER_OPTIONS.rtol if rtol is None else rtol
    atol = MC_SOLVER_OPTIONS.atol if atol is None else atol
    P, I, E, Tc, G = problem.P, problem.I, problem.E, problem.Tc, problem.G
    Tr = np.ascontiguousarray(Tr, dtype=float)

    def fun(t, y):
        return rhs_alloc(t, y, P, I, E, Tc, Tr, G)

    ts = save_times(problem.duration, n_save)
    sol = solve_ivp(fun, (0.0, problem.duration), problem.y0, method=method, t_eval=ts, rtol=rtol, atol=atol,
                    first_step=MC_SOLVER_OPTIONS.dt0, max_step=MC_SOLVER_OPTIONS.dtmax)
    if not sol.success or sol.y.shape[1] != n_save:
        W = problem.n_wheelsets
        return np.full((n_save, W), np.nan), sol.nfev, False
    margins = margins_at(ts, np.ascontiguousarray(sol.y.T), P, I, E, Tc, Tr, G)
    return margins, sol.nfev, True


def run(problem: Problem, Tr: np.ndarray, *, n_save: int = 1001, keep_trace: bool = False, **kwargs):
    """Loop over realisations Tr (n, 3, n_samples): (min_margin (n, W), trace or None, ok (n,), mean nfev)."""
    mins, traces, oks, nfev = [], [], [], []
    for r in range(Tr.shape[0]):
        m, nf, ok = crossing(problem, Tr[r], n_save=n_save, **kwargs)
        mins.append(m.min(axis=0))
        oks.append(ok)
        nfev.append(nf)
        if keep_trace:
            traces.append(m)
    return np.array(mins), (np.array(traces) if keep_trace else None), np.array(oks), float(np.mean(nfev))
