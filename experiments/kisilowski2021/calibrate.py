"""Calibrate the one unknown turnout quantity allowed (MODEL.md section 4): the standard deviation
of the paper's random gauge deviation, so that the STS probability at 200 km/h equals the
paper's 0.85. The paper's other numbers are then predictions, not fits.

Usage: python experiments/kisilowski2021/calibrate.py [--n 512] [--seed 1] [--contact conical|profile] [--out FILE]
(--contact profile: the profile tier, written to experiments/profile_tier/results/calibration.json.)
Bisection on std with common random numbers (the same key at every std), which makes the
estimate monotone in std.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jax

import railjax

TARGET = 0.85  # K&KA 2021: probability of staying in Omega at 200 km/h
SPEED_KMH = 200.0


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=512)
    p.add_argument("--seed", type=int, default=1)  # not the study's seed 0: calibration and study use independent draws
    p.add_argument("--lo-mm", type=float, default=0.5)
    p.add_argument("--hi-mm", type=float, default=6.0)
    p.add_argument("--iterations", type=int, default=9)
    p.add_argument("--contact", choices=("conical", "profile"), default="conical")
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args()
    if args.out is None:
        here = Path(__file__).resolve().parent
        args.out = (here if args.contact == "conical" else here.parent / "profile_tier") / "results" / "calibration.json"
    vehicle, turnout = railjax.Vehicle.default(), railjax.Turnout.default()
    key = jax.random.key(args.seed)
    V = railjax.kmh_to_ms(SPEED_KMH)
    history = []

    def p_sts(std_mm):
        gen = railjax.IndependentNormalGauge(std=std_mm / 1000.0)
        r = railjax.monte_carlo(vehicle, turnout, V, args.n, key, generator=gen, progress=False, contact=args.contact,
                                keep_traces=False)
        history.append({"std_mm": std_mm, "p_stable": float(r.p_stable[0]), "failures": int(r.failures[0])})
        print(history[-1], flush=True)
        return float(r.p_stable[0])

    t0 = time.perf_counter()
    lo, hi = args.lo_mm, args.hi_mm
    p_lo, p_hi = p_sts(lo), p_sts(hi)
    if not (p_lo >= TARGET >= p_hi):
        raise SystemExit(f"target {TARGET} not bracketed: P({lo} mm) = {p_lo}, P({hi} mm) = {p_hi}")
    for _ in range(args.iterations):
        mid = 0.5 * (lo + hi)
        if p_sts(mid) >= TARGET:
            lo = mid
        else:
            hi = mid
    std_mm = 0.5 * (lo + hi)
    result = {
        "calibrated_quantity": "std of the paper's independent normal gauge deviation (IndependentNormalGauge.std)",
        "target": f"P_STS({SPEED_KMH:.0f} km/h) = {TARGET} (K&KA 2021 section 4)",
        "std_mm": std_mm,
        "bracket_mm": [lo, hi],
        "n": args.n,
        "seed": args.seed,
        "contact": args.contact,
        "history": history,
        "wall_s": time.perf_counter() - t0,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2))
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
