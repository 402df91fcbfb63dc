"""The float32 Monte-Carlo path against float64: cost per crossing and the error it makes.

Each precision runs `railjax.monte_carlo` in its own child process (JAX's float64 mode is a
process-wide switch: railjax turns it on at import, the float32 child turns it off before
building anything, as `railjax sts --precision float32` does), on the same realisations of the
default coach over the default turnout (the deviates drawn in float32 in both precisions:
`IndependentNormalGauge(draw_float32=True)`), each tier at its own calibrated gauge std (what
`railjax sts` runs). The two precisions' children run alternately (`--repeats` rounds), the
best time of each kept. Reported per tier: crossings/s in each precision, their ratio, and the
float32 run's error against float64 on each realisation's minimum margin (largest and 99th
percentile, um), the realisations whose verdict (margin >= 0) differs, and both P_STS.

Usage: python benchmarks/float32.py [--n 256] [--speed-kmh 300] [--repeats 2] [--json FILE]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _bench  # noqa: E402


def child(out: str, contact: str, precision: str, n: int, speed_kmh: float) -> None:
    import jax

    import railjax

    if precision == "float32":
        jax.config.update("jax_enable_x64", False)
    from railjax.track import CALIBRATED_GAUGE_STD, CALIBRATED_GAUGE_STD_PROFILE, IndependentNormalGauge

    std = CALIBRATED_GAUGE_STD_PROFILE if contact == "profile" else CALIBRATED_GAUGE_STD
    vehicle, turnout = railjax.Vehicle.default(), railjax.Turnout.default()
    run = lambda: railjax.monte_carlo(vehicle, turnout, [railjax.kmh_to_ms(speed_kmh)], n, jax.random.key(0),  # noqa: E731
                                      progress=False, contact=contact, keep_traces=False,
                                      generator=IndependentNormalGauge(std=std, draw_float32=True))
    t0 = time.perf_counter()
    run()
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    r = run()
    np.savez(out, seconds=time.perf_counter() - t0, first=first, min_margin=np.asarray(r.min_margin[0], float),
             status=r.status[0], p_stable=r.p_stable[0], steps=np.mean(r.solver_steps), dtype=str(r.min_margin.dtype))


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=256)
    p.add_argument("--speed-kmh", type=float, default=300.0)
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--contacts", nargs="+", default=["conical", "profile"])
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--child", nargs=3, default=None, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.child:
        return child(args.child[0], args.child[1], args.child[2], args.n, args.speed_kmh)
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for contact in args.contacts:
            runs = {"float64": [], "float32": []}
            for rep in range(args.repeats):
                for precision in runs:
                    out = os.path.join(tmp, f"{contact}_{precision}_{rep}.npz")
                    cmd = [sys.executable, os.path.abspath(__file__), "--n", str(args.n), "--speed-kmh", str(args.speed_kmh),
                           "--child", out, contact, precision]
                    proc = subprocess.run(cmd, capture_output=True, text=True)
                    if proc.returncode != 0:
                        raise SystemExit(f"{contact} {precision} child failed:\n{proc.stderr[-3000:]}")
                    runs[precision].append(dict(np.load(out)))
            best = {k: min(runs[k], key=lambda r: float(r["seconds"])) for k in runs}
            d64, d32 = best["float64"], best["float32"]
            ok = (d64["status"] == 0) & (d32["status"] == 0)
            err = np.abs(d32["min_margin"] - d64["min_margin"])[ok]
            flips = int(np.sum((d32["min_margin"] >= 0) != (d64["min_margin"] >= 0)))
            row = {
                "crossings_per_s_float64": args.n / float(d64["seconds"]),
                "crossings_per_s_float32": args.n / float(d32["seconds"]),
                "speedup_float32": float(d64["seconds"]) / float(d32["seconds"]),
                "times_s": {k: [float(r["seconds"]) for r in v] for k, v in runs.items()},
                "first_call_s": {k: float(best[k]["first"]) for k in best},
                "steps_mean": {k: float(best[k]["steps"]) for k in best},
                "dtype": {k: str(best[k]["dtype"]) for k in best},
                "min_margin_error_max_um": float(err.max() * 1e6) if err.size else None,
                "min_margin_error_p99_um": float(np.percentile(err, 99) * 1e6) if err.size else None,
                "verdict_flips": flips,
                "status_differs": int(np.sum(d32["status"] != d64["status"])),
                "p_stable": {k: float(best[k]["p_stable"]) for k in best},
            }
            rows[contact] = row
            print(f"{contact:8s} float64 {row['crossings_per_s_float64']:6.1f}/s, float32 {row['crossings_per_s_float32']:6.1f}/s "
                  f"({row['speedup_float32']:.2f}x); min-margin error max {row['min_margin_error_max_um']:.2f} um, "
                  f"p99 {row['min_margin_error_p99_um']:.2f} um; verdicts differing {flips}/{args.n}; "
                  f"P_STS {row['p_stable']['float64']:.4f} / {row['p_stable']['float32']:.4f}; "
                  f"steps {row['steps_mean']['float64']:.0f} / {row['steps_mean']['float32']:.0f}", flush=True)
    if args.json:
        _bench.write_json(args.json, {"machine": _bench.machine(), "n": args.n, "speed_kmh": args.speed_kmh, "rows": rows})


if __name__ == "__main__":
    main()
