"""The tactile phase alone (``train.tactile_phase``): q(z|I_z), p(I_z|z) and p(x_g|z) trained afresh
on a trained model's frozen camera, by the terms of eq:Lz and eq:additional_kl, for several seeds.

A joint training run takes 6 to 10 minutes and its figures hang on the seed; this takes about a
minute a seed on one thread, so a change to the tactile branch can be tried over several seeds
before a joint run. Training ends with this phase, so it measures the branch a trained model would
get from that camera, phase seed aside.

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

from tsnvae_lite import data, latent_metrics, paths, train


def _xg_vs_reading(model, dataset: data.Dataset) -> tuple[str, dict]:
    summary = latent_metrics.evaluate(model, dataset).summary()
    x, y = summary["xg_vs_reading_rmse_mm"]
    return f"{x:.3f} / {y:.3f} mm X / Y", summary


def run_seed(run: Path, train_data: data.Dataset, val_data: data.Dataset, steps: int, seed: int) -> None:
    model = train.load_model(run, device="cpu")
    summary = {}

    def report(step: int, trained) -> None:
        train_text, _ = _xg_vs_reading(trained, train_data)
        val_text, summary["val"] = _xg_vs_reading(trained, val_data)
        print(f"seed {seed} step {step} xg_vs_reading_train: {train_text}")
        print(f"seed {seed} step {step} xg_vs_reading_val: {val_text}")

    started = time.perf_counter()
    train.tactile_phase(model.config, model.state_dict(), train_data,
                        train.TrainConfig(seed=seed, tactile_phase_steps=steps), torch.device("cpu"), progress=False,
                        report=report, report_every=max(1, steps // 4))
    print(f"seed {seed} xg_error_val: {summary['val']['xg_error_mm']:.3f} mm")
    print(f"seed {seed} seconds: {time.perf_counter() - started:.0f} s")


def main() -> None:
    results = Path(sys.argv[1]) if len(sys.argv) > 1 else paths.ROOT / "results"
    steps = int(sys.argv[2]) if len(sys.argv) > 2 else 3500
    seeds = [int(s) for s in sys.argv[3:]] or [0, 1, 2]
    run = results / "runs" / "ts-nvae"
    if not (run / train.CHECKPOINT).is_file() or not (results / "data" / "val.npz").is_file():
        print(f"tactile_branch: no trained ts-nvae in {results}; "
              f"run `python -m tsnvae_lite reproduce --out {results}` first")
        return
    torch.set_num_threads(1)
    train_data, val_data = data.load(results / "data" / "train.npz"), data.load(results / "data" / "val.npz")
    for seed in seeds:
        run_seed(run, train_data, val_data, steps, seed)


if __name__ == "__main__":
    main()
