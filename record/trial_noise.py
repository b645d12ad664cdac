"""docs/experiments.md#trial-noise: a trial does not depend on the trials before it, because each one
reseeds the tactile sensor's noise, and would without that reseeding.

On Table I's ts-nvae (a finished ``reproduce`` folder), the first ``K`` trials of seed 0 run in order in
one cell; then trial K-1 runs alone in a fresh cell. With the reseeding (``noise_seed``, as the kit
runs trials) both runs of trial K-1 must agree to the bit; without it (the sensor's noise stream
going on from whatever the cell drew before) they may not.

    python record/trial_noise.py [RESULTS] [K]      # defaults: the kit's results/, K = 10

Prints ``name: value unit`` lines.
"""

from __future__ import annotations

import sys

import numpy as np

from tolerance import table_one_ts_nvae  # record/ is the script's folder, first on the path
from tsnvae_lite import insertion_trials
from tsnvae_lite.sim import Cell, GraspPose


def starts(config: insertion_trials.TrialConfig, cell: Cell, count: int) -> list[tuple[GraspPose, np.ndarray]]:
    """The grasps and starts of the first ``count`` trials, drawn as ``run_trials`` draws them."""
    rng = np.random.default_rng(config.seed)
    out = []
    for _ in range(count):
        grasp = GraspPose.sample(rng, config.grasp_offset)
        out.append((grasp, cell.insertion_position(grasp) + rng.uniform(-config.start_range, config.start_range, 2)))
    return out


def last_trial(estimator, config, count: int, reseed: bool, alone: bool) -> dict:
    with Cell() as cell:
        drawn = starts(config, cell, count)
        for k, (grasp, start) in enumerate(drawn):
            if alone and k < count - 1:
                continue
            # Without reseeding, the noise stream carries on from the cell's previous images.
            record = insertion_trials.trial(cell, estimator, grasp, start, config.control,
                                            noise_seed=(config.seed, k) if reseed else None)
    return record


def main() -> None:
    estimator = table_one_ts_nvae("trial-noise")
    if estimator is None:
        return
    count = int(sys.argv[2]) if len(sys.argv) > 2 else 10
    config = insertion_trials.TrialConfig(trials=count, seed=0)
    for reseed in (True, False):
        after, alone = (last_trial(estimator, config, count, reseed, a) for a in (False, True))
        name = f"trial {count - 1} {'reseeded' if reseed else 'not reseeded'}"
        print(f"{name} after {count - 1} others: {after['error_mm']:.4f} mm, {after['steps']} steps")
        print(f"{name} alone: {alone['error_mm']:.4f} mm, {alone['steps']} steps")
        same = after["error_mm"] == alone["error_mm"] and after["steps"] == alone["steps"]
        print(f"{name} identical: {'yes' if same else 'no'}")


if __name__ == "__main__":
    main()
