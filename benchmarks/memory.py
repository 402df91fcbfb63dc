"""Peak memory of the Monte Carlo against the number of realisations n (chunked: must stay flat).

Usage: python benchmarks/memory.py [--quick] [--ns 256 1024 4096] [--batch 256] [--speed-kmh 300]
       [--rtol R] [--keep-traces] [--contact profile|conical|multipoint]
       [--track-model winkler|moving-mass|beam] [--track-option KEY=VALUE ...] [--rails default]
       [--json OUT.json]

Each n runs `railjax.monte_carlo(vehicle, turnout, [V], n, key, batch_size=batch,
keep_traces=False, progress=False, contact=..., track_model=...)` (default: the profile tier at
its calibrated gauge std, the Winkler track) in a fresh subprocess and reports its peak resident memory
(ru_maxrss: compilation included), the resident memory before the run, and the wall time.
With chunking the kernel's memory is set by the batch size; only the per-realisation results
(a few floats each; 2 x 201 x 4 traces with --keep-traces) grow with n.

--contact multipoint: while the Monte Carlo's crossing builds only the conical and profile tiers
(`benchmarks/contact_tiers.py`, `monte_carlo_runs_tier`), the chunks run through
contact_tiers.py's copy of its kernel, `batch` realisations at a time (no traces kept), at the
profile tier's calibrated gauge std.

--rails default: the multi-point tier on the default turnout as built (`rails="default"` on
`Turnout.default(as_built=True)`: the patches on the rails' cross-sections along x), its table
built once per run before the Monte Carlo.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _bench import machine, print_table, run_child, write_json  # noqa: E402


def child(n: int, batch: int, speed_kmh: float, rtol: float | None, keep_traces: bool, contact: str,
          track_model: str = "winkler", track_options: dict | None = None, rails: str | None = None) -> dict:
    import jax

    import railjax

    vehicle, turnout = railjax.Vehicle.default(), railjax.Turnout.default()
    options = None if rtol is None else railjax.SolverOptions(rtol=rtol, atol=rtol * 1e-3)
    std = railjax.track.CALIBRATED_GAUGE_STD if contact == "conical" else railjax.track.CALIBRATED_GAUGE_STD_PROFILE
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    import contact_tiers

    if track_model != "winkler" and contact != "multipoint":
        raise SystemExit(f"--track-model {track_model} needs --contact multipoint")
    if rails is not None:
        from railjax.vehicle._section_contact import check_rails_options, resolve_rails

        check_rails_options(rails, contact, None)  # before the table is built
        turnout = railjax.Turnout.default(as_built=True)
        rails = resolve_rails(rails, vehicle)  # built before the Monte Carlo, as `railjax sts` does
    if contact == "multipoint" and not contact_tiers.monte_carlo_runs_tier():
        if rtol is not None or keep_traces:
            raise SystemExit("--rtol and --keep-traces are not supported on the multipoint kernel path")
        workers = railjax.distributed.Workers()
        generator = railjax.IndependentNormalGauge(std=std)
        speed = railjax.kmh_to_ms(speed_kmh)
        stable, failures = 0, 0
        for start in range(0, n, batch):  # the Monte Carlo's chunks
            keep = min(batch, n - start)
            r = contact_tiers._kernel_run(vehicle, turnout, speed, keep, jax.random.fold_in(jax.random.key(0), start),
                                          contact, generator, workers, batch=batch)
            stable += r["p_stable"] * keep
            failures += r["failures"]
        wall = time.perf_counter() - t0
        return dict(n=n, batch=batch, wall_s=wall, per_crossing_ms=1e3 * wall / n, p_stable=stable / n, failures=failures,
                    rss_before_mb=rss0 / 1024.0, peak_rss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
                    path="kernel")
    res = railjax.monte_carlo(vehicle, turnout, [railjax.kmh_to_ms(speed_kmh)], n, jax.random.key(0), batch_size=batch,
                              keep_traces=keep_traces, progress=False, options=options, contact=contact,
                              generator=railjax.IndependentNormalGauge(std=std), track_model=track_model,
                              track_options=track_options or None, **({} if rails is None else {"rails": rails}))
    wall = time.perf_counter() - t0
    return dict(n=n, batch=batch, wall_s=wall, per_crossing_ms=1e3 * wall / n, p_stable=float(res.p_stable[0]),
                failures=int(res.failures[0]), rss_before_mb=rss0 / 1024.0,
                peak_rss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="n = 64, 256, 512 with batch 64 (< 2 min at rtol 1e-3)")
    p.add_argument("--ns", type=int, nargs="*", default=None)
    p.add_argument("--batch", type=int, default=None)
    p.add_argument("--speed-kmh", type=float, default=300.0)
    p.add_argument("--rtol", type=float, default=None, help="solver rtol (atol = rtol/1000); default: MC_SOLVER_OPTIONS")
    p.add_argument("--keep-traces", action="store_true")
    p.add_argument("--contact", choices=("profile", "conical", "multipoint"), default="profile",
                   help="contact tier (default: profile, at its calibrated gauge std: what `railjax sts` runs)")
    p.add_argument("--track-model", choices=("winkler", "moving-mass", "beam"), default="winkler",
                   help="the track under the wheels (default: winkler; the others need --contact multipoint)")
    p.add_argument("--track-option", action="append", default=[], metavar="KEY=VALUE",
                   help="an option of the track model's build, a number (e.g. cutoff_hz=1500 for the beam)")
    p.add_argument("--rails", choices=("default",), default=None,
                   help="the multi-point tier on the default turnout as built (its cross-sections)")
    p.add_argument("--json", default=None)
    p.add_argument("--child", type=int, default=None, help=argparse.SUPPRESS)
    args = p.parse_args()
    ns = args.ns or ([64, 256, 512] if args.quick else [256, 1024, 4096])
    batch = args.batch or (64 if args.quick else 256)
    track_options = {}
    for item in args.track_option:
        key, sep, value = item.partition("=")
        if not sep:
            p.error(f"--track-option {item!r} is not allowed; give KEY=VALUE")
        track_options[key] = float(value)
    if args.child is not None:
        print("RESULT " + json.dumps(child(args.child, batch, args.speed_kmh, args.rtol, args.keep_traces, args.contact,
                                           args.track_model, track_options, args.rails)))
        return
    print(f"peak memory of monte_carlo against n: batch {batch}, {args.speed_kmh:g} km/h, {args.contact} tier, "
          f"keep_traces={args.keep_traces}, track model {args.track_model} {track_options or ''}"
          f"{', rails ' + args.rails if args.rails else ''}")
    rows = []
    for n in ns:
        cmd = [sys.executable, os.path.abspath(__file__), "--child", str(n), "--batch", str(batch), "--speed-kmh", str(args.speed_kmh),
               "--contact", args.contact, "--track-model", args.track_model]
        cmd += ["--rails", args.rails] if args.rails else []
        cmd += [f"--track-option={item}" for item in args.track_option]
        cmd += (["--rtol", str(args.rtol)] if args.rtol else []) + (["--keep-traces"] if args.keep_traces else [])
        res = run_child(cmd, f"n = {n}")
        if res is None:
            continue
        rows.append(res)
        print_table(rows[-1:], [("n", "n", "d"), ("peak_rss_mb", "peak RSS MB", ".0f"), ("rss_before_mb", "RSS before MB", ".0f"),
                                ("wall_s", "wall s", ".1f"), ("per_crossing_ms", "ms/crossing", ".1f")])
    if len(rows) >= 2:
        growth = rows[-1]["peak_rss_mb"] - rows[0]["peak_rss_mb"]
        print(f"peak RSS growth from n = {rows[0]['n']} to n = {rows[-1]['n']}: {growth:+.0f} MB "
              f"({growth / rows[0]['peak_rss_mb'] * 100:+.1f} %)")
    write_json(args.json, dict(machine=machine(), batch=batch, speed_kmh=args.speed_kmh, rtol=args.rtol,
                               keep_traces=args.keep_traces, contact=args.contact, track_model=args.track_model,
                               track_options=track_options, rails=args.rails, rows=rows))


if __name__ == "__main__":
    main()
