"""`python -m tsnvae_lite study`: four questions beyond the paper, asked of a `reproduce` folder.

- **Sample efficiency.** How does ts-nvae's insertion error grow as the training data shrinks from
  the paper's 30 episodes to 20, 10 and 5 (the first N episodes of the same file)?
- **Seeds.** How much do the 40-trial rows (ts-nvae and the three CFILs) move over training seeds 0, 1, 2?
- **Data seeds.** Does ts-nvae's row hold on new data? Data seed k: training and validation episodes of
  seeds s + 2k and s + 2k + 1, trials of seed s + k (s: Table I's seed; k = 0 is Table I's data).
- **Error sources.** How much of each 40-trial row's error follows the grasp offset, per axis
  (:func:`tsnvae_lite.insertion_trials.error_against_grasp` on Table I's trials)?

Everything lands in OUT/study/ (its data, runs, trials, JSON, figure, study.md) and a second run resumes.
Seed 0 on all episodes *is* Table I's run and is reused; every other world model trains exactly the steps
Table I's ts-nvae took, so a busy machine cannot change a result."""

from __future__ import annotations

import datetime
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from tsnvae_lite import files, insertion_trials
from tsnvae_lite.experiments.common import cached_trials, say, timing, took, train_method
from tsnvae_lite.experiments.reproduce import ReproduceConfig, machine, saved_config
from tsnvae_lite.experiments.reproduce import datasets as collected
from tsnvae_lite.methods import CFIL_METHODS, MAIN_METHODS


@dataclass(frozen=True)
class StudyConfig:
    """What the study varies. Defaults: the issue's sweep; seed 0 and N = 30 are Table I's run."""

    episode_counts: tuple[int, ...] = (5, 10, 20, 30)  # N, training episodes (paper: 30)
    seeds: tuple[int, ...] = (0, 1, 2)  # training seeds of the 40-trial rows
    data_seeds: tuple[int, ...] = (0, 1, 2)  # k: ts-nvae on new episodes and trials (0: Table I's data)
    trials: int = 40  # insertion trials a model (paper: 40 for its main rows)

    def __post_init__(self) -> None:
        if not self.episode_counts or min(self.episode_counts) < 1:
            raise ValueError(f"episode_counts={self.episode_counts!r}: give one or more counts of at least 1.")
        if not self.seeds or self.trials < 1:
            raise ValueError(f"seeds={self.seeds!r}, trials={self.trials!r}: give one or more seeds and trials >= 1.")
        if not self.data_seeds or min(self.data_seeds) < 0:
            raise ValueError(f"data_seeds={self.data_seeds!r}: give one or more data seeds of at least 0.")

    @classmethod
    def fast(cls) -> "StudyConfig":
        """For CI, on a `reproduce --fast` folder (4 training episodes): every stage, tiny sizes."""
        return cls(episode_counts=(2, 4), seeds=(0, 1), data_seeds=(0, 1), trials=2)


def table_steps(out: Path) -> int:
    """The optimiser steps Table I's ts-nvae took (OUT/runs/ts-nvae/metrics.json)."""
    path = out / "runs" / "ts-nvae" / "metrics.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no Table I run of ts-nvae there; run `python -m tsnvae_lite reproduce "
                                f"--out {out}` first (the study compares against it).")
    return int(files.read_json(path, f"run `python -m tsnvae_lite reproduce --out {out}` again")["steps"])


def run_folder(out: Path, method: str, episodes: int, seed: int, config: ReproduceConfig, data_seed: int = 0) -> Path:
    """Table I's own run for its settings (all episodes, its seed, its data), else the study's folder."""
    if data_seed:
        return out / "study" / "runs" / f"{method}-data-seed-{data_seed}"
    if episodes == config.train_episodes and seed == config.seed:
        return out / "runs" / method
    tag = f"seed-{seed}" if episodes == config.train_episodes else f"episodes-{episodes}-seed-{seed}"
    return out / "study" / "runs" / f"{method}-{tag}"


def data_folder(out: Path, data_seed: int) -> Path:
    """Where data seed k's training and validation files are: Table I's for k = 0."""
    return out / "data" if data_seed == 0 else out / "study" / "data" / f"data-seed-{data_seed}"


def measure(out: Path, method: str, episodes: int, seed: int, steps: int, datasets, config: ReproduceConfig,
            study: StudyConfig, cell, threads: int, progress: bool, data_seed: int = 0) -> dict:
    """One (method, N, seed, data seed) cell of the study: its training metrics and its trials' summary."""
    train_data, val_data = datasets
    folder = run_folder(out, method, episodes, seed, config, data_seed)
    if folder == out / "runs" / method:  # Table I's run, trained by reproduce
        metrics = files.read_json(folder / "metrics.json", f"run `python -m tsnvae_lite reproduce --out {out}` again")
    else:
        metrics = train_method(method, folder, train_data.head(episodes), val_data, seed, steps,
                               config.tactile_phase_steps, config.cfil_steps, config.tactile_steps, threads, progress,
                               tag="study")
    if method not in CFIL_METHODS:  # measured again, so that runs made before a new metric have it too
        from tsnvae_lite import latent_metrics
        from tsnvae_lite.train import load_model

        metrics = {**metrics, **latent_metrics.evaluate(load_model(folder), val_data).summary()}
    table_trials = config.trials_main if method in MAIN_METHODS else config.trials_other
    if folder == out / "runs" / method and study.trials == table_trials:
        trials_path = out / "trials" / f"{method}.json"  # Table I's own trials: the same model, grasps and starts
    else:
        trials_path = out / "study" / "trials" / f"{folder.name}.json"
    report = cached_trials(method, folder, trials_path, study.trials, config.seed + data_seed,
                           data_folder(out, data_seed) / "train.npz", cell, progress)
    keep = ("steps", "r", "slope", "xg_error_mm", "goal_reading_rmse_mm", "xg_vs_reading_rmse_mm", "coarse_rmse_mm",
            "goal_rmse_mm")
    return {"method": method, "episodes": episodes, "seed": seed, "data_seed": data_seed, "run": str(folder),
            **{k: metrics[k] for k in keep if k in metrics}, **report["summary"]}


def over_data_seeds(out: Path, steps: int, config: ReproduceConfig, study: StudyConfig, cell, threads: int,
                    progress: bool) -> dict:
    """ts-nvae on each data seed (new episodes, new trials; Table I's training seed): each row, and the
    mean and std over the data seeds of r, slope and x_g per axis and of the trials' figures."""
    rows = []
    for k in study.data_seeds:
        data = collected(data_folder(out, k), config.train_episodes, config.val_episodes, config.seed + 2 * k, progress)
        rows.append(measure(out, "ts-nvae", config.train_episodes, config.seed, steps, data, config, study, cell,
                            threads, progress, data_seed=k))
    spread = {}
    for name in ("r", "slope", "xg_error_mm", "successes", "error_mm_mean"):
        values = np.array([row[name] for row in rows], float)
        spread[name] = {"mean": values.mean(0).tolist(), "std": values.std(0).tolist()}
    return {"data_seeds": list(study.data_seeds), "trials": study.trials, "spread": spread, "runs": rows}


def over_seeds(rows: list[dict]) -> dict:
    """Mean and std over the seeds (population std, as Table I's ± is) of successes and of the mean error."""
    successes = np.array([r["successes"] for r in rows], float)
    errors = np.array([r["error_mm_mean"] for r in rows])
    return {"seeds": [r["seed"] for r in rows], "trials": rows[0]["trials"],
            "successes_mean": float(successes.mean()), "successes_std": float(successes.std()),
            "error_mm_mean": float(errors.mean()), "error_mm_std": float(errors.std()), "runs": rows}


def markdown_section(title: str, note: str, columns: list[str], rows: list[list[str]]) -> list[str]:
    """One titled markdown table, its cells already formatted."""
    lines = [f"## {title}", ""] + ([note, ""] if note else [])
    lines += ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    return lines + ["| " + " | ".join(row) + " |" for row in rows] + [""]


def tables(efficiency: list[dict], seeds: dict[str, dict], data_seeds: dict, sources: dict[str, dict]) -> str:
    """study.md's tables: sample efficiency, the training seeds, the data seeds and where the errors come from."""
    pair = lambda values: " / ".join(f"{v:.2f}" for v in values)
    spread = lambda mean, std, digits=2: f"{mean:.{digits}f} ± {std:.{digits}f}"
    lines = markdown_section(
        "ts-nvae against the number of training episodes (seed 0)",
        "Validation figures (latent_metrics.py): x_g error |E[p(x_g|z)] − x_g|; camera at the goal, the reading of I_g "
        "against the true TCP; x_g against the reading, where control stops short (RMS, X / Y).",
        ["episodes", "steps", "r (X, Y)", "x_g error [mm]", "camera at the goal [mm]", "x_g against the reading [mm]",
         "inserted", "error [mm]"],
        [[str(row["episodes"]), str(row["steps"]), ", ".join(f"{v:.4f}" for v in row["r"]), f"{row['xg_error_mm']:.2f}",
          pair(row["goal_reading_rmse_mm"]), pair(row["xg_vs_reading_rmse_mm"]), f"{row['successes']}/{row['trials']}",
          spread(row["error_mm_mean"], row["error_mm_std"])] for row in efficiency])
    lines += markdown_section(
        "The 40-trial rows over training seeds", "",
        ["method", "seeds", "inserted, each seed", "inserted, mean ± std", "error [mm], each seed",
         "error [mm], mean ± std over seeds"],
        [[f"`{method}`", ", ".join(map(str, s["seeds"])),
          ", ".join(f"{r['successes']}/{r['trials']}" for r in s["runs"]),
          spread(s["successes_mean"], s["successes_std"], 1),
          ", ".join(f"{r['error_mm_mean']:.2f}" for r in s["runs"]),
          spread(s["error_mm_mean"], s["error_mm_std"])] for method, s in seeds.items()])
    spread_of = data_seeds["spread"]
    overall = lambda name, digits: spread(spread_of[name]["mean"], spread_of[name]["std"], digits)
    per_axis = lambda name, digits: " / ".join(f"{m:.{digits}f} ± {d:.{digits}f}" for m, d in
                                               zip(spread_of[name]["mean"], spread_of[name]["std"], strict=True))
    lines += markdown_section(
        "ts-nvae over data seeds (new training and validation episodes, new trials)",
        "Data seed k: training episodes seed s + 2k, validation s + 2k + 1, trials s + k (s: Table I's seed; k = 0 is "
        "Table I's data); Table I's training seed and steps. The last row: mean ± std over the data seeds.",
        ["data seed", "r (X / Y)", "slope (X / Y)", "x_g error [mm]", "inserted", "error [mm]"],
        [[str(row["data_seed"]), " / ".join(f"{v:.4f}" for v in row["r"]), " / ".join(f"{v:.3f}" for v in row["slope"]),
          f"{row['xg_error_mm']:.3f}", f"{row['successes']}/{row['trials']}",
          spread(row["error_mm_mean"], row["error_mm_std"])] for row in data_seeds["runs"]]
        + [["all", per_axis("r", 4), per_axis("slope", 3), overall("xg_error_mm", 3), overall("successes", 1),
            overall("error_mm_mean", 2)]])
    lines += markdown_section(
        "Where the errors come from: error = a·(grasp X) + b·(grasp Y) + c (seed 0's trials, mm/mm)",
        "On an axis's own grasp term (a for X, b for Y), 0 is a fully compensated grasp and 1 a grasp the method "
        "is blind to.",
        ["method", "X: a, b", "X: bias c [mm]", "X: residual [mm]", "Y: a, b", "Y: bias c [mm]", "Y: residual [mm]"],
        [[f"`{method}`"] + [cell for axis in (fit["X"], fit["Y"]) for cell in (
            f"{axis['per_mm_grasp_x']:.2f}, {axis['per_mm_grasp_y']:.2f}", f"{axis['bias_mm']:.2f}",
            f"{axis['residual_mm']:.2f}")] for method, fit in sources.items()])
    return "\n".join(lines)


def efficiency_figure(efficiency: list[dict], path: Path) -> None:
    """OUT/study/sample_efficiency.png: error (mean ± std over trials) and successes against N."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = [row["episodes"] for row in efficiency]
    fig, (left, right) = plt.subplots(1, 2, figsize=(8, 3.2))
    left.errorbar(n, [row["error_mm_mean"] for row in efficiency], [row["error_mm_std"] for row in efficiency],
                  marker="o", capsize=3)
    left.set_xlabel("training episodes N")
    left.set_ylabel("positioning error [mm]")
    right.plot(n, [100 * row["successes"] / row["trials"] for row in efficiency], "o-")
    right.set_xlabel("training episodes N")
    right.set_ylabel("inserted [%]")
    right.set_ylim(-5, 105)
    fig.suptitle("ts-nvae: sample efficiency", fontsize=10)
    fig.tight_layout()
    files.savefig(fig, path, dpi=100)
    plt.close(fig)


def run(out: Path, config: StudyConfig = StudyConfig(), threads: int = 0, progress: bool = True) -> str:
    """The study on the `reproduce` folder ``out``; returns study.md's text. The caller holds ``out``
    (``files.one_at_a_time``), so its time is its own, from here to the end."""
    from tsnvae_lite import data
    from tsnvae_lite.sim import Cell

    started = time.perf_counter()
    out = Path(out)
    table = saved_config(out)  # how Table I's runs were made
    steps = table_steps(out)
    if max(config.episode_counts) > table.train_episodes:
        raise ValueError(f"episode_counts={config.episode_counts!r}: {out / 'data' / 'train.npz'} holds only "
                         f"{table.train_episodes} training episodes.")
    datasets = data.load(out / "data" / "train.npz"), data.load(out / "data" / "val.npz")
    say(f"[study] every new world model trains for {steps} steps, as Table I's ts-nvae did", progress)
    shared = dict(datasets=datasets, config=table, study=config, cell=Cell(), threads=threads, progress=progress)
    efficiency = [measure(out, "ts-nvae", n, table.seed, steps, **shared) for n in sorted(config.episode_counts)]
    seeds = {method: over_seeds([measure(out, method, table.train_episodes, seed, steps, **shared)
                                 for seed in config.seeds]) for method in MAIN_METHODS}
    by_data_seed = over_data_seeds(out, steps, table, config, shared["cell"], threads, progress)
    sources = {}
    if table.trials_main >= 4:  # the fit needs 4 trials
        sources = {method: insertion_trials.error_against_grasp(
                       json.loads((out / "trials" / f"{method}.json").read_text())["trials"])
                   for method in MAIN_METHODS}
    folder = out / "study"
    files.write_json(folder / "sample_efficiency.json", efficiency)
    files.write_json(folder / "seeds.json", seeds)
    files.write_json(folder / "data_seeds.json", by_data_seed)
    files.write_json(folder / "error_sources.json", sources)
    efficiency_figure(efficiency, folder / "sample_efficiency.png")
    times = timing(folder / "study.json", asdict(config), time.perf_counter() - started)
    files.write_json(folder / "study.json", {"config": asdict(config), **times, "threads": threads})
    text = (f"# The study, beyond the paper\n\nMade by `python -m tsnvae_lite study --out {out.name}"
            f"{f' --threads {threads}' if threads else ''}` on the finished `{out.name}/` folder of Table I, on "
            f"{machine()}, {datetime.date.today().isoformat()}. {took('study', times)} Every new world "
            f"model trains the {steps} steps that Table I's ts-nvae took, with the same tactile phase.\n\n"
            + tables(efficiency, seeds, by_data_seed, sources))
    files.write_text(folder / "study.md", text)
    return text
