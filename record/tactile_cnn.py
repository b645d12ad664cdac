"""docs/experiments.md#tactile-cnn: how well CFIL's two tactile estimators find the plug in the sensor
frame, on the data of Table I (30 training grasps, data seed 0; 70 validation grasps, seed 1).

- CFIL+TactileCNN's network (``tactile_pose.TactilePoseNet``, trained as ``cfil`` trains it) on labels
  with the annotator's 1 px error and on exact labels; beside it a ridge read-out of 4 x 4 block means
  on the same noisy labels, its penalty by leave-one-out (the shallow alternative, not adopted);
- CFIL+Template on the raw image and on the image minus the no-contact frame, against the expert's
  image: the displacement it finds against the true one, on the training and the validation grasps.

    python record/tactile_cnn.py [--seeds 0 1]

Prints ``name: value unit`` lines (RMS error per axis, x_m / y_m, mm).
"""

from __future__ import annotations

import argparse
import math

import numpy as np
import torch

from stratified_grasps import ridge  # record/ is the script's folder, first on the path
from tsnvae_lite import data
from tsnvae_lite.baselines import cfil
from tsnvae_lite.baselines import tactile_pose as tp
from tsnvae_lite.sim import Cell, CellConfig


def rms(error: np.ndarray) -> str:
    x, y = np.sqrt((np.asarray(error) ** 2).mean(axis=0))
    return f"{x:.3f} / {y:.3f} mm x_m / y_m"


def blocks(images: np.ndarray, grid: int = 4) -> np.ndarray:
    s = images.shape[1] // grid
    means = (images.astype(float) / 255).reshape(len(images), grid, s, grid, s, 3).mean(axis=(2, 4))
    return means.reshape(len(images), -1)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1], help="network and annotation seeds")
    args = p.parse_args()
    torch.set_num_threads(1)
    train, val = (data.collect(CellConfig(episodes=n, seed=s), progress=False) for n, s in ((30, 0), (70, 1)))
    truth = {name: tp.plug_in_sensor(np.asarray(d.eval_grasp)) for name, d in (("train", train), ("val", val))}
    for seed in args.seeds:
        for sigma in (tp.ANNOTATION_SIGMA_MM, 0.0):
            config = cfil.CFILConfig(annotation_sigma_mm=sigma)
            net, scale, _ = cfil._train_tactile(config, train, seed, math.inf, progress=False)
            with torch.no_grad():
                found = net(tp.to_tensor(val.tactile)).numpy() * scale
            print(f"tactile cnn seed {seed} labels ±{sigma:.3f} mm validation: {rms(found - truth['val'])}")
        _, noisy = cfil.tactile_labels(train, cfil.CFILConfig(), seed)
        mean, scale, weights = ridge(blocks(train.tactile), noisy)
        found = np.c_[(blocks(val.tactile) - mean) / scale, np.ones(len(val.tactile))] @ weights
        print(f"ridge 4x4 blocks seed {seed} noisy labels validation: {rms(found - truth['val'])}", flush=True)
    with Cell() as cell:
        demo = cfil.demonstrate(cell)
    expert = tp.plug_in_sensor(np.zeros((1, 2)))[0]
    for subtract in (False, True):
        matcher = tp.TemplateMatcher(demo.tactile, demo.background, tp.TemplateConfig(subtract_background=subtract))
        for name, d in (("train", train), ("val", val)):
            shift = np.array([matcher.pose(image) - matcher.expert_pose() for image in d.tactile])
            label = "minus background" if subtract else "raw"
            print(f"template {label} {name}: {rms(shift - (truth[name] - expert))}", flush=True)


if __name__ == "__main__":
    main()
