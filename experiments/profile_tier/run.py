"""The stability study on the profile contact tier (issue 11): S1002 on 60E1 1:40.

Parts (--parts, comma-separated):
  * conicity: EN 15302 equivalent conicity and flange-contact onset against gauge (= `railjax
    conicity`; results/conicity.json, docs/figures/conicity_vs_gauge.png);
  * critical: the linear critical speed of the coach on the profile tier, linearised about the
    centred wheelset on ideal straight track of nominal gauge 1430-1445 mm, with its implicit
    gradient dV_crit/dG (a uniform change of the gauge; results/critical_vs_gauge.json, .png);
  * nonlinear: the nonlinear critical speed on the profile tier (ramp and bisection, 1435 mm;
    results/nonlinear_critical_speed.json);
  * sts: P_STS of the coach over the default turnout with the profile tier, where each
    realisation's gauge changes the contact geometry, at 200-400 km/h (results/sts/, the same
    outputs as `railjax sts --contact profile`). The gauge-deviation std -- the one calibrated
    quantity -- is this tier's own, railjax sts's default for it
    (`railjax.track.CALIBRATED_GAUGE_STD_PROFILE`, from `python experiments/kisilowski2021/calibrate.py
    --contact profile --n 4096`, results/calibration_n4096.json: P_STS(200 km/h) = 0.85).

Usage: python experiments/profile_tier/run.py [--parts critical,sts] [--realisations 256]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def critical(out: Path, gauges_mm):
    import jax
    import jax.numpy as jnp
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import railjax
    from railjax.stability import linear_critical_speed

    vehicle = railjax.Vehicle.default("coach")
    base = railjax.Track.straight(20.0, dx=1.0)
    rng = (5.0, 250.0)

    def v_crit(shift):
        track = base.with_gauge(base.gauge + shift)
        return linear_critical_speed(vehicle, speed_range=rng, contact="profile", track=track).speed

    grad = jax.grad(v_crit)
    table = railjax.contact.ProfileGeometry.default()

    def centre_conicity(gauge):  # (d/du) (r_l - r_r) / 2 at u = 0: what the linearisation sees
        return jax.grad(lambda u: 0.5 * (table.running(u, gauge).delta_r[0] - table.running(u, gauge).delta_r[1]))(0.0)

    rows = []
    for g in gauges_mm:
        t0 = time.perf_counter()
        shift = jnp.asarray(g / 1000.0 - float(base.gauge[0]))
        res = linear_critical_speed(vehicle, speed_range=rng, contact="profile", track=base.with_gauge(base.gauge + shift))
        row = {"gauge_mm": g, "found": bool(res.found), "speed_kmh": float(res.speed) * 3.6 if bool(res.found) else None,
               "frequency_hz": float(res.frequency) if bool(res.found) else None,
               "centre_conicity": float(centre_conicity(g / 1000.0))}
        if bool(res.found):
            row["dV_dG_kmh_per_mm"] = float(grad(shift)) * 3.6 / 1000.0
        row["wall_s"] = time.perf_counter() - t0
        rows.append(row)
        print(row, flush=True)
    (out / "critical_vs_gauge.json").write_text(json.dumps({"contact": "profile S1002 / 60E1 1:40", "rows": rows}, indent=2))
    fig, ax = plt.subplots(figsize=(6, 4))
    found = [r for r in rows if r["found"]]
    ax.plot([r["gauge_mm"] for r in found], [r["speed_kmh"] for r in found], "o-", label="linear V_crit (profile tier)")
    for r in found:  # tangents from the implicit gradient
        d = 0.4
        ax.plot([r["gauge_mm"] - d, r["gauge_mm"] + d],
                [r["speed_kmh"] - d * r["dV_dG_kmh_per_mm"], r["speed_kmh"] + d * r["dV_dG_kmh_per_mm"]], "r-", lw=2)
    ax.set_xlabel("nominal gauge [mm]")
    ax.set_ylabel("linear critical speed [km/h]")
    ax.set_title("coach on S1002 / 60E1 1:40, linearised at the centre")
    ax.grid(alpha=0.3)
    ax2 = ax.twinx()
    ax2.plot([r["gauge_mm"] for r in rows], [r["centre_conicity"] for r in rows], "g--", lw=1, label="conicity at the centre (right)")
    ax2.set_ylabel("d(r_l - r_r)/2du at u = 0 [-]")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "critical_vs_gauge.png", dpi=120)


def nonlinear(out: Path, methods=("bisection", "ramp")):
    """Nonlinear critical speed of the coach on the profile tier (Vermeulen-Johnson saturation,
    nominal 1435 mm gauge, tangent track): the ramp from 600 km/h down and bisection trials
    started at 8 mm, as the conical tier's critical-speed study does."""
    import railjax
    from railjax.stability import nonlinear_critical_speed

    vehicle = railjax.Vehicle.default("coach")
    path = out / "nonlinear_critical_speed.json"
    keep = json.loads(path.read_text()) if path.exists() else {}
    rows = {m: keep[m] for m in ("bisection", "ramp") if m in keep and m not in methods}  # the methods not rerun
    # the ramp from 600 km/h is a 126 s run: the profiles' flange contact needs more steps than
    # the default limit (a run that stops is recorded, not raised)
    options = railjax.SolverOptions(max_steps=2_000_000)
    for method in methods:
        t0 = time.perf_counter()
        try:
            r = nonlinear_critical_speed(vehicle, method=method, speed_range=(40.0, 600.0 / 3.6), contact="profile",
                                         options=options)
            rows[method] = {"found": bool(r.found), "speed_kmh": float(r.speed) * 3.6 if bool(r.found) else None,
                            "resolution_kmh": float(r.resolution) * 3.6 if bool(r.found) else None,
                            "reason": None if bool(r.found) else r.message}
        except RuntimeError as err:
            rows[method] = {"found": False, "speed_kmh": None, "reason": str(err)}
        rows[method]["wall_s"] = time.perf_counter() - t0
        rows[method]["settings"] = (f"nonlinear_critical_speed(coach, method={method!r}, speed_range=(40, 600/3.6) m/s, "
                                    "contact='profile', options=SolverOptions(max_steps=2_000_000))")
        print(method, rows[method], flush=True)
    path.write_text(json.dumps({"contact": "profile S1002 / 60E1 1:40, gauge 1435 mm", "creep_law": "vermeulen_johnson",
                                **rows}, indent=2))


def sts(out: Path, n: int, speeds):
    cmd = [sys.executable, "-m", "railjax.cli", "sts", "--contact", "profile", "--speeds-kmh", *map(str, speeds),
           "--realisations", str(n), "--seed", "0", "--out", str(out / "sts"), "--quiet"]
    from railjax.track import CALIBRATED_GAUGE_STD_PROFILE  # railjax sts's default for this tier

    print(f"gauge-deviation std {CALIBRATED_GAUGE_STD_PROFILE * 1e3:.3f} mm, calibrated on the profile tier "
          "(railjax.track.CALIBRATED_GAUGE_STD_PROFILE, results/calibration_n4096.json)", flush=True)
    print(" ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--parts", default="critical,sts")
    p.add_argument("--realisations", type=int, default=256)
    p.add_argument("--speeds-kmh", type=float, nargs="+", default=[200.0, 250.0, 300.0, 350.0, 400.0])
    p.add_argument("--gauges-mm", type=float, nargs="+", default=[1430.0 + 0.5 * k for k in range(31)])
    p.add_argument("--nonlinear-methods", default="bisection,ramp", help="which of the nonlinear part's methods to run")
    p.add_argument("--out", type=Path, default=HERE / "results")
    args = p.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    parts = args.parts.split(",")
    if "conicity" in parts:
        subprocess.run([sys.executable, "-m", "railjax.cli", "conicity", "--gauge-mm", "1428", "1430", "1432", "1434", "1435",
                        "1436", "1438", "1440", "1443", "1445", "--amplitude-mm", "2", "3", "4", "6", "--out", str(args.out)],
                       check=True)
    if "critical" in parts:
        critical(args.out, args.gauges_mm)
    if "nonlinear" in parts:
        nonlinear(args.out, tuple(args.nonlinear_methods.split(",")))
    if "sts" in parts:
        sts(args.out, args.realisations, args.speeds_kmh)


if __name__ == "__main__":
    main()
