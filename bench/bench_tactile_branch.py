"""The tactile branch alone: q(z|I_z), p(I_z|z) and p(x_g|z) trained afresh on a trained model's
frozen camera, by the terms of eq:Lz and eq:additional_kl.

A joint training run takes 7 to 10 minutes and its figures hang on the seed; this takes about a
minute a seed on one thread, so a change to the tactile branch can be tried over several seeds
before a joint run. It measures the branch's ceiling with that camera, not what a joint run of
as many steps reaches (there the camera's readings, the branch's targets, still move).

Prints ``name: value unit`` lines: every quarter of the steps, E[p(x_g|z)] against the camera's
reading of the goal images (RMS, X / Y), on the training and the validation episodes, then the
validation insertion-position error. ``python bench/bench_tactile_branch.py [RESULTS] [STEPS]
[SEEDS...]`` (defaults: the kit's ``results/``, 3500 steps, seeds 0 1 2) reads
RESULTS/runs/ts-nvae and RESULTS/data; without them it says so and measures nothing.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import torch

from tsnvae_lite import data, metrics, train
from tsnvae_lite.models.tsnvae import TactileBranch

BATCH = 8  # episodes a step, as in training


def _xg_vs_reading(model, dataset: data.Dataset) -> tuple[str, dict]:
    summary = metrics.evaluate(model, dataset).summary()
    x, y = summary["xg_vs_reading_rmse_mm"]
    return f"{x:.3f} / {y:.3f} mm X / Y", summary


def run_seed(run: Path, train_data: data.Dataset, val_data: data.Dataset, steps: int, seed: int) -> None:
    model = train.load_model(run, device="cpu")
    model.requires_grad_(False)  # the camera (encoder, decoder, latent origin) stays as trained
    torch.manual_seed(seed)
    model.tactile_branch = TactileBranch(model.config)
    model.fit_normaliser(train_data.tactile)
    branch = model.tactile_branch
    camera = model.camera_tensor(train_data.camera[:, 0])  # I_g, the first frame of each episode
    tactile = model.tactile_tensor(train_data.tactile)
    with torch.no_grad():
        q_goal = model.camera_posterior_of(camera)  # q(x_g|I_g), fixed targets here
    optimiser = torch.optim.Adam(branch.parameters(), lr=3e-4)
    generator = torch.Generator().manual_seed(seed)
    started = time.perf_counter()
    for step in range(1, steps + 1):
        pick = torch.randint(len(camera), (BATCH,), generator=generator)
        terms = branch.terms(tactile[pick], camera[pick], (q_goal[0][pick], q_goal[1][pick]), model, generator)
        optimiser.zero_grad()
        sum(terms.values()).backward()
        optimiser.step()
        if step % max(1, steps // 4) == 0 or step == steps:
            train_text, _ = _xg_vs_reading(model, train_data)
            val_text, summary = _xg_vs_reading(model, val_data)
            print(f"seed {seed} step {step} xg_vs_reading_train: {train_text}")
            print(f"seed {seed} step {step} xg_vs_reading_val: {val_text}")
    print(f"seed {seed} xg_error_val: {summary['xg_error_mm']:.3f} mm")
    print(f"seed {seed} seconds: {time.perf_counter() - started:.0f} s")


def main() -> None:
    results = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parents[1] / "results"
    steps = int(sys.argv[2]) if len(sys.argv) > 2 else 3500
    seeds = [int(s) for s in sys.argv[3:]] or [0, 1, 2]
    run = results / "runs" / "ts-nvae"
    if not (run / train.CHECKPOINT).is_file() or not (results / "data" / "val.npz").is_file():
        print(f"tactile_branch: no trained ts-nvae in {results}; run `python -m tsnvae_lite reproduce --out {results}` first")
        return
    torch.set_num_threads(1)
    train_data, val_data = data.load(results / "data" / "train.npz"), data.load(results / "data" / "val.npz")
    for seed in seeds:
        run_seed(run, train_data, val_data, steps, seed)


if __name__ == "__main__":
    main()
