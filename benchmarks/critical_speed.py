"""Cost of the linear critical speed: one evaluation, its gradient, and a vmapped parameter sweep.

Usage: python benchmarks/critical_speed.py [--quick] [--sets 1000] [--json OUT.json]

`railjax.linear_critical_speed(vehicle)` (40-point scan, 40 bisection steps, one Newton step:
about 82 eigenvalue problems of the 54 x 54 Jacobian) for the default coach: compile time, time
per evaluation of the compiled function, time of `jax.grad` of V_crit w.r.t. every vehicle
parameter, and `jax.vmap` over `--sets` random designs (primary/secondary lateral and yaw
stiffness and the conicity scaled by log-uniform factors in [1/2, 2]), time per design.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _bench import best_time, machine, print_table, write_json  # noqa: E402

SWEPT = ("primary_kx", "primary_ky", "secondary_ky", "secondary_cx", "conicity")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="100 parameter sets (< 2 min)")
    p.add_argument("--sets", type=int, default=None)
    p.add_argument("--json", default=None)
    args = p.parse_args()
    sets = args.sets or (100 if args.quick else 1000)

    import jax
    import jax.numpy as jnp
    import numpy as np

    import railjax

    vehicle = railjax.Vehicle.default()
    rows = []

    def record(name, fn, per=1):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        first = time.perf_counter() - t0
        run = best_time(lambda: jax.block_until_ready(fn()), repeats=3)
        rows.append(dict(case=name, compile_plus_first_s=first, run_s=run, per_evaluation_ms=1e3 * run / per))
        print_table(rows[-1:], [("case", "case", ""), ("per_evaluation_ms", "ms/evaluation", ".2f"), ("run_s", "run s", ".3f"),
                                ("compile_plus_first_s", "compile+1st s", ".1f")])

    one = jax.jit(lambda v: railjax.linear_critical_speed(v).speed)
    record("single", lambda: one(vehicle))
    grad = jax.jit(jax.grad(lambda v: railjax.linear_critical_speed(v).speed))
    record("gradient (all parameters)", lambda: grad(vehicle))
    rng = np.random.default_rng(0)
    factors = jnp.asarray(np.exp(rng.uniform(np.log(0.5), np.log(2.0), size=(sets, len(SWEPT)))))
    base = jnp.array([float(vehicle.get(n)) for n in SWEPT])

    def speed_of(f):
        v = vehicle
        for name, value in zip(SWEPT, base * f):
            v = v.set(name, value)
        return railjax.linear_critical_speed(v).speed

    sweep = jax.jit(jax.vmap(speed_of))
    record(f"vmapped over {sets} designs", lambda: sweep(factors), per=sets)
    speeds = np.asarray(sweep(factors))
    print(f"V_crit over the designs: {np.nanmin(speeds[np.isfinite(speeds)]) * 3.6:.0f}..{np.nanmax(speeds[np.isfinite(speeds)]) * 3.6:.0f} km/h, "
          f"{int(np.sum(~np.isfinite(speeds)))} without a crossing in the range; default {float(one(vehicle)) * 3.6:.1f} km/h")
    write_json(args.json, dict(machine=machine(), sets=sets, swept=SWEPT, rows=rows))


if __name__ == "__main__":
    main()
