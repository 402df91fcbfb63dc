"""lax.scan peer: railjax's own `VehicleDynamics.evaluate` under a hand-written fixed-step RK4.

The JAX ceiling with no solver bookkeeping: no error control, no step-size controller, no
dense output or SaveAt machinery. Per realisation (inside `jax.vmap`): the track of
`generator.realisation(turnout, key, k)`, `VehicleDynamics.build`, `railjax.initial_state`; an
outer `lax.scan` over the save intervals of railjax's Monte-Carlo grid (t_k = duration k /
(n_save - 1)) and an inner `lax.fori_loop` of `substeps` RK4 steps per interval. The margins
at t_k are read from the `ContactState` of the first RK4 stage of each interval (an evaluation
at exactly (t_k, y_k)), the last one from one more `evaluate`. Jitted once per chunk shape
(`eqx.filter_jit`), realisations processed in chunks of `batch_size` like `railjax.monte_carlo`.
Same step, same save grid and same operation order as `numba_rk4.rk4_crossing`. The four RK4
stages are traced inline by default (`unroll=True`, the fastest at run time); `unroll=False` runs
three of them in a `fori_loop`, which compiles faster (the tests use it).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

import railjax
from railjax import VehicleDynamics, initial_state

_STAGE_TIME = (0.0, 0.5, 0.5, 1.0)  # c_s of the classical RK4 tableau
_STAGE_NEXT = (0.5, 0.5, 1.0, 0.0)  # a_{s+1,s}: the next stage's state is y + (a h) k_s
_STAGE_WEIGHT = (1.0, 2.0, 2.0, 1.0)  # b_s * 6


def _rk4_step(dyn, t, y, h, unroll):
    """One classical RK4 step from (t, y); returns (y_new, flange margins at (t, y)).

    Operation order of `numba_rk4.rk4_crossing`: y_s = y + (a h) k, sum = ((k1 + 2 k2) + 2 k3) + k4,
    y_new = y + (h / 6) sum. unroll=True traces the four stages inline (`evaluate` traced four
    times: the fastest at run time); False runs stages 2-4 in a `fori_loop` (traced twice:
    compiles faster, for the tests).
    """
    k1, contact = dyn.evaluate(t, y)
    if unroll:
        acc, k = k1, k1
        for s in range(1, 4):
            k = dyn(t + _STAGE_TIME[s] * h, y + (_STAGE_NEXT[s - 1] * h) * k)
            acc = acc + _STAGE_WEIGHT[s] * k
        return y + (h / 6.0) * acc, contact.margin
    c = jnp.asarray(_STAGE_TIME)
    a = jnp.asarray(_STAGE_NEXT)
    wgt = jnp.asarray(_STAGE_WEIGHT)

    def stage(s, carry):
        acc, k = carry
        ys = y + (a[s - 1] * h) * k
        k = dyn(t + c[s] * h, ys)
        return acc + wgt[s] * k, k

    acc, _ = jax.lax.fori_loop(1, 4, stage, (k1, k1))
    return y + (h / 6.0) * acc, contact.margin


@eqx.filter_jit
def _chunk(vehicle, turnout, generator, key, indices, speed, duration, n_save, substeps, creep_law, flange, keep_trace,
           unroll, profile=None):
    def one(index):
        track = generator.realisation(turnout, key, index)
        dyn = VehicleDynamics.build(vehicle, track, speed, creep_law=creep_law, flange=flange,
                                    contact="conical" if profile is None else "profile", profile=profile)
        y0 = initial_state(dyn)

        def interval(y, k):
            t0 = duration * k / (n_save - 1)
            t1 = duration * (k + 1) / (n_save - 1)
            h = (t1 - t0) / substeps

            def sub(j, carry):
                y, margin = carry
                y, m = _rk4_step(dyn, t0 + j * h, y, h, unroll)
                return y, jnp.where(j == 0, m, margin)  # margins at the saved instant t_k

            return jax.lax.fori_loop(0, substeps, sub, (y, jnp.zeros(len(dyn.layout.wheelsets))))

        y_end, margins = jax.lax.scan(interval, y0, jnp.arange(n_save - 1))
        last = dyn.evaluate(duration * (n_save - 1) / (n_save - 1), y_end)[1].margin
        margins = jnp.concatenate([margins, last[None]], axis=0)  # (n_save, W)
        ok = jnp.all(jnp.isfinite(y_end)) & jnp.all(jnp.isfinite(margins))
        return margins.min(axis=0), (margins if keep_trace else None), ok

    return jax.vmap(one)(indices)


def run(vehicle, turnout, speed, duration, n, key, substeps, *, generator=None, batch_size=256, n_save=1001,
        keep_trace=False, creep_law="linear", flange="smooth", start=0, unroll=True, contact="conical"):
    """Realisations start .. start + n - 1: (min_margin (n, W), trace (n, n_save, W) or None, ok (n,)).

    Chunks of `batch_size` (the tail is padded to the same static shape, as in railjax.monte_carlo);
    unroll: see `_rk4_step` (True: the benchmark's setting); contact: railjax's tier (the profile
    tier with its default table, `resolve_profile`).
    """
    from railjax.vehicle._dynamics import resolve_profile

    generator = railjax.IndependentNormalGauge() if generator is None else generator
    profile = resolve_profile(contact, None, turnout)
    batch_size = min(int(n), int(batch_size))
    mins, traces, oks = [], [], []
    for s in range(start, start + n, batch_size):
        idx = jnp.arange(s, s + batch_size)
        m, tr, ok = _chunk(vehicle, turnout, generator, key, idx, jnp.asarray(speed, dtype=float),
                           jnp.asarray(duration, dtype=float), int(n_save), int(substeps), creep_law, flange, keep_trace, bool(unroll),
                           profile)
        keep = min(batch_size, start + n - s)
        mins.append(np.asarray(m)[:keep])
        oks.append(np.asarray(ok)[:keep])
        if keep_trace:
            traces.append(np.asarray(tr)[:keep])
    return np.concatenate(mins), (np.concatenate(traces) if keep_trace else None), np.concatenate(oks)
