"""Cost of one right-hand-side evaluation with the profile contact tier against the conical tier.

The default coach over the default turnout at 300 km/h; `VehicleDynamics.__call__` vmapped over
`--batch` realisations (only their gauge fields batched, as in the Monte Carlo), `--evals`
evaluations in one jitted `lax.scan`; both tiers compiled first, then timed in `--rounds`
interleaved rounds (best of each), so machine noise hits both alike.

`--against COMMIT` adds the profile tier with that commit's profile table and interpolation
(`contact/_profile_geometry.py` and `track/_interp.py` read from git and loaded beside this
checkout's modules), timed in the same rounds: a lookup change measured in one process.

Usage: python benchmarks/contact_rhs.py [--batch 64] [--evals 300] [--rounds 8] [--against COMMIT] [--json FILE]
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _bench import machine, write_json  # noqa: E402
from profile_rhs import rhs_loop, setup  # noqa: E402

import jax  # noqa: E402
from railjax.vehicle import _dynamics  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _side_module(commit, path, name, tmp):
    """`path` (under src/railjax) as it was at `commit`, imported as railjax.<name>."""
    text = subprocess.run(["git", "-C", ROOT, "show", f"{commit}:src/railjax/{path}"], check=True,
                          capture_output=True, text=True).stdout
    file = os.path.join(tmp, os.path.basename(path))
    with open(file, "w") as fh:
        fh.write(text)
    spec = importlib.util.spec_from_file_location(f"railjax.{name}", file)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def against_profile(commit):
    """The default profile table built by `commit`'s code, interpolated by its Hermite basis."""
    with tempfile.TemporaryDirectory() as tmp:
        interp = _side_module(commit, "track/_interp.py", "track._interp_against", tmp)
        pg = _side_module(commit, "contact/_profile_geometry.py", "contact._profile_geometry_against", tmp)
    pg.cubic_hermite_basis = interp.cubic_hermite_basis
    # let the equations of motion accept the other commit's class as a profile table
    _dynamics.ProfileGeometry = (_dynamics.ProfileGeometry, pg.ProfileGeometry)
    return pg.ProfileGeometry.build()


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--evals", type=int, default=300)
    p.add_argument("--rounds", type=int, default=8)
    p.add_argument("--speed-kmh", type=float, default=300.0)
    p.add_argument("--against", default=None, help="also time the profile tier of this commit's table code")
    p.add_argument("--json", default=None)
    args = p.parse_args()
    vehicle, turnout, V, fields, _ = setup(args.batch, args.speed_kmh)
    runs = {}
    loops = {c: rhs_loop(vehicle, turnout, V, fields, args.evals, contact=c) for c in ("conical", "profile")}
    if args.against:
        loops[f"profile@{args.against}"] = rhs_loop(vehicle, turnout, V, fields, args.evals, contact="profile",
                                                     profile=against_profile(args.against))
    for c, (many, margs) in loops.items():  # compile all first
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
        print(f"{c:8s} {t * 1e6:8.1f} us per evaluation of {args.batch} lanes ({t / args.batch * 1e9:.0f} ns per lane), "
              f"{t / best['conical']:.2f}x conical")
    print(f"profile / conical per RHS evaluation: {ratio:.2f}")
    if args.json:
        write_json(args.json, dict(machine=machine(), batch=args.batch, speed_kmh=args.speed_kmh,
                                   us_per_batched_eval={c: t * 1e6 for c, t in best.items()}, ratio_profile_vs_conical=ratio,
                                   against=args.against))


if __name__ == "__main__":
    main()
