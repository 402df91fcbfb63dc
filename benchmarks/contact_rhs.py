"""Cost of one right-hand-side evaluation with the profile contact tier against the conical tier.

The default coach over the default turnout at 300 km/h; `VehicleDynamics.__call__` vmapped over
`--batch` realisations (only their gauge fields batched, as in the Monte Carlo), `--evals`
evaluations in one jitted `lax.scan`; both tiers compiled first, then timed in `--rounds`
interleaved rounds (best of each), so machine noise hits both alike.

Usage: python benchmarks/contact_rhs.py [--batch 64] [--evals 300] [--rounds 8] [--json FILE]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _bench import machine, write_json  # noqa: E402
from profile_rhs import FIELDS, setup  # noqa: E402

import equinox as eqx  # noqa: E402
import jax  # noqa: E402

from railjax.vehicle import VehicleDynamics  # noqa: E402


def compiled_loop(dyn0, fields, n_evals):
    batch = fields[0].shape[0]
    y0 = 1e-4 * jax.random.normal(jax.random.key(1), (batch, 2 * dyn0.n_dof))

    def many(fields, y):
        def body(c, _):
            t, y = c
            dy = jax.vmap(lambda g, yy: eqx.tree_at(lambda d: FIELDS(d.track), dyn0, g)(t, yy))(fields, y)
            return (t + 1e-3, y + 1e-9 * dy), None

        return jax.lax.scan(body, (0.2, y), None, length=n_evals)[0][1]

    f = jax.jit(many)
    jax.block_until_ready(f(fields, y0))
    return lambda: jax.block_until_ready(f(fields, y0))


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--evals", type=int, default=300)
    p.add_argument("--rounds", type=int, default=8)
    p.add_argument("--speed-kmh", type=float, default=300.0)
    p.add_argument("--json", default=None)
    args = p.parse_args()
    vehicle, turnout, V, fields, _ = setup(args.batch, args.speed_kmh)
    runs = {c: compiled_loop(VehicleDynamics.build(vehicle, turnout, V, contact=c), fields, args.evals)
            for c in ("conical", "profile")}
    best = {c: float("inf") for c in runs}
    for _ in range(args.rounds):
        for c, run in runs.items():
            t0 = time.perf_counter()
            run()
            best[c] = min(best[c], (time.perf_counter() - t0) / args.evals)
    ratio = best["profile"] / best["conical"]
    for c, t in best.items():
        print(f"{c:8s} {t * 1e6:8.1f} us per evaluation of {args.batch} lanes ({t / args.batch * 1e9:.0f} ns per lane)")
    print(f"profile / conical per RHS evaluation: {ratio:.2f}")
    if args.json:
        write_json(args.json, dict(machine=machine(), batch=args.batch, speed_kmh=args.speed_kmh,
                                   us_per_batched_eval={c: t * 1e6 for c, t in best.items()}, ratio_profile_vs_conical=ratio))


if __name__ == "__main__":
    main()
