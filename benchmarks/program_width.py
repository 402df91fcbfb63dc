"""Monte-Carlo throughput against the width of the vmapped programs on CPU, both contact tiers.

`railjax.distributed.Workers` cuts each chunk into single-device programs of at most
`CPU_PROGRAM_WIDTH` realisations and runs them from one thread per core; the results do not
depend on the width (bit for bit: checked here too), the speed does (the solver state of a wide
batch outgrows the caches, a narrow one pays the per-step overhead more often). One process,
every (width, tier) call interleaved in each repeat, so that a slow spell of the shared machine
hits them all; the default coach and turnout, each tier at its calibrated gauge std, one chunk
of n realisations.

Usage: python benchmarks/program_width.py [--n 256] [--widths 32 64 128] [--repeats 5] [--json FILE]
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
from railjax import distributed  # noqa: E402


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=256)
    p.add_argument("--widths", type=int, nargs="+", default=[32, 64, 128])
    p.add_argument("--speed-kmh", type=float, default=300.0)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--quick", action="store_true", help="n = 32, widths 8 16, one repeat")
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args()
    n, widths, repeats = (32, [8, 16], 1) if args.quick else (args.n, args.widths, args.repeats)
    vehicle, turnout = railjax.Vehicle.default(), railjax.Turnout.default()
    speed = railjax.kmh_to_ms(args.speed_kmh)
    stds = {"conical": railjax.track.CALIBRATED_GAUGE_STD, "profile": railjax.track.CALIBRATED_GAUGE_STD_PROFILE}

    def run(width, contact):
        distributed.CPU_PROGRAM_WIDTH = width  # read by Workers.map at each chunk
        return railjax.monte_carlo(vehicle, turnout, [speed], n, jax.random.key(0), batch_size=n, progress=False,
                                   contact=contact, keep_traces=False,
                                   generator=railjax.IndependentNormalGauge(std=stds[contact]))

    cases = [(w, c) for w in widths for c in stds]
    first = {k: run(*k) for k in cases}  # compiles each width's program once
    times = {k: [] for k in cases}
    for _ in range(repeats):
        for k in cases:
            t0 = time.perf_counter()
            run(*k)
            times[k].append(time.perf_counter() - t0)
    rows = {}
    for contact in stds:
        ref = first[widths[0], contact]
        for w in widths:
            r = first[w, contact]
            same = all(np.array_equal(getattr(r, f), getattr(ref, f)) for f in ("min_margin", "min_margin_per_wheelset",
                                                                                 "status", "solver_steps"))
            best = min(times[w, contact])
            rows[f"{contact}, width {w}"] = {"crossings_per_s": n / best, "times_s": times[w, contact],
                                             "bitwise_equal_to_width_%d" % widths[0]: same}
            print(f"{contact:8s} width {w:4d}: {n / best:6.1f} crossings/s (best of {repeats}; median "
                  f"{n / np.median(times[w, contact]):6.1f}), results bit for bit equal to width {widths[0]}: {same}",
                  flush=True)
    for w in widths:
        ratio = np.asarray(times[w, "profile"]) / np.asarray(times[w, "conical"])
        rows[f"ratio, width {w}"] = {"profile_over_conical_per_repeat": ratio.tolist()}
        print(f"width {w:4d}: profile / conical per crossing, median of the repeats {np.median(ratio):.2f} "
              f"[{ratio.min():.2f}, {ratio.max():.2f}], of the best times "
              f"{min(times[w, 'profile']) / min(times[w, 'conical']):.2f}", flush=True)
    if args.json:
        _bench.write_json(args.json, {"machine": _bench.machine(), "n": n, "speed_kmh": args.speed_kmh,
                                      "devices": jax.local_device_count(), "rows": rows})


if __name__ == "__main__":
    main()
