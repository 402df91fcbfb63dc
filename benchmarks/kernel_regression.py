"""Monte-Carlo crossings per second of this checkout against another commit's, side by side.

Issue 14's regression: refining the minimum margin between 4001 saved instants made the crossing
3-4x dearer. This script times `railjax.monte_carlo` (default coach and turnout, n realisations
in one chunk, compile excluded: the best of `--repeats` calls after a warm-up) in child
processes, alternating between the source trees given (`--trees`, default: this checkout), each
with the device counts given, so that both run on the same machine in the same minutes.

Usage: python benchmarks/kernel_regression.py [--trees DIR ...] [--devices 1 2] [--n 64]
       [--speed-kmh 300] [--repeats 2] [--contact conical|profile] [--rounds 1] [--json OUT]
(compare with an older commit: git worktree add /tmp/old <commit>; --trees . /tmp/old)
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

CHILD = r"""
import json, sys, time
sys.path.insert(0, sys.argv[1] + "/src")
import jax, numpy as np, railjax
n, speed, repeats, contact = int(sys.argv[2]), railjax.kmh_to_ms(float(sys.argv[3])), int(sys.argv[4]), sys.argv[5]
v, t = railjax.Vehicle.default("coach"), railjax.Turnout.default()
std = railjax.track.CALIBRATED_GAUGE_STD_PROFILE if contact == "profile" else railjax.track.CALIBRATED_GAUGE_STD
gen = railjax.IndependentNormalGauge(std=std)
run = lambda k: railjax.monte_carlo(v, t, [speed], n, jax.random.key(k), batch_size=n, progress=False, keep_traces=False,
                                    contact=contact, generator=gen)
t0 = time.perf_counter(); r = run(0); first = time.perf_counter() - t0
best = 1e9
for k in range(repeats):
    t0 = time.perf_counter(); r = run(k + 1); best = min(best, time.perf_counter() - t0)
print(json.dumps({"devices": jax.local_device_count(), "first_call_s": first, "best_s": best, "per_s": n / best,
                  "steps": float(np.mean(r.solver_steps)), "p_stable": float(r.p_stable[0]),
                  "railjax_file": railjax.__file__}))
"""


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trees", nargs="+", default=[str(ROOT)])
    p.add_argument("--devices", type=int, nargs="+", default=[1, 2])
    p.add_argument("--n", type=int, default=64)
    p.add_argument("--speed-kmh", type=float, default=300.0)
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--contact", choices=("conical", "profile"), default="conical",
                   help="contact tier, each at its calibrated gauge std (default: conical)")
    p.add_argument("--rounds", type=int, default=1, help="alternate the trees this many times (each row printed)")
    p.add_argument("--json", default=None)
    args = p.parse_args()
    rows = []
    for devices, _ in [(d, r) for r in range(args.rounds) for d in args.devices]:
        for tree in args.trees:
            env = dict(os.environ, JAX_NUM_CPU_DEVICES=str(devices), PYTHONPATH=str(Path(tree) / "src"))
            out = subprocess.run([sys.executable, "-c", CHILD, str(Path(tree).resolve()), str(args.n), str(args.speed_kmh),
                                  str(args.repeats), args.contact], env=env, capture_output=True, text=True, check=True)
            row = {"tree": tree, **json.loads(out.stdout.strip().splitlines()[-1])}
            rows.append(row)
            print(f"{tree:24s} devices {row['devices']}: {row['per_s']:6.2f} crossings/s ({row['best_s']:.2f} s per {args.n}), "
                  f"first call {row['first_call_s']:.1f} s, {row['steps']:.0f} steps, P_STS {row['p_stable']:.3f}", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps({"n": args.n, "speed_kmh": args.speed_kmh, "contact": args.contact, "rows": rows,
                                               "load_average_at_end": list(os.getloadavg())}, indent=2))


if __name__ == "__main__":
    main()
