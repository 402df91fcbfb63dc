"""What each lever of issue 14 gives the Monte Carlo, measured side by side in one process.

The coach over the default turnout at 300 km/h, `--n` realisations (the same for every
variant), conical tier, railjax on all cores. Variants: the chunk size (`batch_size`: under
vmap a chunk's lanes all run until its slowest realisation ends, so smaller chunks waste less
but pay more per-step overhead), the step-size controller's PI coefficients (diffrax's
suggested ranges; the default is its I controller, pcoeff 0, icoeff 1), and stepping exactly
onto the times the wheelsets pass the turnout's landmarks (`SolverOptions.landmark_steps`:
switch toe, end of switch panel, crossing nose, end of turnout). Each timing is the best of
`--repeats` calls after the first call (which compiles, or loads the kernel from the persistent
cache, `railjax.use_persistent_cache`); the default runs first and last, and the speed-ups are
against the mean of the two. Each variant's minimum margins are compared with the default's.

Usage: python benchmarks/levers.py [--n 256] [--repeats 3] [--json FILE]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import jax
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _bench  # noqa: E402

import railjax  # noqa: E402
from railjax.montecarlo import MC_SOLVER_OPTIONS  # noqa: E402

VARIANTS = [
    ("default (batch 256, I controller)", {}, {}),
    ("batch 128", {"batch_size": 128}, {}),
    ("batch 64", {"batch_size": 64}, {}),
    ("batch 32", {"batch_size": 32}, {}),
    ("PI 0.2 / 0.4", {}, {"pcoeff": 0.2, "icoeff": 0.4}),
    ("PI 0.3 / 0.3", {}, {"pcoeff": 0.3, "icoeff": 0.3}),
    ("PI 0.4 / 0.3", {}, {"pcoeff": 0.4, "icoeff": 0.3}),
    ("landmark steps", {}, {"landmark_steps": True}),
    ("default, again", {}, {}),  # the baseline at both ends: the machine's drift over the run
]


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=256, help="realisations per variant")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--quick", action="store_true", help="n = 32, the first three variants, one repeat")
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args()
    n, repeats, variants = (32, 1, VARIANTS[:3]) if args.quick else (args.n, args.repeats, VARIANTS)
    railjax.use_persistent_cache()
    vehicle, turnout = railjax.Vehicle.default(), railjax.Turnout.default()
    key, speed = jax.random.key(0), railjax.kmh_to_ms(300.0)
    rows, reference = [], None
    for name, mc_kwargs, option_kwargs in variants:
        kwargs = {"batch_size": min(256, n), **mc_kwargs}
        options = MC_SOLVER_OPTIONS._replace(**option_kwargs)

        def run():
            return railjax.monte_carlo(vehicle, turnout, [speed], n, key, progress=False, keep_traces=False,
                                       options=options, **kwargs)

        t0 = time.perf_counter()
        r = run()
        first = time.perf_counter() - t0
        best = _bench.best_time(run, repeats)
        margins = np.asarray(r.min_margin[0])
        if reference is None:
            reference = margins
        row = {"variant": name, "batch_size": kwargs["batch_size"], **option_kwargs, "first_call_s": first,
               "best_s": best, "crossings_per_s": n / best, "steps_mean": float(np.mean(r.solver_steps)),
               "steps_max": int(np.max(r.solver_steps)), "p_stable": float(r.p_stable[0]),
               "failures": int(r.failures[0]), "max_margin_change_um": float(np.max(np.abs(margins - reference)) * 1e6)}
        rows.append(row)
        print(f"{name:34s} {row['crossings_per_s']:6.1f}/s  steps mean {row['steps_mean']:6.1f} max {row['steps_max']:5d}  "
              f"P_STS {row['p_stable']:.4f}  max |dmargin| {row['max_margin_change_um']:7.3f} um  "
              f"(first call {first:5.1f} s)", flush=True)
    base = 0.5 * (rows[0]["crossings_per_s"] + rows[-1]["crossings_per_s"]) if rows[-1]["variant"].startswith("default") \
        else rows[0]["crossings_per_s"]
    for row in rows:
        row["speedup_vs_default"] = row["crossings_per_s"] / base
    print("speed-up against the default: " + ", ".join(f"{r['variant']} {r['speedup_vs_default']:.2f}x" for r in rows[1:]))
    _bench.write_json(args.json, {"machine": _bench.machine(), "n": n, "devices": jax.device_count(), "speed_kmh": 300.0,
                                  "rows": rows})


if __name__ == "__main__":
    main()
