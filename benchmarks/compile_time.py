"""Time to a Monte-Carlo kernel: tracing, lowering, XLA compilation, and the persistent cache.

Issue 14's target: the Monte-Carlo kernel compiles in < 30 s. Each case runs in a fresh
process (nothing in memory), first with an empty persistent compilation cache (cold: trace,
lower to MLIR, XLA compile), then again in another fresh process on the cache the first one
filled (warm: trace, lower, load). The phases are JAX's own timings (`jax_log_compiles`:
"Finished tracing", "Finished jaxpr to MLIR module conversion", "Finished XLA compilation").
The coach over the default turnout, one chunk of `--batch` realisations at 300 km/h, on all
cores (railjax's default), conical and profile tiers.

Usage: python benchmarks/compile_time.py [--batch 64] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _bench  # noqa: E402

_CHILD = r"""
import json, logging, re, sys, time
phases = {}
class Grab(logging.Handler):
    def emit(self, record):
        m = re.search(r"Finished (tracing|jaxpr to MLIR module conversion|XLA compilation) (?:of )?(\S+).* in ([0-9.e+-]+) s", record.getMessage())
        if m and "_chunk_kernel" in m.group(2):
            phases[m.group(1)] = phases.get(m.group(1), 0.0) + float(m.group(3))
logging.getLogger("jax").addHandler(Grab())
import jax
jax.config.update("jax_log_compiles", True)
jax.config.update("jax_compilation_cache_dir", sys.argv[1])
jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
import railjax
contact, batch = sys.argv[2], int(sys.argv[3])
v, t = railjax.Vehicle.default(), railjax.Turnout.default()
if contact == "profile":
    railjax.contact.ProfileGeometry.default()  # the table is built (and cached) apart from the kernel
t0 = time.perf_counter()
r = railjax.monte_carlo(v, t, [railjax.kmh_to_ms(300.0)], batch, jax.random.key(0), batch_size=batch, progress=False,
                        contact=contact, keep_traces=False)
first = time.perf_counter() - t0
t0 = time.perf_counter()
railjax.monte_carlo(v, t, [railjax.kmh_to_ms(300.0)], batch, jax.random.key(0), batch_size=batch, progress=False,
                    contact=contact, keep_traces=False)
run = time.perf_counter() - t0
print(json.dumps({"first_call_s": first, "run_s": run, "phases_s": phases, "devices": jax.device_count()}))
"""


def _child(cache: str, contact: str, batch: int) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
    out = subprocess.run([sys.executable, "-c", _CHILD, cache, contact, str(batch)], env=env, capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, default=64, help="realisations in the chunk")
    p.add_argument("--contacts", nargs="+", default=["conical", "profile"])
    p.add_argument("--quick", action="store_true", help="conical only, batch 16")
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args()
    contacts, batch = (["conical"], 16) if args.quick else (args.contacts, args.batch)
    rows = {}
    for contact in contacts:
        with tempfile.TemporaryDirectory() as cache:
            cold = _child(cache, contact, batch)
            warm = _child(cache, contact, batch)
        rows[contact] = {"cold": cold, "warm": warm}
        for name, r in (("cold", cold), ("warm", warm)):
            ph = r["phases_s"]
            compile_s = r["first_call_s"] - r["run_s"]
            print(f"{contact:8s} {name}: first call {r['first_call_s']:5.1f} s, run {r['run_s']:5.1f} s -> "
                  f"{compile_s:5.1f} s to the kernel (trace {ph.get('tracing', float('nan')):4.1f}, lower "
                  f"{ph.get('jaxpr to MLIR module conversion', float('nan')):4.1f}, XLA "
                  f"{ph.get('XLA compilation', float('nan')):4.1f} s)", flush=True)
    _bench.write_json(args.json, {"machine": _bench.machine(), "batch": batch, "rows": rows})


if __name__ == "__main__":
    main()
