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
from profile_rhs import rhs_loop, setup  # noqa: E402

import jax  # noqa: E402



def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--evals", type=int, default=300)
    p.add_argument("--rounds", type=int, default=8)
    p.add_argument("--speed-kmh", type=float, default=300.0)
    p.add_argument("--json", default=None)
    args = p.parse_args()
    vehicle, turnout, V, fields, _ = setup(args.batch, args.speed_kmh)
    runs = {}
    for c in ("conical", "profile"):  # compile both first
        many, margs = rhs_loop(vehicle, turnout, V, fields, args.evals, contact=c)
        jax.block_until_ready(many(*margs))
        runs[c] = lambda many=many, margs=margs: jax.block_until_ready(many(*margs))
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
