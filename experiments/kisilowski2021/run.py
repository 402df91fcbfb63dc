"""Reproduce K&KA 2021 section 4: STS of the default coach over the default turnout at 200, 250,
300 and 350 km/h with 4096 gauge realisations per speed (the paper's generator, its std
calibrated by calibrate.py to the paper's 0.85 at 200 km/h; every other number is a prediction).

Usage: python experiments/kisilowski2021/run.py [--realisations 4096] [--seed 0] [--out DIR]
Equivalent to `railjax sts --contact conical --speeds-kmh 200 250 300 350 --realisations 4096 --seed 0
--out DIR` (the conical tier: its committed results; the profile tier's study is
experiments/profile_tier/run.py).
Writes results.json, table.md, table.csv and fig05...fig17 + sts_probability.png.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from railjax.cli import main as railjax_main


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--realisations", type=int, default=4096)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path(__file__).parent / "results")
    p.add_argument("--quiet", action="store_true")
    args = p.parse_args()
    argv = ["sts", "--contact", "conical", "--speeds-kmh", "200", "250", "300", "350", "--realisations", str(args.realisations),
            "--seed", str(args.seed), "--out", str(args.out)] + (["--quiet"] if args.quiet else [])
    return railjax_main(argv)


if __name__ == "__main__":
    sys.exit(main())
