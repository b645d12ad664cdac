"""docs/experiments.md#yaw-catch: how far a yaw error the USB-A receptacle's chamfer turns in, and how that
depends on the grasp's torsion stiffness (``InsertionConfig.yaw_stiffness``), the one value of the yaw
model that the geometry does not fix.

For each stiffness (a factor times the kit's), it runs ``sim.insertion.yaw_curve`` at zero positioning
error and prints the largest yaw up to which every trial inserted, beside the geometric limit where the
shell's corners meet the chamfer's outer edge.

    python record/yaw_catch.py --trials 20

Prints ``name: value unit`` lines.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import replace

import numpy as np

from tsnvae_lite.sim.insertion import InsertionConfig, InsertionSim, yaw_catch_deg, yaw_curve


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--factors", type=float, nargs="+", default=[0.25, 1.0, 4.0, 16.0], help="times the kit's stiffness")
    p.add_argument("--trials", type=int, default=20, help="insertions a yaw")
    p.add_argument("--seed", type=int, default=0, help="seeds the yaws' signs")
    args = p.parse_args()
    kit = InsertionConfig(yaw=True)
    print(f"geometric_limit: {math.degrees(kit.yaw_catch_range):.2f} deg")
    yaws = [float(v) for v in np.arange(0, 15.5, 0.5)]
    for factor in args.factors:
        config = replace(kit, yaw_stiffness=factor * kit.yaw_stiffness)
        rows = yaw_curve(yaws, [0.0], args.trials, seed=args.seed, sim=InsertionSim(config))
        caught = yaw_catch_deg(rows)
        print(f"catch_x{factor:g} ({config.yaw_stiffness:.3g} N m/rad): {caught if caught is not None else 0:g} deg",
              flush=True)


if __name__ == "__main__":
    main()
