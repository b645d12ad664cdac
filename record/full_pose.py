"""docs/experiments.md#full-pose: TS-NVAE with a 3-D latent (x, y, yaw), ``ts-nvae-pose``, on the full-pose
protocol (``CellConfig.full_pose()``), judged on several data seeds.

For each data seed k it collects full-pose training (30 episodes, seed 2k) and validation (70 episodes,
seed 2k + 1) data, trains ts-nvae-pose with Table I's budget (``record/ablation.py``'s data and budget
options) and its own training settings (``methods``), and prints r, slope and the insertion-position error
of each axis (X and Y in mm, the yaw in deg). ``--set`` changes ``ModelConfig`` or ``TrainConfig`` fields as
in ``record/ablation.py``. Runs are kept in ``--out`` and picked up when run again. It also prints r over
the validation frames within the trials' start range of their episode's insertion pose (±10 mm, ±0.17 rad):
where the walks go farther, the socket can leave the camera's view.

    python record/full_pose.py --data-seeds 0 1 --threads 1
    python record/full_pose.py --set model.hidden=64 --data-seeds 0 1 --threads 1

Prints ``name: value unit`` lines.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import ablation  # record/ is the script's folder, first on the path
from tsnvae_lite import latent_metrics, methods, models, train
from tsnvae_lite.insertion_trials import TrialConfig
from tsnvae_lite.sim.config import FULL_POSE


def main() -> None:
    p = ablation.parser(__doc__.splitlines()[0])
    p.add_argument("--set", action="append", default=[], metavar="CONFIG.FIELD=VALUE", help="a change (repeatable)")
    args = p.parse_args()
    changes = ablation.parse_changes(args.set)
    if changes["cell"]:
        raise SystemExit("--set cell.*: the full-pose protocol is CellConfig.full_pose(); "
                         "change the model or training.")
    name = "pose" if not args.set else f"pose {ablation.tag(changes)}"
    for seed in args.data_seeds:
        train_data, val_data = ablation.datasets(Path(args.out), seed, FULL_POSE, args.train_episodes)
        budget = (args.train_episodes, args.steps, args.tactile_phase_steps)
        label = "ts-nvae-pose" + ("" if not args.set else f"-{ablation.tag(changes)}")
        run = Path(args.out) / "runs" / (f"{label}-data-{seed}" + ("" if budget == ablation.DEFAULT_BUDGET else
                                                                  "-n{}-s{}-p{}".format(*budget)))
        config = replace(train.TrainConfig(steps=args.steps, threads=args.threads,
                                           tactile_phase_steps=args.tactile_phase_steps),
                         **{**methods.get("ts-nvae-pose").training, **changes["train"]})
        result = train.train(models.variant("ts-nvae-pose", **changes["model"]), config, train_data, run, val_data,
                             progress=False)
        r, slope, axes = result["r"], result["slope"], result["xg_error_axes"]
        print(f"{name} data {seed} r: {r[0]:.4f} / {r[1]:.4f} / {r[2]:.4f} X / Y / yaw")
        trials = TrialConfig()
        near, share = latent_metrics.evaluate(train.load_model(run), val_data).r_near_insertion(
            trials.start_range, trials.start_yaw_range)
        print(f"{name} data {seed} r near the insertion pose ({share:.0%} of the frames): {near[0]:.4f} / "
              f"{near[1]:.4f} / {near[2]:.4f} X / Y / yaw")
        print(f"{name} data {seed} slope: {slope[0]:.3f} / {slope[1]:.3f} / {slope[2]:.3f} X / Y / yaw")
        print(f"{name} data {seed} xg_error: {result['xg_error_mm']:.3f} mm XY, "
              f"{axes[0]:.3f} / {axes[1]:.3f} mm X / Y, {axes[2]:.3f} deg yaw")
        print(f"{name} data {seed} train_seconds: {result['train_seconds']:.0f} s", flush=True)


if __name__ == "__main__":
    main()
