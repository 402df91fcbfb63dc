"""Where a Monte-Carlo step's time goes, by railjax source function.

Runs the Monte-Carlo kernel (default coach and turnout, one device) under JAX's profiler and
has XLA dump the optimised program; each XLA:CPU fusion's measured time is then shared among
the railjax functions whose operations it holds (by the operations' source locations in the
dump, in proportion to their count). Operations from diffrax, equinox or JAX itself count as
"(solver and other)". The profiler's own overhead inflates every fusion, so read the shares,
not the absolute times; the untraced call's time is printed beside them.

This is how the duplicated Hermite sums were found (benchmarks/README.md, "Where a step's time
goes"): XLA:CPU copies an elementwise sum of products into every fusion that consumes it, so a
table lookup written term by term was computed again in each of its consumers.

Usage: python benchmarks/fusion_profile.py [--contact conical|profile] [--n 32] [--top 20]
                                           [--by function|line] [--json FILE]
"""

from __future__ import annotations

import argparse
import collections
import glob
import gzip
import json
import os
import re
import sys
import tempfile
import time
from pathlib import Path


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--contact", choices=("conical", "profile"), default="profile")
    p.add_argument("--n", type=int, default=32, help="realisations (one chunk, one device)")
    p.add_argument("--speed-kmh", type=float, default=300.0)
    p.add_argument("--top", type=int, default=20)
    p.add_argument("--by", choices=("function", "line"), default="function")
    p.add_argument("--quick", action="store_true", help="n = 8")
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args()
    n = 8 if args.quick else args.n
    work = Path(tempfile.mkdtemp(prefix="railjax-fusions-"))
    # before JAX starts: one device, the optimised program dumped, nothing from the cache (a
    # cached kernel is not compiled, so not dumped)
    os.environ["JAX_NUM_CPU_DEVICES"] = "1"
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + f" --xla_dump_to={work / 'dump'} --xla_dump_hlo_as_text").strip()
    os.environ["RAILJAX_COMPILATION_CACHE"] = "off"
    import jax

    jax.config.update("jax_enable_compilation_cache", False)
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import _bench  # noqa: E402

    import railjax

    vehicle, turnout = railjax.Vehicle.default(), railjax.Turnout.default()
    run = lambda: railjax.monte_carlo(vehicle, turnout, [railjax.kmh_to_ms(args.speed_kmh)], n, jax.random.key(0),  # noqa: E731
                                      batch_size=n, progress=False, contact=args.contact, keep_traces=False)
    run()
    t0 = time.perf_counter()
    run()
    untraced = time.perf_counter() - t0
    with jax.profiler.trace(str(work / "trace"), create_perfetto_trace=True):
        run()
    times, counts = _fusion_times(work / "trace")
    hlo = max(glob.glob(str(work / "dump" / "*jit__chunk_kernel.cpu_after_optimizations.txt")), key=os.path.getsize)
    shares = _attribute(Path(hlo).read_text(), times, counts, by_line=args.by == "line")
    total = sum(shares.values())
    print(f"{args.contact} tier, {n} crossings at {args.speed_kmh:g} km/h, one device: {untraced:.2f} s untraced; "
          f"fusion time under the profiler {total / 1e6:.2f} s, shared out by railjax source {args.by}:")
    rows = []
    for name, t in shares.most_common(args.top):
        rows.append({"source": name, "share": t / total})
        print(f"  {100 * t / total:5.1f} %  {name}")
    if args.json:
        _bench.write_json(args.json, {"machine": _bench.machine(), "contact": args.contact, "n": n, "speed_kmh": args.speed_kmh,
                                      "untraced_s": untraced, "by": args.by, "rows": rows})


def _fusion_times(trace_dir: Path):
    """Total duration (us) and count of each XLA op name in the profiler's perfetto trace."""
    fn = max(glob.glob(str(trace_dir / "**" / "*.trace.json.gz"), recursive=True), key=os.path.getmtime)
    data = json.load(gzip.open(fn))
    events = data["traceEvents"] if isinstance(data, dict) else data
    times, counts = collections.Counter(), collections.Counter()
    for e in events:
        if e.get("ph") == "X" and not e["name"].startswith(("Thunk", "$")):
            times[e["name"]] += e.get("dur", 0)
            counts[e["name"]] += 1
    return times, counts


def _attribute(hlo: str, times, counts, by_line: bool):
    """Share each executed fusion's time among the railjax functions (or lines) of its ops."""

    def section(name):
        m = re.search(r"\n" + name + r"\n(.*?)(?:\n\n|\n[A-Z][A-Za-z]+\n)", hlo, re.S)
        return m.group(1).splitlines() if m else []

    files = {int(x.split()[0]): x.split(None, 1)[1].strip('"') for x in section("FileNames")}
    funcs = {int(x.split()[0]): x.split(None, 1)[1].strip('"') for x in section("FunctionNames")}
    locs, frames = {}, {}
    for x in section("FileLocations"):
        d = dict(re.findall(r"(\w+)=(\d+)", x))
        locs[int(x.split()[0])] = (files[int(d["file_name_id"])], funcs[int(d["function_name_id"])], int(d["line"]))
    for x in section("StackFrames"):
        d = dict(re.findall(r"(\w+)=(\d+)", x))
        frames[int(x.split()[0])] = (int(d["file_location_id"]), int(d.get("parent_frame_id", 0)))

    def label(frame):
        seen = set()
        while frame and frame in frames and frame not in seen:  # innermost railjax frame
            seen.add(frame)
            loc, parent = frames[frame]
            file, func, line = locs[loc]
            if "/railjax/" in file and "site-packages" not in file:
                where = file.split("/railjax/")[-1]
                return f"{where}:{func}:{line}" if by_line else f"{where}:{func}"
            frame = parent
        return "(solver and other)"

    comps = {}
    for block in re.split(r"\n(?=%\S+ \()", hlo):
        m = re.match(r"%(\S+) \(", block)
        if m:
            comps[m.group(1)] = [int(x) for x in re.findall(r"stack_frame_id=(\d+)", block)]
    calls = dict(re.findall(r"%(\S+) = [^\n]*?calls=%([\w.\-]+)", hlo))
    own = dict(re.findall(r"%(\S+) = [^\n]*?stack_frame_id=(\d+)", hlo))
    shares = collections.Counter()
    for name, t in times.items():
        if counts[name] < 2:  # run once per call: outside the solver loop
            continue
        ids = comps.get(calls.get(name, ""), []) or ([int(own[name])] if name in own else [])
        if not ids:
            shares["(solver and other)"] += t
            continue
        labels = collections.Counter(label(i) for i in ids)
        for k, v in labels.items():
            shares[k] += t * v / sum(labels.values())
    return shares


if __name__ == "__main__":
    main()
