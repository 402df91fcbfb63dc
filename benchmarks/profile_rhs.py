"""Where the Monte-Carlo kernel's time goes: the right-hand side, its XLA ops, and diffrax per step.

Usage: python benchmarks/profile_rhs.py [--quick] [--batch 256] [--speed-kmh 300] [--json OUT.json]

1. RHS: `VehicleDynamics.__call__` vmapped over `--batch` realisations (only the gauge fields
   batched, as in the Monte Carlo), N evaluations in one jitted `lax.scan`: us per batched
   evaluation and ns per lane.
2. XLA: the compiled RHS's fusions (count, ops of the largest, transcendental ops) and the time
   of each fusion in a `jax.profiler` trace of the loop (top entries).
3. Per step, vmapped over the batch, whole crossings of the default turnout: the Monte-Carlo
   setting (Tsit5, PID, rtol 1e-4), Tsit5 at a fixed 0.5 ms, a hand-written `lax.scan` RK4 at
   0.5 ms on the same RHS; from these the cost per RHS evaluation inside each integrator and
   diffrax's own cost per step (attempted steps; Tsit5: 6 new stages per step). "non-RHS
   us/step" subtracts k x the isolated RHS cost of part 1, which itself carries the scan's
   per-iteration cost: it is only indicative (it can come out negative at small batches).
4. Levers on the MC kernel (same run): EQX_ON_ERROR=nan (subprocess), max_steps 16384 instead
   of 200000, no SaveAt(ts) (only t1), rtol 1e-3.
"""

from __future__ import annotations

import argparse
import collections
import glob
import gzip
import json
import os
import re
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _bench import best_time, machine, print_table, write_json  # noqa: E402

import diffrax  # noqa: E402
import equinox as eqx  # noqa: E402
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import railjax  # noqa: E402
from railjax.simulate import default_duration, initial_state  # noqa: E402
from railjax.vehicle import VehicleDynamics  # noqa: E402

FIELDS = lambda t: (t.gauge, t.check_clearance_left, t.check_clearance_right)  # noqa: E731


def setup(batch, speed_kmh):
    vehicle, turnout = railjax.Vehicle.default(), railjax.Turnout.default()
    V = railjax.kmh_to_ms(speed_kmh)
    gen, key = railjax.IndependentNormalGauge(), jax.random.key(0)
    tracks = jax.vmap(lambda k: gen.realisation(turnout, key, k))(jnp.arange(batch))
    return vehicle, turnout, V, FIELDS(tracks), float(default_duration(vehicle, turnout, V))


def rhs_loop(vehicle, turnout, V, fields, n_evals, contact="conical", profile=None):
    dyn0 = VehicleDynamics.build(vehicle, turnout, V, contact=contact, profile=profile)
    y0 = 1e-4 * jax.random.normal(jax.random.key(1), (fields[0].shape[0], 2 * dyn0.n_dof))

    def many(fields, y):
        def body(c, _):
            t, y = c
            dy = jax.vmap(lambda g, yy: eqx.tree_at(lambda d: FIELDS(d.track), dyn0, g)(t, yy))(fields, y)
            return (t + 1e-4, y + 1e-9 * dy), None

        return jax.lax.scan(body, (0.0, y), None, length=n_evals)[0][1]

    return jax.jit(many), (fields, y0)


def hlo_summary(compiled_text):
    comps = re.split(r"\n(?=(?:%|ENTRY )\S+ )", compiled_text)
    fusions = [c for c in comps if c.startswith("%fused_computation") or c.startswith("%fused")]
    sizes = []
    trans = collections.Counter()
    for c in fusions:
        ops = re.findall(r"= \S+ (\w[\w-]*)\(", c)
        sizes.append(len(ops))
        for o in ops:
            if o in ("exponential", "log", "log-plus-one", "power", "sine", "cosine", "tanh", "logistic", "divide", "sqrt", "cbrt"):
                trans[o] += 1
    return dict(n_fusions=len(fusions), largest_fusion_ops=max(sizes) if sizes else 0, transcendental_ops=dict(trans))


def profile_top(fn, args, top=12):
    with tempfile.TemporaryDirectory() as tmp:
        jax.profiler.start_trace(tmp)
        jax.block_until_ready(fn(*args))
        jax.profiler.stop_trace()
        files = glob.glob(os.path.join(tmp, "plugins", "profile", "*", "*.trace.json.gz"))
        if not files:
            return []
        events = json.load(gzip.open(files[0]))["traceEvents"]
    agg = collections.defaultdict(lambda: [0, 0.0])
    for e in events:
        if e.get("ph") == "X" and not e["name"].startswith(("$", "Thunk", "Pjit", "end:", "Common", "PjRt")):
            agg[e["name"]][0] += 1
            agg[e["name"]][1] += e["dur"]
    total = sum(v[1] for v in agg.values())
    return [dict(op=k, calls=v[0], us_per_call=v[1] / v[0], share=v[1] / total) for k, v in sorted(agg.items(), key=lambda kv: -kv[1][1])[:top]]


def crossing_kernels(vehicle, turnout, V, duration, n_save=1001):
    def tsit5(fields, rtol=1e-4, fixed=None, max_steps=200_000, save=True):
        track = eqx.tree_at(FIELDS, turnout, fields)
        dyn = VehicleDynamics.build(vehicle, track, V)
        ts = jnp.linspace(0.0, 1.0, n_save) * duration
        ctrl = diffrax.ConstantStepSize() if fixed else diffrax.PIDController(rtol=rtol, atol=rtol * 1e-3, dtmax=5e-3)
        saveat = diffrax.SaveAt(ts=ts, fn=lambda t, y, a: dyn.evaluate(t, y)[1].margin) if save else diffrax.SaveAt(t1=True)
        sol = diffrax.diffeqsolve(diffrax.ODETerm(dyn), diffrax.Tsit5(), 0.0, duration, fixed or 1e-4, initial_state(dyn),
                                  saveat=saveat, stepsize_controller=ctrl, max_steps=max_steps, throw=False)
        return sol.ys.min() if save else sol.ys.sum(), sol.stats["num_steps"]

    def rk4(fields, dt=5e-4):
        track = eqx.tree_at(FIELDS, turnout, fields)
        dyn = VehicleDynamics.build(vehicle, track, V)
        n = int(round(duration / dt))
        h = duration / n
        stride = max(1, n // (n_save - 1))

        def step(c, _):
            t, y = c
            k1 = dyn(t, y)
            k2 = dyn(t + h / 2, y + h / 2 * k1)
            k3 = dyn(t + h / 2, y + h / 2 * k2)
            k4 = dyn(t + h, y + h * k3)
            return (t + h, y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)), None

        def block(c, _):  # margins saved every `stride` steps (about n_save instants)
            c, _ = jax.lax.scan(step, c, None, length=stride)
            return c, dyn.evaluate(c[0], c[1])[1].margin.min()

        _, m = jax.lax.scan(block, (0.0, initial_state(dyn)), None, length=n // stride)
        return m.min(), jnp.asarray(n // stride * stride)

    return tsit5, rk4


EQX_CHILD = r"""
import os, sys, time, json
sys.path.insert(0, {bench!r})
import jax, jax.numpy as jnp, numpy as np
import profile_rhs as P
vehicle, turnout, V, fields, duration = P.setup({batch}, {speed})
tsit5, _ = P.crossing_kernels(vehicle, turnout, V, duration)
f = jax.jit(jax.vmap(tsit5))
jax.block_until_ready(f(fields))
t0 = time.perf_counter(); m, s = jax.block_until_ready(f(fields)); wall = time.perf_counter() - t0
print("RESULT " + json.dumps(dict(wall_s=wall, steps=float(np.mean(s)))))
"""


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="batch 32, fewer variants (< 2 min)")
    p.add_argument("--batch", type=int, default=None)
    p.add_argument("--speed-kmh", type=float, default=300.0)
    p.add_argument("--json", default=None)
    args = p.parse_args()
    B = args.batch or (32 if args.quick else 256)
    vehicle, turnout, V, fields, duration = setup(B, args.speed_kmh)
    out = dict(machine=machine(), batch=B, speed_kmh=args.speed_kmh)

    # 1. RHS
    N = 100 if args.quick else 300
    many, margs = rhs_loop(vehicle, turnout, V, fields, N)
    compiled = many.lower(*margs).compile()
    jax.block_until_ready(many(*margs))
    t = best_time(lambda: jax.block_until_ready(many(*margs)), repeats=5) / N
    out["rhs"] = dict(us_per_batched_eval=t * 1e6, ns_per_lane_eval=t / B * 1e9)
    print(f"1. RHS, vmapped over {B}: {t * 1e6:.0f} us per batched evaluation, {t / B * 1e9:.0f} ns per lane")
    # 2. XLA
    out["hlo"] = hlo_summary(compiled.as_text())
    print(f"2. XLA: {out['hlo']}")
    out["profile_top"] = profile_top(many, margs)
    print_table(out["profile_top"], [("op", "fusion (jax.profiler)", ""), ("us_per_call", "us/call", ".1f"), ("share", "share", ".2f")])

    # 3. integrators
    tsit5, rk4 = crossing_kernels(vehicle, turnout, V, duration)
    cases = {
        "Tsit5 PID rtol 1e-4 (MC)": lambda f: tsit5(f),
        "Tsit5 fixed 0.5 ms": lambda f: tsit5(f, fixed=5e-4),
        "lax.scan RK4 0.5 ms": lambda f: rk4(f),
    }
    if not args.quick:
        cases.update({
            "Tsit5 PID, max_steps 16384": lambda f: tsit5(f, max_steps=16384),
            "Tsit5 PID, SaveAt(t1) only": lambda f: tsit5(f, save=False),
            "Tsit5 PID rtol 1e-3": lambda f: tsit5(f, rtol=1e-3),
        })
    evals = {"lax.scan RK4 0.5 ms": 4}
    rows = []
    for name, fn in cases.items():
        f = jax.jit(jax.vmap(fn))
        t0 = time.perf_counter()
        jax.block_until_ready(f(fields))
        first = time.perf_counter() - t0
        t0 = time.perf_counter()
        _, steps = jax.block_until_ready(f(fields))
        wall = time.perf_counter() - t0
        steps = float(np.mean(np.asarray(steps)))
        per_step = wall / B / steps
        k = evals.get(name, 6)
        rows.append(dict(case=name, ms_per_crossing=1e3 * wall / B, steps=steps, us_per_lane_step=per_step * 1e6,
                         us_per_lane_eval=per_step / k * 1e6, overhead_us_per_step=(per_step - k * t / B) * 1e6,
                         compile_plus_run_s=first))
        print_table(rows[-1:], [("case", "integrator", ""), ("ms_per_crossing", "ms/crossing", ".1f"), ("steps", "steps", ".0f"),
                                ("us_per_lane_step", "us/lane-step", ".2f"), ("us_per_lane_eval", "us/lane-eval", ".2f"),
                                ("overhead_us_per_step", "non-RHS us/step", ".2f"), ("compile_plus_run_s", "compile+run s", ".1f")])
    out["integrators"] = rows

    # 4. EQX_ON_ERROR=nan (must be set before equinox is imported)
    if not args.quick:
        code = EQX_CHILD.format(bench=os.path.dirname(os.path.abspath(__file__)), batch=B, speed=args.speed_kmh)
        for value in ("raise", "nan"):
            env = dict(os.environ, EQX_ON_ERROR=value)
            proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
            line = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
            if line:
                r = json.loads(line[0][7:])
                out[f"eqx_on_error_{value}"] = r
                print(f"4. EQX_ON_ERROR={value}: MC kernel {1e3 * r['wall_s'] / B:.1f} ms/crossing ({r['steps']:.0f} steps)")
            else:
                print(f"EQX_ON_ERROR={value}: failed {proc.stderr[-1500:]}")
    write_json(args.json, out)


if __name__ == "__main__":
    main()
