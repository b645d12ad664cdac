"""docs/experiments.md#template-yaw: how CFIL+Template reads the plug's yaw in the full-pose cell, on the data
of a finished ``reproduce --pose`` folder (30 training grasps, data seed 0; 70 validation grasps, seed 1).

The matcher compares the current tactile image with the expert's prints at known yaws
(``TemplateConfig.yaw_step_deg`` apart). Printed for each way of matching: the yaw picked on the raw images
or on the images less the no-contact frame (``yaw_subtract_background``), and the bank's spacing; the
template's in-plane shift and the yaw against the truth, RMS.

    python record/template_yaw.py results

Prints ``name: value unit`` lines.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np

from tsnvae_lite import data
from tsnvae_lite.baselines import cfil
from tsnvae_lite.baselines import tactile_pose as tp
from tsnvae_lite.sim import Cell, CellConfig


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("results", help="a finished `reproduce --pose` folder (its pose/data/ is used)")
    args = p.parse_args()
    folder = Path(args.results) / "pose" / "data"
    sets = {name: data.load(folder / f"{name}.npz") for name in ("train", "val")}
    with Cell(CellConfig.full_pose()) as cell:
        for step in (2.0, 1.0):
            demo = cfil.demonstrate(cell, yaw_step_deg=step)
            for subtract in (False, True):
                config = replace(tp.TemplateConfig(), yaw_step_deg=step, yaw_subtract_background=subtract)
                matcher = tp.TemplateMatcher(demo.tactile, demo.background, config, (demo.bank_yaws, demo.bank))
                for name, d in sets.items():
                    true = np.c_[tp.plug_in_sensor(d.eval_grasp) - tp.plug_in_sensor([[0.0, 0.0]])[0],
                                 d.eval_grasp[:, 3]]
                    error = np.array([matcher.pose(image) for image in d.tactile]) - matcher.expert_pose() - true
                    x, y = np.sqrt(np.mean(error[:, :2] ** 2, axis=0))
                    print(f"step {step:g} deg, yaw on {'image - no contact' if subtract else 'raw image'}, {name}: "
                          f"{x:.3f} / {y:.3f} mm x_m / y_m, "
                          f"{np.degrees(np.sqrt(np.mean(error[:, 2] ** 2))):.2f} deg yaw",
                          flush=True)


if __name__ == "__main__":
    main()
