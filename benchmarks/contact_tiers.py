"""Cost of one Monte-Carlo crossing with the profile contact tier against the conical tier.

Issue 11's target: the profile tier (S1002 on 60E1 1:40, contact functions at the local gauge,
per-contact Hertz-Kalker coefficients) costs at most 1.5x the conical tier per crossing. Both
run in one process, side by side, on the same realisations of the default turnout and coach,
compile excluded (each timing is the best of `--repeats` calls after a warm-up call, all calls
interleaved), in wall time and in the process's CPU time (`time.process_time`, both cores; CPU
time leaves out what the host of this shared virtual machine takes away, "steal" in /proc/stat;
measured 2026-12-17: both give the same ratios to +-0.03, so the scatter between runs is not
steal). Two cases: both tiers at the conical tier's calibrated gauge std ("same std"), and
each tier at its own calibrated std (what `railjax sts --contact conical|profile` runs).

Printed: the ratio of the best times, and the median (with the range) of each repeat's own
ratio, its profile call over the conical call just before it.

Usage: python benchmarks/contact_tiers.py [--n 64] [--speed-kmh 300] [--repeats 5] [--json FILE]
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


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=64, help="realisations per timing")
    p.add_argument("--speed-kmh", type=float, default=300.0)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--quick", action="store_true", help="n = 16, one repeat")
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args()
    n, repeats = (16, 1) if args.quick else (args.n, args.repeats)
    vehicle, turnout = railjax.Vehicle.default(), railjax.Turnout.default()
    key = jax.random.key(0)
    speed = railjax.kmh_to_ms(args.speed_kmh)
    t0 = time.perf_counter()
    railjax.contact.ProfileGeometry.default()
    table_s = time.perf_counter() - t0
    stds = {"conical": railjax.track.CALIBRATED_GAUGE_STD, "profile": railjax.track.CALIBRATED_GAUGE_STD_PROFILE}
    cases = {("same std", "conical"): stds["conical"], ("same std", "profile"): stds["conical"],
             ("calibrated std", "profile"): stds["profile"]}  # the conical tier's calibrated std is the same std
    rows, runs, results = {}, {}, {}
    for (case, contact), std in cases.items():
        generator = railjax.IndependentNormalGauge(std=std)
        runs[case, contact] = lambda contact=contact, generator=generator: railjax.monte_carlo(  # noqa: E731
            vehicle, turnout, [speed], n, key, batch_size=n, progress=False, contact=contact, keep_traces=False,
            generator=generator)
        t0 = time.perf_counter()
        results[case, contact] = runs[case, contact]()
        rows[case, contact] = {"gauge_std_m": std, "first_call_s": time.perf_counter() - t0}
    # the repeats interleaved (conical, profile, ...): a slow spell of the shared machine then hits
    # every case, not one
    times = {k: [] for k in runs}
    cpu = {k: [] for k in runs}
    for _ in range(repeats):
        for k, run in runs.items():
            wall, used = _time(run)
            times[k].append(wall)
            cpu[k].append(used)
    for (case, contact), r in results.items():
        row = rows[case, contact]
        best = min(times[case, contact])
        row.update({"best_s": best, "times_s": times[case, contact], "crossings_per_s": n / best,
                    "best_cpu_s": min(cpu[case, contact]), "cpu_s": cpu[case, contact],
                    "steps_mean": float(np.mean(r.solver_steps)), "p_stable": float(r.p_stable[0]),
                    "failures": int(r.failures[0])})
        print(f"{contact:8s} std {row['gauge_std_m'] * 1e3:.3f} mm: first call {row['first_call_s']:6.1f} s (compile), "
              f"{best:6.2f} s per {n} crossings = {n / best:6.1f}/s ({row['best_cpu_s']:.2f} CPU s), "
              f"{row['steps_mean']:.0f} steps, "
              f"P_STS {row['p_stable']:.3f}", flush=True)
    conical = rows["same std", "conical"]["best_s"]
    ratio = rows["same std", "profile"]["best_s"] / conical
    ratio_cal = rows["calibrated std", "profile"]["best_s"] / conical
    conical_cpu = rows["same std", "conical"]["best_cpu_s"]
    cpu_ratio = rows["same std", "profile"]["best_cpu_s"] / conical_cpu
    cpu_ratio_cal = rows["calibrated std", "profile"]["best_cpu_s"] / conical_cpu
    # each repeat's own ratio (its profile calls over its conical call, run back to back): their
    # median is less moved by one slow spell than the ratio of the best times
    pair = {case: np.asarray(times[case, "profile"]) / np.asarray(times["same std", "conical"])
            for case in ("same std", "calibrated std")}
    print(f"profile / conical cost per crossing (target <= 1.5), wall time: {ratio:.2f} at the same std, {ratio_cal:.2f} at "
          f"each tier's calibrated std; CPU time: {cpu_ratio:.2f}, {cpu_ratio_cal:.2f}; profile table built in {table_s:.1f} s")
    print(f"per-repeat ratios (median [min, max]): same std {np.median(pair['same std']):.2f} "
          f"[{pair['same std'].min():.2f}, {pair['same std'].max():.2f}], calibrated std "
          f"{np.median(pair['calibrated std']):.2f} [{pair['calibrated std'].min():.2f}, {pair['calibrated std'].max():.2f}]")
    if args.json:
        _bench.write_json(args.json, {"machine": _bench.machine(), "n": n, "speed_kmh": args.speed_kmh, 
                                      "rows": {f"{case}, {contact}": row for (case, contact), row in rows.items()},
                                      "ratio_profile_vs_conical": ratio, "ratio_profile_vs_conical_calibrated": ratio_cal,
                                      "cpu_ratio_profile_vs_conical": cpu_ratio, "cpu_ratio_profile_vs_conical_calibrated": cpu_ratio_cal,
                                      "per_repeat_ratios": {case: r.tolist() for case, r in pair.items()},
                                      "median_per_repeat_ratio": {case: float(np.median(r)) for case, r in pair.items()},
                                      "profile_table_build_s": table_s})


def _time(run):
    """(wall s, CPU s of this process) of one call."""
    t0, c0 = time.perf_counter(), time.process_time()
    run()
    return time.perf_counter() - t0, time.process_time() - c0


if __name__ == "__main__":
    main()
