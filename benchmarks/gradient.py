"""Cost of the gradient of the smooth STS surrogate relative to its forward evaluation.

Usage: python benchmarks/gradient.py [--quick] [--n 16] [--speed-kmh 300] [--rtol 1e-4]
       [--json OUT.json]

`railjax.smooth_sts_probability(vehicle, turnout, V, key, n)` and its gradient with respect to
all twelve suspension parameters (primary and secondary k_x..c_z), in three modes, each in a
fresh subprocess (so its peak memory is its own):
  * forward: the surrogate alone (value);
  * reverse: `jax.value_and_grad`, diffrax `RecursiveCheckpointAdjoint(checkpoints=2048)` (the
    surrogate's default, `railjax.stability._sts.SURROGATE_CHECKPOINTS`);
  * forward-mode: `jax.jacfwd` over the 12 parameters with diffrax `ForwardMode`.
Reported: compile+first-run time, best run time of the compiled function, ratio to the forward
run, and the child's peak resident memory (ru_maxrss, includes compilation). Also checks that
the two gradients agree.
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

SUSPENSION = [f"{level}_{kind}{axis}" for level in ("primary", "secondary") for kind in ("k", "c") for axis in "xyz"]
MODES = ("forward", "reverse", "forward-mode")


def child(mode: str, n: int, speed_kmh: float, rtol: float, repeats: int) -> dict:
    import diffrax
    import jax
    import jax.numpy as jnp
    import numpy as np

    import railjax

    vehicle, turnout = railjax.Vehicle.default(), railjax.Turnout.default()
    V = railjax.kmh_to_ms(speed_kmh)
    key = jax.random.key(0)
    opts = railjax.SolverOptions(rtol=rtol, atol=rtol * 1e-3)
    theta0 = jnp.array([float(vehicle.get(p)) for p in SUSPENSION])

    def surrogate(theta, adjoint=None):
        v = vehicle
        for name, value in zip(SUSPENSION, theta):
            v = v.set(name, value)
        return railjax.smooth_sts_probability(v, turnout, V, key, n, options=opts, adjoint=adjoint)

    if mode == "forward":
        f = jax.jit(lambda th: surrogate(th))
    elif mode == "reverse":
        f = jax.jit(jax.value_and_grad(lambda th: surrogate(th)))
    else:
        f = jax.jit(lambda th: (surrogate(th, diffrax.ForwardMode()), jax.jacfwd(lambda t: surrogate(t, diffrax.ForwardMode()))(th)))
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    out = jax.block_until_ready(f(theta0))
    first = time.perf_counter() - t0
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = jax.block_until_ready(f(theta0 * 1.0001))
        best = min(best, time.perf_counter() - t0)
    value = out if mode == "forward" else out[0]
    grad = None if mode == "forward" else np.asarray(out[1]).tolist()
    return dict(mode=mode, compile_plus_first_s=first, run_s=best, value=float(value), gradient=grad,
                peak_rss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, rss_before_compile_mb=rss0 / 1024.0)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="n = 4 realisations, one repeat (< 2 min)")
    p.add_argument("--n", type=int, default=None, help="realisations (default 16; quick 4)")
    p.add_argument("--speed-kmh", type=float, default=300.0)
    p.add_argument("--rtol", type=float, default=1e-4, help="solver rtol (atol = rtol / 1000); default: railjax's MC setting")
    p.add_argument("--repeats", type=int, default=None)
    p.add_argument("--modes", nargs="*", default=list(MODES))
    p.add_argument("--json", default=None)
    p.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = p.parse_args()
    n = args.n or (4 if args.quick else 16)
    repeats = args.repeats or (1 if args.quick else 2)
    if args.child:
        print("RESULT " + json.dumps(child(args.child, n, args.speed_kmh, args.rtol, repeats)))
        return
    print(f"gradient of smooth_sts_probability w.r.t. {len(SUSPENSION)} suspension parameters: n = {n}, "
          f"{args.speed_kmh:g} km/h, Tsit5 rtol {args.rtol:g}")
    rows = []
    for mode in args.modes:
        cmd = [sys.executable, os.path.abspath(__file__), "--child", mode, "--n", str(n), "--speed-kmh", str(args.speed_kmh),
               "--rtol", str(args.rtol), "--repeats", str(repeats)]
        res = run_child(cmd, mode)
        if res is None:
            continue
        rows.append(res)
    fwd = next((r["run_s"] for r in rows if r["mode"] == "forward"), None)
    for r in rows:
        r["ratio_to_forward"] = r["run_s"] / fwd if fwd else None
    print_table(rows, [("mode", "mode", ""), ("run_s", "run s", ".2f"), ("ratio_to_forward", "x forward", ".2f"),
                       ("compile_plus_first_s", "compile+1st s", ".1f"), ("peak_rss_mb", "peak RSS MB", ".0f")])
    g = {r["mode"]: r["gradient"] for r in rows if r["gradient"] is not None}
    agreement = None
    if "reverse" in g and "forward-mode" in g:
        import numpy as np

        a, b = np.asarray(g["reverse"]), np.asarray(g["forward-mode"])
        agreement = float(np.max(np.abs(a - b)) / max(np.max(np.abs(a)), 1e-300))
        print(f"reverse vs forward-mode gradient: max |difference| / max |gradient| = {agreement:.2e}")
    write_json(args.json, dict(machine=machine(), n=n, speed_kmh=args.speed_kmh, rtol=args.rtol, parameters=SUSPENSION,
                               rows=rows, gradient_agreement=agreement))


if __name__ == "__main__":
    main()
