"""Where eq:additional_kl matters in this cell: ts-nvae against ts-nvae-noaddkl trained on fewer episodes.

For each number of training episodes N and each data seed it runs (or picks up) record/ablation.py's
measurement of ``model.additional_kl=False`` on lesson 05's budget, then reads from each run where its
latent puts the insertion frames (q(x_g|I_g) of the validation episodes' first frames) and the
predictions E[p(x_g|z)]. Prints every figure and writes them, with the command, to
docs/results/additional_kl.json, and the latent maps of data seed 0 (the paper's latent figure) to
docs/results/additional_kl.png; LECTURERS.md points lecturers to both.

    python record/additional_kl.py --episodes 5 10 30 --data-seeds 0 1 --threads 1

Thirty episodes is the paper's N and lesson 05's (whose own runs train on two threads, so they differ a little).
"""

from __future__ import annotations

import argparse
import importlib.util
import shlex
import sys
from pathlib import Path

import numpy as np

from tsnvae_lite import files, latent_metrics, paths, train
from tsnvae_lite.teaching import lessons

OUT = paths.REFERENCE_RESULTS / "additional_kl.json"
FIGURE = OUT.with_suffix(".png")
BUDGET = lessons.BUDGETS["05_ts_nvae"]


def _ablation():
    spec = importlib.util.spec_from_file_location("ablation", Path(__file__).with_name("ablation.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def placement(run: Path, val_data) -> dict:
    """Where the run's latent puts the insertion frames and its predictions of them, mm (mean and spread per axis)."""
    model = train.load_model(run)
    frames = model.encode(val_data.camera[:, 0]) * 1e3
    predicted = model.predict_insertion(val_data.tactile) * 1e3
    return {"insertion_frames_mean_mm": np.round(frames.mean(0), 3).tolist(),
            "insertion_frames_spread_mm": np.round(frames.std(0), 3).tolist(),
            "predictions_spread_mm": np.round(predicted.std(0), 3).tolist(),
            "true_spread_mm": np.round(val_data.eval_insertion_position.std(0) * 1e3, 3).tolist()}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, nargs="+", default=[5, 10, 30], help="training episodes N")
    p.add_argument("--data-seeds", type=int, nargs="+", default=[0, 1], help="data seeds k (0 is the lessons' data)")
    p.add_argument("--trials", type=int, default=20, help="insertion trials a run")
    p.add_argument("--threads", type=int, default=1, help="CPU threads for torch")
    p.add_argument("--out", default=str(paths.ROOT / "runs" / "record-addkl"), help="where data and runs are kept")
    args = p.parse_args()
    ablation = _ablation()
    changes = ablation.parse_changes(["model.additional_kl=False"])
    rows, maps = [], {}
    for episodes in args.episodes:
        for seed in args.data_seeds:
            settings = argparse.Namespace(train_episodes=episodes, steps=BUDGET.steps, threads=args.threads,
                                          tactile_phase_steps=BUDGET.tactile_phase_steps, trials=args.trials)
            _, val_data = ablation.datasets(Path(args.out), seed, {}, episodes)
            for variant, change in (("ts-nvae", {name: {} for name in ablation.CONFIGS}), ("ts-nvae-noaddkl", changes)):
                measured = ablation.measure(variant, Path(args.out), change, seed, settings)
                where = placement(Path(args.out) / "runs" / measured["run"], val_data)
                if seed == args.data_seeds[0]:
                    maps[f"{variant}, N = {episodes}"] = latent_metrics.evaluate(
                        train.load_model(Path(args.out) / "runs" / measured["run"]), val_data)
                print(f"{variant} n {episodes} data {seed} insertion frames at: {where['insertion_frames_mean_mm']} mm")
                m, t = measured["metrics"], measured["trials"]
                rows.append({"variant": variant, "episodes": episodes, "data_seed": seed, "r": m["r"],
                             "slope": m["slope"], "xg_error_mm": m["xg_error_mm"],
                             "xg_error_mm_max": m["xg_error_mm_max"], **where, "successes": t["successes"],
                             "trials": t["trials"], "error_mm_mean": t["error_mm_mean"],
                             "error_mm_std": t["error_mm_std"]})
    command = "python record/additional_kl.py " + shlex.join(sys.argv[1:])
    files.write_json(OUT, {"command": command.strip(), "steps": BUDGET.steps,
                           "tactile_phase_steps": BUDGET.tactile_phase_steps, "validation_episodes": 70, "rows": rows})
    files.savefig(latent_metrics.latent_figure(maps, f"TS-NVAE with and without eq:additional_kl, data seed "
                                                    f"{args.data_seeds[0]}"), FIGURE, dpi=70)
    print(f"wrote {OUT} and {FIGURE}")


if __name__ == "__main__":
    main()
