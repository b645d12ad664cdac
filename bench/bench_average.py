"""What the weight average (``train.WeightAverage``) changes: validation metrics of each trained
world model with the last step's weights and with the average, from one checkpoint, and for
ts-nvae (Table I's, and the study's other training seeds where there) Table I's 40 insertion
trials (seed 0) with each.

Prints ``name: value unit`` lines. Reads the checkpoints of a ``reproduce`` run:
``python bench/bench_average.py [RESULTS]`` (default: the kit's ``results/``; without one it says
so and measures nothing). Takes a few minutes on one thread.
"""

from __future__ import annotations

import sys
from pathlib import Path

import torch

from tsnvae_lite import data, insertion_trials, latent_metrics, methods, paths, train


def _report(name: str, model, validation: data.Dataset) -> None:
    _figures(name, latent_metrics.evaluate(model, validation).summary())
    if model.config.variant == "ts-nvae":
        trials = insertion_trials.run_trials(insertion_trials.WorldModelEstimator(model, None),
                                       insertion_trials.TrialConfig(trials=40, seed=0), progress=False)["summary"]
        print(f"{name} inserted: {trials['successes']}/{trials['trials']} trials")
        print(f"{name} error: {trials['error_mm_mean']:.2f} ± {trials['error_mm_std']:.2f} mm")


def _figures(name: str, summary: dict) -> None:
    print(f"{name} r: {summary['r'][0]:.4f} / {summary['r'][1]:.4f} X / Y")
    print(f"{name} slope: {summary['slope'][0]:.3f} / {summary['slope'][1]:.3f} X / Y")
    if summary["xg_error_mm"] is not None:
        x, y = summary["xg_vs_reading_rmse_mm"]
        print(f"{name} xg_error: {summary['xg_error_mm']:.2f} mm")
        print(f"{name} xg_vs_reading: {x:.2f} / {y:.2f} mm X / Y")


def main() -> None:
    results = Path(sys.argv[1]) if len(sys.argv) > 1 else paths.ROOT / "results"
    if not (results / "data" / "val.npz").is_file():
        print(f"average: no reproduce run in {results}; run `python -m tsnvae_lite reproduce --out {results}` first")
        return
    torch.set_num_threads(1)
    validation = data.load(results / "data" / "val.npz")
    runs = [results / "runs" / method for method in methods.WORLD_MODELS]
    for run in runs + sorted((results / "study" / "runs").glob("ts-nvae-seed-*")):
        if not (run / train.CHECKPOINT).exists():
            print(f"{run.name}: no checkpoint in {run}; run `python -m tsnvae_lite reproduce --out {results}` first")
            continue
        model = train.load_model(run, device="cpu")
        _report(f"{run.name} averaged", model, validation)
        model.load_state_dict(train.read_checkpoint(run / train.CHECKPOINT)["model"])
        _report(f"{run.name} last step", model, validation)


if __name__ == "__main__":
    main()
