"""docs/experiments.md#grasp-yaw: how large the in-hand yaw range θ_g must be for the yaw to matter, that
is for an uncompensated grasp (the arm put at the right X and Y, its yaw left as it was) to mostly fail.

For each θ_g it runs the yaw insertion model (``InsertionConfig(yaw=True)``) on ``--trials`` grasps with
a yaw uniform in ±θ_g, each starting from one of the positioning errors Table I's ts-nvae reached in its
40 trials (``RESULTS/trials/ts-nvae.json``, taken in turn), and from no positioning error at all, and
prints the inserted share of each. Everything is seeded.

    python record/grasp_yaw.py [--results results] [--ranges-deg 3 6 9 12 15 18 20] [--trials 80]

Prints ``name: value unit`` lines.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from tsnvae_lite import paths
from tsnvae_lite.sim.insertion import InsertionConfig, InsertionSim


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--results", default=str(paths.ROOT / "results"), help="a finished `reproduce` folder")
    p.add_argument("--ranges-deg", type=float, nargs="+", default=[3, 6, 9, 12, 15, 18, 20], help="θ_g, deg")
    p.add_argument("--trials", type=int, default=80, help="grasps a range")
    p.add_argument("--seed", type=int, default=0, help="seeds the yaws")
    args = p.parse_args()
    record = Path(args.results) / "trials" / "ts-nvae.json"
    if not record.is_file():
        raise SystemExit(f"{record}: no ts-nvae trials; "
                         f"run `python -m tsnvae_lite reproduce --out {args.results}` first.")
    errors = np.array([t["error_xy_mm"] for t in json.loads(record.read_text())["trials"]]) / 1000  # m
    print(f"positioning_errors: {len(errors)} trials, mean {np.linalg.norm(errors, axis=1).mean() * 1000:.3f} mm")
    sim = InsertionSim(InsertionConfig(yaw=True))
    for range_deg in args.ranges_deg:
        yaws = np.random.default_rng(args.seed).uniform(-1, 1, args.trials) * math.radians(range_deg)
        for name, start in (("ts_nvae_error", lambda k: errors[k % len(errors)]), ("no_error", lambda k: np.zeros(2))):
            inserted = sum(sim.trial(start(k), float(yaw)).success for k, yaw in enumerate(yaws))
            print(f"theta_g {range_deg:g} deg {name} inserted: {inserted}/{args.trials} "
                  f"({100 * inserted / args.trials:.1f}%)", flush=True)


if __name__ == "__main__":
    main()
