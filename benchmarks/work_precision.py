"""Work-precision of railjax's Monte-Carlo solver choices: error against a tight reference vs time.

Usage: python benchmarks/work_precision.py [--quick] [--speed-kmh 300] [--batch 64]
       [--realisations 4] [--json OUT.json]

Each setting integrates `--batch` gauge realisations of the default turnout by the default
coach, vmapped in one jitted kernel exactly like `railjax.montecarlo` (saved margins at 1001
instants through `SaveAt(fn=...)`); the cost is the compiled run's wall time per crossing. The
error is measured on the first `--realisations` of them against Tsit5 at rtol 1e-9 /
atol 1e-12 (float64): the largest error of the per-realisation minimum margin (the quantity
the STS decision uses) and the largest error anywhere on the margin trace, um. float32 runs in
a child process (railjax enables float64 on import; the child switches it off before building
anything). Columns: steps = attempted steps (accepted + rejected), mean per crossing.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import diffrax
import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _bench import machine, print_table, write_json  # noqa: E402


def settings(quick: bool):
    from railjax import SolverOptions

    S = {
        "Tsit5 PID rtol 1e-3": SolverOptions(rtol=1e-3, atol=1e-6),
        "Tsit5 PID rtol 3e-3": SolverOptions(rtol=3e-3, atol=3e-6),
        "Tsit5 PID rtol 3e-4": SolverOptions(rtol=3e-4, atol=3e-7),
        "Tsit5 PID rtol 1e-4 (MC default)": SolverOptions(rtol=1e-4, atol=1e-7),
        "Tsit5 PID rtol 1e-5": SolverOptions(rtol=1e-5, atol=1e-8),
        "Tsit5 PI(0.3,0.3) rtol 1e-3": (SolverOptions(rtol=1e-3, atol=1e-6), dict(pcoeff=0.3, icoeff=0.3)),
        "Tsit5 PI(0.3,0.3) rtol 1e-4": (SolverOptions(rtol=1e-4, atol=1e-7), dict(pcoeff=0.3, icoeff=0.3)),
        "Bosh3 PID rtol 1e-3": SolverOptions(solver=diffrax.Bosh3(), rtol=1e-3, atol=1e-6),
        "Bosh3 PID rtol 1e-4": SolverOptions(solver=diffrax.Bosh3(), rtol=1e-4, atol=1e-7),
        "Tsit5 fixed 1 ms": SolverOptions(fixed_step=1e-3),
        "Tsit5 fixed 0.5 ms": SolverOptions(fixed_step=5e-4),
        "Bosh3 fixed 0.5 ms": SolverOptions(solver=diffrax.Bosh3(), fixed_step=5e-4),
    }
    if quick:
        keep = ("Tsit5 PID rtol 1e-3", "Tsit5 PID rtol 1e-4 (MC default)", "Tsit5 PI(0.3,0.3) rtol 1e-3", "Tsit5 fixed 0.5 ms")
        S = {k: S[k] for k in keep}
    return S


FLOAT32 = ("Tsit5 PID rtol 1e-3", "Tsit5 PID rtol 1e-4 (MC default)", "Tsit5 fixed 0.5 ms")
"""Settings also run in float32 (the others only in float64)."""


def realisation_fields(indices):
    """Gauge and check-rail clearances (B, n) of realisations `indices` (fold_in(key(0), k)),
    drawn in float64 so that a float32 run integrates the same tracks."""
    import railjax

    turnout, generator, key = railjax.Turnout.default(), railjax.IndependentNormalGauge(), jax.random.key(0)
    tracks = jax.vmap(lambda k: generator.realisation(turnout, key, k))(jnp.asarray(indices))
    return tuple(np.asarray(a) for a in (tracks.gauge, tracks.check_clearance_left, tracks.check_clearance_right))


def crossing_kernel(options, controller_kw, n_save, speed, duration):
    """jit(vmap) over realisations (track fields from `realisation_fields`) -> (margins (B, T, W),
    status, accepted, attempted)."""
    import equinox as eqx

    import railjax
    from railjax.simulate import initial_state, status_code
    from railjax.vehicle import VehicleDynamics

    vehicle, turnout = railjax.Vehicle.default(), railjax.Turnout.default()

    def one(fields):
        track = eqx.tree_at(lambda t: (t.gauge, t.check_clearance_left, t.check_clearance_right), turnout, fields)
        dyn = VehicleDynamics.build(vehicle, track, speed)
        ts = jnp.linspace(0.0, 1.0, n_save) * duration
        if options.fixed_step is None:
            ctrl = diffrax.PIDController(rtol=options.rtol, atol=options.atol, dtmax=options.dtmax, **controller_kw)
            dt0 = options.dt0
        else:
            ctrl, dt0 = diffrax.ConstantStepSize(), options.fixed_step
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(dyn), options.solver, 0.0, duration, dt0, initial_state(dyn),
            saveat=diffrax.SaveAt(ts=ts, fn=lambda t, y, a: dyn.evaluate(t, y)[1].margin),
            stepsize_controller=ctrl, max_steps=options.max_steps, throw=False,
        )
        m = sol.ys
        return m, status_code(sol.result, jnp.all(jnp.isfinite(m))), sol.stats["num_accepted_steps"], sol.stats["num_steps"]

    return jax.jit(jax.vmap(one))


def run_all(names, fields, n_save, speed_kmh, repeats):
    import railjax
    from railjax.simulate import default_duration

    V = railjax.kmh_to_ms(speed_kmh)
    duration = float(default_duration(railjax.Vehicle.default(), railjax.Turnout.default(), V))
    S = settings(quick=False)
    out = {}
    for name in names:
        opts, kw = (S[name], {}) if isinstance(S[name], railjax.SolverOptions) else S[name]
        f = crossing_kernel(opts, kw, n_save, V, duration)
        idx = tuple(jnp.asarray(a, dtype=float) for a in fields)
        t0 = time.perf_counter()
        jax.block_until_ready(f(idx))
        compile_s = time.perf_counter() - t0
        best = float("inf")
        for _ in range(repeats):
            t0 = time.perf_counter()
            m, status, acc, att = jax.block_until_ready(f(idx))
            best = min(best, time.perf_counter() - t0)
        out[name] = dict(margins=np.asarray(m, dtype=np.float64), status=np.asarray(status), accepted=np.asarray(acc),
                         attempted=np.asarray(att), wall_s=best, compile_plus_run_s=compile_s)
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="fewer settings, batch 16, 2 realisations (< 2 min)")
    p.add_argument("--speed-kmh", type=float, default=300.0)
    p.add_argument("--batch", type=int, default=None)
    p.add_argument("--realisations", type=int, default=None)
    p.add_argument("--repeats", type=int, default=None)
    p.add_argument("--no-float32", action="store_true")
    p.add_argument("--json", default=None)
    p.add_argument("--child-float32", default=None, help=argparse.SUPPRESS)
    args = p.parse_args()
    batch = args.batch or (16 if args.quick else 64)
    R = args.realisations or (2 if args.quick else 4)
    repeats = args.repeats or (1 if args.quick else 2)
    n_save = 1001

    if args.child_float32:  # float32 child: switch x64 off before anything is built
        import railjax  # noqa: F401

        fields = realisation_fields(np.arange(batch))
        jax.config.update("jax_enable_x64", False)
        names = [n for n in FLOAT32 if n in settings(args.quick)]
        res = run_all(names, fields, n_save, args.speed_kmh, repeats)
        np.savez(args.child_float32, **{f"{n}|{k}": v for n, r in res.items() for k, v in r.items()})
        return

    import railjax
    from railjax.simulate import default_duration

    names = list(settings(args.quick))
    print(f"work-precision at {args.speed_kmh:g} km/h: batch {batch} (vmapped), errors on {R} realisations vs Tsit5 rtol 1e-9")
    # reference: R lanes only
    V = railjax.kmh_to_ms(args.speed_kmh)
    duration = float(default_duration(railjax.Vehicle.default(), railjax.Turnout.default(), V))
    ref_f = crossing_kernel(railjax.SolverOptions(rtol=1e-9, atol=1e-12), {}, n_save, V, duration)
    t0 = time.perf_counter()
    fields = realisation_fields(np.arange(batch))
    ref, ref_status, ref_acc, _ = jax.block_until_ready(ref_f(tuple(jnp.asarray(a[:R]) for a in fields)))
    ref = np.asarray(ref)
    print(f"reference: {float(np.mean(ref_acc)):.0f} steps, {time.perf_counter() - t0:.1f} s (incl. compile); status {np.asarray(ref_status).tolist()}")
    res = {f"{n} [float64]": r for n, r in run_all(names, fields, n_save, args.speed_kmh, repeats).items()}

    if not args.no_float32:
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "f32.npz")
            cmd = [sys.executable, os.path.abspath(__file__), "--child-float32", path, "--batch", str(batch),
                   "--speed-kmh", str(args.speed_kmh), "--repeats", str(repeats)] + (["--quick"] if args.quick else [])
            proc = subprocess.run(cmd, capture_output=True, text=True)
            if proc.returncode == 0:
                z = np.load(path)
                for key in z.files:
                    n, k = key.split("|")
                    res.setdefault(f"{n} [float32]", {})[k] = z[key]
            else:
                print("float32 child failed:\n" + proc.stderr[-2000:])

    rows = []
    ref_min = ref.reshape(R, -1).min(-1)
    for name, r in res.items():
        m = r["margins"][:R]
        rows.append(dict(
            setting=name,
            ms_per_crossing=1e3 * float(r["wall_s"]) / batch,
            accepted=float(np.mean(r["accepted"])),
            attempted=float(np.mean(r["attempted"])),
            min_margin_error_um=1e6 * float(np.max(np.abs(m.reshape(R, -1).min(-1) - ref_min))),
            trace_error_um=1e6 * float(np.max(np.abs(m - ref))),
            failures=int(np.sum(r["status"] != 0)),
            compile_plus_run_s=float(r["compile_plus_run_s"]),
        ))
    print_table(rows, [("setting", "setting", ""), ("ms_per_crossing", "ms/crossing", ".1f"), ("attempted", "steps", ".0f"),
                       ("accepted", "accepted", ".0f"), ("min_margin_error_um", "min-margin err um", ".3f"),
                       ("trace_error_um", "trace err um", ".2f"), ("failures", "failures", "d")])
    write_json(args.json, dict(machine=machine(), speed_kmh=args.speed_kmh, batch=batch, realisations=R, n_save=n_save,
                               reference="Tsit5 PID rtol 1e-9 atol 1e-12 float64", rows=rows))


if __name__ == "__main__":
    main()
