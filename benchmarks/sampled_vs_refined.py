"""railjax's refined minimum margin against its own sampled one and against a tight solve.

On realisations 0..n-1 of the default turnout at 300 km/h (the setting of monte_carlo.py):
1. the Monte Carlo at its default tolerances against the same at rtol 1e-9 / atol 1e-12, both
   refining the minimum along the solver's steps (the solver's own error);
2. the default run's refined minimum against the smallest of 1001 saved instants of the same
   run (what the peers of monte_carlo.py compute), and P_STS from each.

Usage: python benchmarks/sampled_vs_refined.py [--n 256] [--speed-kmh 300]
"""

from __future__ import annotations

import argparse
import time

import jax
import numpy as np

import railjax


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=256)
    p.add_argument("--speed-kmh", type=float, default=300.0)
    args = p.parse_args()
    vehicle, turnout = railjax.Vehicle.default(), railjax.Turnout.default()
    speed, key, n = railjax.kmh_to_ms(args.speed_kmh), jax.random.key(0), args.n
    common = dict(batch_size=64, progress=False, n_save=1001)
    d = railjax.monte_carlo(vehicle, turnout, [speed], n, key, keep_traces=False, **common)
    md = d.min_margin_per_wheelset[0]
    t0 = time.perf_counter()
    ref = railjax.monte_carlo(vehicle, turnout, [speed], n, key, keep_traces=False,
                              options=railjax.SolverOptions(rtol=1e-9, atol=1e-12), **common)
    err = np.abs(md - ref.min_margin_per_wheelset[0]).max(axis=-1)
    print(f"default vs rtol 1e-9: largest difference {err.max() * 1e6:.2f} um (realisation {int(np.argmax(err))}); "
          f"P_STS {d.p_stable[0]:.4f} / {ref.p_stable[0]:.4f}; the tight run took {time.perf_counter() - t0:.0f} s")
    s = railjax.monte_carlo(vehicle, turnout, [speed], n, key, keep_traces=True, trace_points=1001, **common)
    sampled = s.margin_trace[0].min(axis=1)
    gap = np.abs(sampled - md).max(axis=-1)
    print(f"sampled (1001 instants) vs refined minimum: largest difference {gap.max() * 1e6:.2f} um (realisation "
          f"{int(np.argmax(gap))}); P_STS from the sampled minimum {(sampled.min(axis=-1) >= 0).mean():.4f}, "
          f"refined {d.p_stable[0]:.4f}")


if __name__ == "__main__":
    main()
