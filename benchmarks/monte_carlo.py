"""Monte-Carlo throughput of railjax against peer implementations, measured in one run.

Usage: python benchmarks/monte_carlo.py [--quick] [--sizes 256 1024 4096] [--speed-kmh 300]
                                        [--contact profile|conical] [--repeats 1] [--json OUT.json]
(about 12 min on 2 cores; --quick: n = 64, 128, under 2 min)

The quantity: per gauge realisation of the default turnout (`IndependentNormalGauge` at the
contact tier's calibrated std, the realisation k of fold_in(key, k)), one crossing of the
default coach at constant speed in the contact tier `--contact` (default: the profile tier,
what `railjax sts` runs; every peer runs the same tier), and its
minimum flange margin per wheelset: railjax refines it along its steps (`railjax.monte_carlo`),
the peers take the smallest of 1001 saved instants (railjax does more work per crossing), and
the safety maxima (`railjax.montecarlo.SAFETY_OUTPUTS`: 2 m means of Y/Q and SumY, the 100 m rms,
the wheel loads) from the contact forces at the 1001 instants, which railjax's Monte Carlo
returns with every crossing: the numba peer computes them too (`numba`, equal work:
`ratio_vs_numba`) and is also timed without them (`numba_margins`: `ratio_vs_numba_margins_only`);
the scan peer computes the minima only (its ratio understates railjax's lead).
Methods (benchmarks/peers/, identical equations of motion and realisations):

* railjax: `railjax.monte_carlo(..., progress=False, keep_traces=False)`, the default path
  (Tsit5, PID rtol 1e-4 / atol 1e-7, vmapped chunks of 256). A first call compiles (reported
  as compile + run); each size is then timed on its own call.
* numba: hand port of the right-hand side, fixed-step RK4, `prange` over realisations.
* scan: railjax's `VehicleDynamics.evaluate` under a hand-written `lax.scan` RK4, vmapped,
  jitted, the same chunks as railjax.
* solve_ivp: scipy RK45 at railjax's tolerances in a Python loop, in two forms: with the
  right-hand side as plain Python (the numba port's code run with NUMBA_DISABLE_JIT=1 in a child
  process; what a user who writes the equations in Python first gets: `ratio_vs_solve_ivp`,
  1 realisation), and with the numba-compiled right-hand side (the strong form:
  `ratio_vs_solve_ivp_numba_rhs`, a small subset); reported per crossing.

Equal accuracy: first, on 8 realisations (quick: 2), the largest error of each method's per-wheelset
minimum over the 1001 saved instants against a tight reference (railjax's Monte Carlo at rtol
1e-9 / atol 1e-12, the same instants) is measured; the RK4 step of numba and scan is the largest
one tried whose error is at most railjax default's (the stricter rule of earlier runs, every
smaller step too, is reported beside it). The steps tried: whole fractions of the save interval
(`--substeps`; the saved instants are step points) and, for numba, any step count per crossing
(`--dense-steps`: the margins at the saved instants from the state's cubic Hermite interpolant
between steps, `numba_rk4.rk4_dense_crossing`), so that numba is not held to the save grid's
steps (on the profile tier 1.68 ms is too coarse and 0.84 ms five times more accurate than
needed); the scan peer has no interpolation and keeps to the save grid. Then throughput, crossings per second
(wall time, 2 cores here; with --repeats R, the best of R rounds over the methods). Ratios in the JSON: peer time per crossing / railjax time per
crossing at the largest size measured (> 1: railjax is faster).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import jax
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # benchmarks.peers

import railjax
from benchmarks.peers import common, numba_rk4, scan_rk4, solve_ivp_loop
from railjax.montecarlo import MC_SOLVER_OPTIONS, SAFETY_OUTPUTS

REFERENCE_OPTIONS = railjax.SolverOptions(rtol=1e-9, atol=1e-12)


def machine() -> dict:
    model = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return {"cpu": model, "cores": cores, "platform": platform.platform(), "numba_threads": _numba_threads(),
            "load_average_at_start": list(os.getloadavg())}


def _numba_threads():
    import numba

    return int(numba.config.NUMBA_NUM_THREADS)


def versions() -> dict:
    import diffrax
    import equinox
    import numba
    import scipy

    return {"python": platform.python_version(), "railjax": railjax.__version__, "jax": jax.__version__,
            "diffrax": diffrax.__version__, "equinox": equinox.__version__, "numba": numba.__version__,
            "scipy": scipy.__version__, "numpy": np.__version__}


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def _safety_array(result) -> np.ndarray:
    """The safety maxima (n, 5) of a one-speed `MonteCarloResult`, in `SAFETY_OUTPUTS` order."""
    return np.stack([np.asarray(result.safety_maxima[k][0]) for k in SAFETY_OUTPUTS], axis=-1)


def _um(x) -> float:
    return float(x) * 1e6


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="small sizes and fewer realisations (< 2 min)")
    p.add_argument("--sizes", type=int, nargs="+", default=None, help="numbers of realisations (default 256 1024 4096)")
    p.add_argument("--speed-kmh", type=float, default=300.0)
    p.add_argument("--contact", choices=("profile", "conical"), default="profile",
                   help="contact tier of every method (default: profile, `railjax sts`'s default)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--accuracy-realisations", type=int, default=None, help="default 8 (quick: 2)")
    p.add_argument("--substeps", type=int, nargs="+", default=None,
                   help="RK4 steps per save interval to try (step = duration / 1000 / substeps)")
    p.add_argument("--dense-steps", type=int, nargs="+", default=None,
                   help="numba RK4 step counts per crossing to try besides (any number: the margins at the saved "
                        "instants interpolated; default 750 1250 1500; quick: 1500)")
    p.add_argument("--ivp-realisations", type=int, default=None, help="solve_ivp subset (default 8; quick: 2)")
    p.add_argument("--repeats", type=int, default=None, help="timed rounds per size, best kept (default 1; quick: 2)")
    p.add_argument("--json", default=None)
    args = p.parse_args()
    q = args.quick
    sizes = args.sizes or ([64, 128] if q else [256, 1024, 4096])
    n_acc = args.accuracy_realisations or (2 if q else 8)
    substeps_list = sorted(set(args.substeps or ([1, 2, 4] if q else [1, 2, 3, 4, 6, 8])))
    dense_list = sorted(set(args.dense_steps or ([1500] if q else [750, 1250, 1500])))
    n_ivp = args.ivp_realisations or (2 if q else 8)
    repeats = args.repeats or (2 if q else 1)
    batch = min(256, min(sizes))  # railjax's default chunk is min(n, 256); one chunk shape for all sizes

    vehicle, turnout = railjax.Vehicle.default("coach"), railjax.Turnout.default()
    speed = railjax.kmh_to_ms(args.speed_kmh)
    key = jax.random.key(args.seed)
    contact = args.contact
    std = railjax.track.CALIBRATED_GAUGE_STD_PROFILE if contact == "profile" else railjax.track.CALIBRATED_GAUGE_STD
    generator = railjax.IndependentNormalGauge(std=std)
    problem = common.build_problem(vehicle, turnout, speed, contact=contact)
    common.initial_state_check(problem)
    duration, n_save = problem.duration, common.N_SAVE
    print(f"railjax Monte Carlo throughput vs peers: {vehicle.layout} over '{turnout.name}' at {args.speed_kmh:g} km/h, "
          f"{duration:.4f} s per crossing, {contact} contact tier (gauge std {std * 1e3:.3f} mm), min margin over {n_save} "
          "saved instants")
    info = machine()
    print(f"machine: {info['cpu']}, {info['cores']} cores (numba threads {info['numba_threads']})")
    compile_s = {}

    # ------------------------------------------------------------------ railjax: compile, first size
    def mc(n):
        r = railjax.monte_carlo(vehicle, turnout, [speed], n, key, batch_size=batch, progress=False, keep_traces=False,
                                contact=contact, generator=generator)
        return r.min_margin_per_wheelset[0], r.status[0], r.settings["mean_solver_steps"][0]

    (warm_min, _, warm_steps), first = _timed(lambda: mc(batch))
    compile_s["railjax_first_call_s"] = first

    # ------------------------------------------------------------------ accuracy on n_acc realisations
    print(f"\naccuracy on realisations 0..{n_acc - 1} (largest |error| of the per-wheelset minimum margins, "
          f"and of the margins at all {n_save} instants, against railjax rtol 1e-9 / atol 1e-12):")
    # like with like: every method's minimum over the same n_save saved instants (the peers sample;
    # railjax's Monte Carlo refines its minimum between them, a further correction of up to
    # 0.16 mm that the peers do not make: its throughput below includes that work)
    acc = dict(progress=False, keep_traces=True, n_save=n_save, trace_points=n_save, contact=contact, generator=generator)
    ref = railjax.monte_carlo(vehicle, turnout, [speed], n_acc, key, options=REFERENCE_OPTIONS, **acc)
    ref_trace = ref.margin_trace[0]
    ref_min = ref_trace.min(axis=1)
    assert ref.margin_trace.shape[2] == n_save
    rows = []
    rj = railjax.monte_carlo(vehicle, turnout, [speed], n_acc, key, **acc)
    rows.append({"method": "railjax default (Tsit5, rtol 1e-4, atol 1e-7)", "key": "railjax",
                 "rhs_per_crossing": None, "steps_per_crossing": warm_steps,
                 "min_margin_error_um": _um(np.abs(rj.margin_trace[0].min(axis=1) - ref_min).max()),
                 "trace_error_um": _um(np.abs(rj.margin_trace[0] - ref_trace).max()),
                 "refined_min_error_um": _um(np.abs(rj.min_margin_per_wheelset[0] - ref.min_margin_per_wheelset[0]).max())})
    Tr_acc = common.realisation_arrays(turnout, key, np.arange(n_acc), generator)
    (_, _, _, _), compile_s["numba_first_call_s"] = _timed(  # compile, or load numba's cache
        lambda: numba_rk4.run(problem, Tr_acc[:1], substeps_list[0]))
    for m in substeps_list:
        mn, tr, ok, _ = numba_rk4.run(problem, Tr_acc, m, keep_trace=True)
        rows.append({"method": f"RK4 fixed step {numba_rk4.step_size(problem, m) * 1e3:.4f} ms ({m} per save interval)",
                     "key": f"rk4_{m}", "substeps": m, "step_s": numba_rk4.step_size(problem, m),
                     "steps_per_crossing": (n_save - 1) * m, "rhs_per_crossing": 4 * (n_save - 1) * m + 1,
                     "min_margin_error_um": _um(np.abs(mn - ref_min).max()),
                     "trace_error_um": _um(np.abs(tr - ref_trace).max()), "ok": bool(ok.all())})
    for N in dense_list:  # numba only: steps between the save grid's, the saved margins interpolated
        mn, tr, ok, _ = numba_rk4.run(problem, Tr_acc, None, keep_trace=True, n_steps=N)
        rows.append({"method": f"RK4 fixed step {duration / N * 1e3:.4f} ms ({N} steps, margins interpolated; numba)",
                     "key": f"rk4_dense_{N}", "substeps": None, "n_steps": N, "step_s": duration / N,
                     "steps_per_crossing": N, "rhs_per_crossing": 4 * N + 1,
                     "min_margin_error_um": _um(np.abs(mn - ref_min).max()),
                     "trace_error_um": _um(np.abs(tr - ref_trace).max()), "ok": bool(ok.all())})
    (ivp_min, ivp_trace, ivp_ok, ivp_nfev), _ = _timed(lambda: solve_ivp_loop.run(problem, Tr_acc, keep_trace=True))
    rows.append({"method": "solve_ivp RK45 (rtol 1e-4, atol 1e-7)", "key": "solve_ivp", "rhs_per_crossing": ivp_nfev,
                 "steps_per_crossing": None,
                 "min_margin_error_um": _um(np.abs(ivp_min - ref_min).max()),
                 "trace_error_um": _um(np.abs(ivp_trace - ref_trace).max()), "ok": bool(ivp_ok.all())})
    print(f"  {'method':52s} {'steps':>7s} {'RHS evals':>9s} {'min-margin err um':>18s} {'trace err um':>13s}")
    for r in rows:
        steps = "" if r["steps_per_crossing"] is None else f"{r['steps_per_crossing']:.0f}"
        rhs = "" if r["rhs_per_crossing"] is None else f"{r['rhs_per_crossing']:.0f}"
        trace = "(--quick)" if r["trace_error_um"] is None else f"{r['trace_error_um']:.3f}"
        print(f"  {r['method']:52s} {steps:>7s} {rhs:>9s} {r['min_margin_error_um']:18.3f} {trace:>13s}")
    target = rows[0]["min_margin_error_um"]
    # equal accuracy (issue 14): the largest step whose error is at most railjax default's; for
    # comparison the stricter rule of earlier runs, the largest step such that every smaller step
    # tried is at most railjax's too (errors are not monotone in the step: phase errors cancel).
    # numba takes its pick among all steps tried (on the save grid or between it); the scan peer,
    # which has no interpolation, among the save grid's (`aligned`)
    def _pick(strict, aligned=False):
        rk4_rows = [r for r in rows if r["key"].startswith("rk4_") and (r["substeps"] is not None or not aligned)]
        if not strict:  # the largest step within railjax's error
            return next((r for r in sorted(rk4_rows, key=lambda r: -r["step_s"]) if r["min_margin_error_um"] <= target), None)
        pick = None
        for r in sorted(rk4_rows, key=lambda r: r["step_s"]):  # from the smallest step up, while accurate
            if r["min_margin_error_um"] > target:
                break
            pick = r
        return pick

    chosen, strict_choice, scan_choice = _pick(strict=False), _pick(strict=True), _pick(strict=False, aligned=True)
    step_rules = {"largest_accurate_step_s": None if chosen is None else chosen["step_s"],
                  "largest_step_all_smaller_accurate_s": None if strict_choice is None else strict_choice["step_s"],
                  "scan_largest_accurate_step_on_the_save_grid_s": None if scan_choice is None else scan_choice["step_s"]}
    if strict_choice is not None:
        print(f"  (stricter rule, every smaller step accurate too: {strict_choice['step_s'] * 1e3:.4f} ms)")
    aligned_rows = [r for r in rows if r["key"].startswith("rk4_") and r["substeps"] is not None]
    smallest = min(aligned_rows, key=lambda r: r["step_s"])
    if chosen is None:
        chosen = smallest
        print(f"  no RK4 step tried reaches railjax default's {target:.3f} um; using the smallest, "
              f"{chosen['step_s'] * 1e3:.4f} ms")
    scan_choice = scan_choice or smallest
    substeps = scan_choice["substeps"]
    substeps_numba, numba_steps = chosen["substeps"], chosen.get("n_steps")  # one of the two is None
    if rows[0]["trace_error_um"] is not None:  # for information: the same choice on the trace error
        by_trace = [r for r in sorted(aligned_rows, key=lambda r: -r["step_s"]) if r["trace_error_um"] <= rows[0]["trace_error_um"]]
        print("  (on the trace error instead: " + (f"{by_trace[0]['step_s'] * 1e3:.4f} ms)" if by_trace else "no step tried)"))
    print(f"  -> equal accuracy: numba RK4 step {chosen['step_s'] * 1e3:.4f} ms ({chosen['steps_per_crossing']} steps), "
          f"error {chosen['min_margin_error_um']:.3f} um <= railjax default {target:.3f} um; scan RK4 on the save grid "
          f"{scan_choice['step_s'] * 1e3:.4f} ms ({substeps} per save interval)")
    # the safety maxima (railjax computes them in every crossing; numba in its equal-work mode):
    # their largest relative error against the reference, per quantity
    # (on the Monte Carlo's default grid, as in the throughput runs: the forces at every
    # SAFETY_STRIDE-th of its instants, the peers' 1001; the runs above save 1001 instants only)
    plain = dict(progress=False, keep_traces=False, contact=contact, generator=generator)
    ref_safety = _safety_array(railjax.monte_carlo(vehicle, turnout, [speed], n_acc, key, options=REFERENCE_OPTIONS, **plain))
    rj_safety = _safety_array(railjax.monte_carlo(vehicle, turnout, [speed], n_acc, key, batch_size=batch, **plain))
    _, _, _, nb_safety = numba_rk4.run(problem, Tr_acc, substeps_numba, n_steps=numba_steps, safety=True)
    safety_error = {"railjax": dict(zip(SAFETY_OUTPUTS, np.abs(rj_safety / ref_safety - 1).max(axis=0).tolist())),
                    "numba": dict(zip(SAFETY_OUTPUTS, np.abs(nb_safety / ref_safety - 1).max(axis=0).tolist()))}
    for name, errors in safety_error.items():
        print(f"  safety maxima, largest relative error ({name}): "
              + ", ".join(f"{k} {100 * v:.2f} %" for k, v in errors.items()))

    # ------------------------------------------------------------------ warm-up of the peers
    common.realisation_chunks(turnout, key, batch, batch, generator)  # compile the realisations' chunk shape
    scan = dict(batch_size=batch, generator=generator, contact=contact)
    (_, _, _), compile_s["scan_first_call_s"] = _timed(
        lambda: scan_rk4.run(vehicle, turnout, speed, duration, batch, key, substeps, **scan))

    # ------------------------------------------------------------------ throughput
    print(f"\nthroughput (crossings per second, wall time, best of {repeats}; chunks of {batch} for railjax and scan; "
          f"numba prange over {info['numba_threads']} threads):")
    table = []
    for n in sizes:
        def numba_all(n=n, safety=True):
            Tr = common.realisation_chunks(turnout, key, n, batch, generator)  # realisations included in the time
            return numba_rk4.run(problem, Tr, substeps_numba, n_steps=numba_steps, safety=safety)

        # "numba": the same outputs as railjax's Monte Carlo (the minimum margins and the safety
        # maxima of the contact forces at the 1001 instants); "numba_margins": the minima only
        methods = {"railjax": lambda n=n: mc(n), "numba": numba_all, "numba_margins": lambda n=n: numba_all(n, False),
                   "scan": lambda n=n: scan_rk4.run(vehicle, turnout, speed, duration, n, key, substeps, **scan)}
        times = {name: [] for name in methods}
        out = {}
        for _ in range(repeats):  # rounds over the methods (the machine is shared: best of the rounds)
            for name, fn in methods.items():
                out[name], t = _timed(fn)
                times[name].append(t)
        (rj_min, rj_status, rj_steps), (nb_min, _, nb_ok, _), (sc_min, _, sc_ok) = out["railjax"], out["numba"], out["scan"]
        t_rj, t_nb, t_sc = min(times["railjax"]), min(times["numba"]), min(times["scan"])
        t_nbm = min(times["numba_margins"])
        row = {"n": n, "railjax_s": t_rj, "numba_s": t_nb, "numba_margins_only_s": t_nbm, "scan_s": t_sc,
               "railjax_per_s": n / t_rj, "numba_per_s": n / t_nb, "numba_margins_only_per_s": n / t_nbm,
               "scan_per_s": n / t_sc,
               "railjax_mean_steps": rj_steps, "railjax_failures": int((rj_status != 0).sum()),
               "numba_failures": int((~nb_ok).sum()), "scan_failures": int((~sc_ok).sum()),
               "max_abs_diff_numba_vs_railjax_um": _um(np.abs(nb_min - rj_min).max()),
               "max_abs_diff_scan_vs_railjax_um": _um(np.abs(sc_min - rj_min).max()),
               "max_abs_diff_scan_vs_numba_um": _um(np.abs(sc_min - nb_min).max()),
               "p_stable_railjax": float(np.mean((rj_min.min(axis=1) >= 0) & (rj_status == 0))),
               "p_stable_numba": float(np.mean(nb_min.min(axis=1) >= 0)),
               "p_stable_scan": float(np.mean(sc_min.min(axis=1) >= 0)), "all_times_s": times}
        table.append(row)
        print(f"  n = {n:5d}: railjax {row['railjax_per_s']:7.1f}/s ({t_rj:7.1f} s)   numba {row['numba_per_s']:7.1f}/s "
              f"({t_nb:6.1f} s; margins only {row['numba_margins_only_per_s']:7.1f}/s)   scan {row['scan_per_s']:7.1f}/s ({t_sc:6.1f} s)   "
              f"max |min margin - railjax| numba {row['max_abs_diff_numba_vs_railjax_um']:.2f} um, "
              f"scan {row['max_abs_diff_scan_vs_railjax_um']:.2f} um (scan - numba {row['max_abs_diff_scan_vs_numba_um']:.1e} um); P_STS {row['p_stable_railjax']:.3f} / "
              f"{row['p_stable_numba']:.3f} / {row['p_stable_scan']:.3f}")

    # solve_ivp on a subset
    Tr_ivp = common.realisation_arrays(turnout, key, np.arange(n_ivp), generator)
    ivp_times = []
    for _ in range(repeats):
        (_, _, ivp_ok2, ivp_nfev2), t = _timed(lambda: solve_ivp_loop.run(problem, Tr_ivp))
        ivp_times.append(t)
    t_ivp = min(ivp_times)
    ivp = {"n": n_ivp, "s": t_ivp, "per_s": n_ivp / t_ivp, "mean_nfev": ivp_nfev2, "failures": int((~ivp_ok2).sum()),
           "all_times_s": ivp_times}
    print(f"  solve_ivp (Python loop, subset of {n_ivp} realisations): {ivp['per_s']:.2f}/s ({t_ivp:.1f} s, "
          f"{ivp_nfev2:.0f} RHS evaluations per crossing)  [per-crossing rate of a subset]")

    # solve_ivp as most users write it first: the same right-hand side as plain Python (the numba
    # port run with NUMBA_DISABLE_JIT=1, in a child process), on 1 realisation
    py = _solve_ivp_plain_python(args.speed_kmh, args.seed, contact, std)
    print(f"  solve_ivp, plain-Python right-hand side (1 realisation): {1.0 / py['s']:.3f}/s ({py['s']:.1f} s, "
          f"{py['nfev']:.0f} RHS evaluations, {1e6 * py['rhs_s']:.0f} us per evaluation)")

    last = table[-1]
    t_rj_per = last["railjax_s"] / last["n"]
    ratios = {"ratio_vs_numba": (last["numba_s"] / last["n"]) / t_rj_per,
              "ratio_vs_numba_margins_only": (last["numba_margins_only_s"] / last["n"]) / t_rj_per,
              "ratio_vs_scan": (last["scan_s"] / last["n"]) / t_rj_per,
              "ratio_vs_solve_ivp": py["s"] / t_rj_per,
              "ratio_vs_solve_ivp_numba_rhs": (t_ivp / n_ivp) / t_rj_per}
    compile_s["railjax_compile_s_estimate"] = first - batch * t_rj_per
    compile_s["scan_compile_s_estimate"] = compile_s["scan_first_call_s"] - batch * (last["scan_s"] / last["n"])
    print("\ncompile: railjax first call {:.1f} s (about {:.1f} s compile), scan first call {:.1f} s (about {:.1f} s "
          "compile), numba first call {:.2f} s (1 crossing; compile, or load from numba's cache)".format(
              first, compile_s["railjax_compile_s_estimate"], compile_s["scan_first_call_s"],
              compile_s["scan_compile_s_estimate"], compile_s["numba_first_call_s"]))
    print(f"time per crossing relative to railjax at n = {last['n']} (> 1: railjax faster): "
          f"numba {ratios['ratio_vs_numba']:.3f} (margins only {ratios['ratio_vs_numba_margins_only']:.3f}), scan {ratios['ratio_vs_scan']:.3f}, "
          f"solve_ivp {ratios['ratio_vs_solve_ivp']:.0f} (plain-Python RHS) / {ratios['ratio_vs_solve_ivp_numba_rhs']:.2f} (numba RHS)")

    result = {
        "benchmark": "monte_carlo_throughput_vs_peers",
        "machine": info,
        "versions": versions(),
        "settings": {"quick": q, "vehicle": vehicle.layout, "turnout": turnout.name, "speed_kmh": args.speed_kmh,
                     "speed_m_s": speed, "duration_s": duration, "n_save": n_save, "seed": args.seed,
                     "sizes": sizes, "batch_size": batch, "contact": contact,
                     "generator": f"IndependentNormalGauge(std={std!r})",
                     "railjax_options": {"solver": "Tsit5", "rtol": MC_SOLVER_OPTIONS.rtol, "atol": MC_SOLVER_OPTIONS.atol,
                                         "dtmax": MC_SOLVER_OPTIONS.dtmax},
                     "reference_options": {"rtol": REFERENCE_OPTIONS.rtol, "atol": REFERENCE_OPTIONS.atol},
                     "rk4_substeps": substeps, "rk4_step_s": numba_rk4.step_size(problem, substeps),
                     "numba_rk4_step_s": chosen["step_s"], "numba_rk4_steps_per_crossing": chosen["steps_per_crossing"],
                     "rk4_dense_steps_tried": dense_list,
                     "rk4_substeps_tried": substeps_list, "rk4_step_rules": step_rules, "accuracy_realisations": n_acc,
                     "solve_ivp_realisations": n_ivp,
                     "repeats": repeats,
                     "timing": "wall time of one call per size (best of `repeats` rounds over the methods), after a "
                               "warm-up (compile) call of each method; "
                               "realisation generation included for railjax, numba and scan (for solve_ivp, "
                               "generated before the timing: negligible at its cost per crossing)"},
        "accuracy": rows,
        "safety_maxima_relative_error": safety_error,
        "throughput": table,
        "solve_ivp_subset": ivp,
        "solve_ivp_plain_python": py,
        "compile": compile_s,
        "load_average_at_end": list(os.getloadavg()),
        **ratios,
    }
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=2)
        print(f"wrote {args.json}")


_PLAIN_PYTHON_CHILD = """
import json, sys, time
sys.path.insert(0, {root!r})
import jax, numpy as np, railjax
from benchmarks.peers import common, numba_rk4, solve_ivp_loop
vehicle, turnout = railjax.Vehicle.default(), railjax.Turnout.default()
problem = common.build_problem(vehicle, turnout, railjax.kmh_to_ms({speed_kmh}), contact={contact!r})
Tr = common.realisation_arrays(turnout, jax.random.key({seed}), np.arange(1), railjax.IndependentNormalGauge(std={std!r}))
y = problem.y0
t0 = time.perf_counter()
for _ in range(50):
    numba_rk4.rhs_alloc(0.1, y, problem.P, problem.I, problem.E, problem.Tc, np.ascontiguousarray(Tr[0]), problem.G)
rhs_s = (time.perf_counter() - t0) / 50
t0 = time.perf_counter()
mins, _, ok, nfev = solve_ivp_loop.run(problem, Tr)
print(json.dumps({{"s": time.perf_counter() - t0, "nfev": nfev, "ok": bool(ok.all()), "rhs_s": rhs_s,
                  "min_margin_m": mins.tolist()}}))
"""


def _solve_ivp_plain_python(speed_kmh: float, seed: int, contact: str, std: float) -> dict:
    """solve_ivp with the port's right-hand side interpreted by Python (NUMBA_DISABLE_JIT=1):
    the same code, the same equations, what a user gets who writes them in Python first."""
    import subprocess

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    code = _PLAIN_PYTHON_CHILD.format(root=root, speed_kmh=speed_kmh, seed=seed, contact=contact, std=std)
    out = subprocess.run([sys.executable, "-c", code], env=dict(os.environ, NUMBA_DISABLE_JIT="1"),
                         capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


if __name__ == "__main__":
    main()
