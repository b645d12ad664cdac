"""How many steps ts-nvae needs: its validation figures every ``--every`` steps of one training, and the
step (and the seconds) from which they meet the latent goals, r >= 0.999 and a slope within 2% on
both axes.

For each data seed k (training episodes of seed 2k, validation of seed 2k + 1, as ``study`` and
``record/ablation.py`` draw them) it trains ts-nvae with Table I's settings for ``--steps`` steps, in
chunks of ``--every`` (a resumed run trains as an uninterrupted one does), and after each chunk
prints the weight average's r and slope on the validation episodes, the training loss (the mean
logged over the last 100 steps) and the joint steps' seconds so far. The tactile phase is left out: the camera's
figures do not depend on it. Data and runs are kept in ``--out`` and picked up when run again.

    python bench/bench_convergence.py --data-seeds 0 1 2 --threads 1
"""

from __future__ import annotations

import argparse
from pathlib import Path

from tsnvae_lite import latent_metrics, models, paths, train
from tsnvae_lite.experiments.reproduce import ReproduceConfig, datasets

R_GOAL, SLOPE_GOAL = 0.999, 0.02  # the latent goals on every axis


def meets_goals(metrics: dict) -> bool:
    return all(r >= R_GOAL for r in metrics["r"]) and all(abs(s - 1) <= SLOPE_GOAL for s in metrics["slope"])


def converge(seed: int, out: Path, steps: int, every: int, threads: int, learning_rate: float) -> None:
    train_data, val_data = datasets(out / f"data-seed-{seed}", 30, 70, 2 * seed, progress=False)
    run = out / f"ts-nvae-data-seed-{seed}-steps-{steps}-lr-{learning_rate:g}"
    config = train.TrainConfig(steps=steps, threads=threads, tactile_phase_steps=0, learning_rate=learning_rate)
    rows = []
    while not rows or rows[-1]["step"] < steps:
        result = train.train(models.variant("ts-nvae"), config, train_data, run, progress=False,
                             max_steps_this_run=every)
        figures = latent_metrics.evaluate(train.load_model(run, device="cpu"), val_data).summary()
        logged = train.read_checkpoint(run)["history"][-10:]  # the loss of the last 100 steps, every 10th
        rows.append({"step": result["steps"], "seconds": result["train_seconds"], **figures,
                     "loss": sum(row[1] for row in logged) / len(logged)})
        row = rows[-1]
        print(f"data {seed} step {row['step']}: r {row['r'][0]:.4f} / {row['r'][1]:.4f}, slope {row['slope'][0]:.3f} / "
              f"{row['slope'][1]:.3f} X / Y, loss {row['loss']:.1f}, {row['seconds']:.0f} s", flush=True)
    first = next((row for row in rows if meets_goals(row)), None)
    held = next((row for k, row in enumerate(rows) if all(meets_goals(later) for later in rows[k:])), None)
    for name, row in (("first_meets_goals", first), ("meets_goals_from", held)):
        print(f"data {seed} {name}: " + ("never" if row is None else f"step {row['step']}, {row['seconds']:.0f} s"))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data-seeds", type=int, nargs="+", default=[0, 1, 2], help="data seeds k (0 is Table I's data)")
    p.add_argument("--steps", type=int, default=ReproduceConfig().world_model_steps, help="joint steps in all")
    p.add_argument("--every", type=int, default=100, help="steps between evaluations")
    p.add_argument("--learning-rate", type=float, default=train.TrainConfig.learning_rate, help="Adam's step size")
    p.add_argument("--threads", type=int, default=1, help="CPU threads for torch (0: the idle cores)")
    p.add_argument("--out", default=str(paths.ROOT / "runs" / "bench" / "convergence"),
                   help="where data and runs are kept")
    args = p.parse_args()
    for seed in args.data_seeds:
        converge(seed, Path(args.out), args.steps, args.every, args.threads, args.learning_rate)


if __name__ == "__main__":
    main()
