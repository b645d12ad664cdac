"""`python -m tsnvae_lite reproduce`: the paper's Table I from nothing, in one command.

Stages, each kept in the output folder so that a second run resumes where the first stopped:

    OUT/data/{train,val}.npz          the data protocol: 30 training episodes, 70 validation episodes
    OUT/runs/<method>/                 the six world models and the three CFIL baselines, trained
    OUT/trials/<method>.json           the insertion trials of each (40 for ts-nvae and the CFILs, 10 others)
    OUT/alpha_sweep.json, .png         beyond the paper: accuracy against time as the gain α changes
    OUT/table1.md, OUT/table1.json     the paper's numbers beside ours
    OUT/latent_maps.png, errors.png    the figures

Every number in the table is measured here; only the paper's column is copied, from its Table I.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from tsnvae_lite import files
from tsnvae_lite.evaluation import CFIL_METHODS, METHODS, WORLD_MODELS

# The paper's Table I: successes, trials and accuracy (mm, mean ± std; "≫50" where it failed).
PAPER = {"ts-nvae": (40, 40, "0.3 ± 0.1"), "nvae": (0, 10, "≫50"), "nvae-trainabc": (0, 10, "≫50"),
         "nvae-tactile": (0, 10, "≫50"), "ts-nvae-noaddkl": (0, 10, "≫50"), "ts-nvae-sigma1": (0, 10, "≫50"),
         "cfil-tactilecnn": (26, 40, "0.9 ± 0.5"), "cfil-template": (11, 40, "1.8 ± 1.2"), "cfil": (12, 40, "1.7 ± 0.9")}
MAIN_METHODS = ("ts-nvae",) + CFIL_METHODS  # evaluated with the paper's 40 trials; the rest with 10


@dataclass(frozen=True)
class ReproduceConfig:
    """The pipeline's sizes. Defaults: the paper's protocol on the kit's step budget."""

    train_episodes: int = 30  # N (paper)
    val_episodes: int = 70  # held-out episodes for the latent metrics (paper)
    world_model_steps: int = 2437  # kit: optimiser steps of each world model, the same for all six (paper: 200 000).
    #                                Steps, not minutes, so that the table does not hang on the machine's speed:
    #                                7 minutes had bought ts-nvae 3261, 2539 and 2437 steps in three sessions;
    #                                2437 is the last of those, Table I's ts-nvae of commit 771be77.
    tactile_phase_steps: int = 3500  # kit: the closing tactile phase of the four world models with a tactile branch
    #                                  (train.tactile_phase)
    world_model_minutes: float = 9.0  # kit: a cap on each, so the pipeline stays within 60 minutes on a 2-core CPU
    #                                   on a slow day too; a run it stops says how far it got (steps, metrics.json)
    cfil_steps: int = 2000  # Adam steps of the CFIL coarse network (cfil.CFILConfig)
    tactile_steps: int = 600  # of the CFIL tactile CNN
    trials_main: int = 40  # ts-nvae and the CFILs (paper)
    trials_other: int = 10  # the five other world models (paper)
    alphas: tuple[float, ...] = (0.25, 0.5, 1.0, 2.0, 4.0)  # α, 1/s, for the sweep (paper: 1)
    alpha_trials: int = 10
    seed: int = 0  # seeds the training data (validation uses seed + 1), the weights and the trials


def fast_config() -> ReproduceConfig:
    """A few minutes end to end, for CI: every stage runs, on tiny sizes (the figures mean little)."""
    return ReproduceConfig(train_episodes=4, val_episodes=3, world_model_minutes=0.0, world_model_steps=20,
                           tactile_phase_steps=20,
                           cfil_steps=20, tactile_steps=10, trials_main=2, trials_other=1, alphas=(1.0, 4.0),
                           alpha_trials=1)


def saved_config(out: Path) -> ReproduceConfig:
    """The ReproduceConfig that made ``out`` (from OUT/reproduce.json)."""
    path = Path(out) / "reproduce.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no finished reproduce run there; run `python -m tsnvae_lite reproduce "
                                f"--out {out}` first.")
    values = json.loads(path.read_text())["config"]
    return ReproduceConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})


def say(message: str, progress: bool) -> None:
    if progress:
        print(message, flush=True)


def datasets(out: Path, config: ReproduceConfig, progress: bool):
    """OUT/data/train.npz and val.npz, collected unless a file of the same protocol is there."""
    from tsnvae_lite import data
    from tsnvae_lite.sim import CellConfig

    loaded = []
    for name, episodes, seed in (("train", config.train_episodes, config.seed),
                                 ("val", config.val_episodes, config.seed + 1)):
        path = out / "data" / f"{name}.npz"
        cell_config = CellConfig(episodes=episodes, seed=seed)
        existing = data.load(path) if path.exists() else None
        if existing is not None and data.same_protocol(existing, cell_config):
            say(f"[data] {path}: already collected", progress)
            loaded.append(existing)
            continue
        say(f"[data] collecting {episodes} episodes (seed {seed}) into {path}", progress)
        dataset = data.collect(cell_config, progress=progress)
        data.save(dataset, path)
        loaded.append(dataset)
    return tuple(loaded)


def train_all(out: Path, config: ReproduceConfig, train_data, val_data, threads: int, progress: bool) -> dict:
    """Train (or resume) every method; returns each method's training metrics."""
    from tsnvae_lite import models, train
    from tsnvae_lite.baselines import cfil

    results = {}
    for method in WORLD_MODELS:
        say(f"[train] {method}: {config.world_model_steps} steps, at most {config.world_model_minutes:g} min", progress)
        train_config = train.TrainConfig(steps=config.world_model_steps, time_budget_s=60 * config.world_model_minutes,
                                         tactile_phase_steps=config.tactile_phase_steps, seed=config.seed,
                                         threads=threads)
        results[method] = train.train(models.variant(method), train_config, train_data, out / "runs" / method,
                                      val_data, progress=progress)
    train.use_cpu(threads)
    cfil_config = cfil.CFILConfig(coarse_steps=config.cfil_steps, tactile_steps=config.tactile_steps)
    for method in CFIL_METHODS:
        folder = out / "runs" / method
        if (folder / cfil.METRICS).exists():
            say(f"[train] {method}: already trained", progress)
            results[method] = json.loads((folder / cfil.METRICS).read_text())
            continue
        say(f"[train] {method}", progress)
        results[method] = cfil.train(method, train_data, folder, seconds=3600.0, seed=config.seed, progress=progress,
                                     validation=val_data, config=cfil_config)
    return results


def cached_trials(method: str, run: Path, path: Path, trials: int, seed: int, goal_data: Path, cell,
                  progress: bool) -> dict:
    """The insertion trials of the model in ``run``, kept in ``path`` (run unless that holds as many)."""
    from tsnvae_lite import evaluation

    if path.exists():
        report = json.loads(path.read_text())
        if report["summary"]["trials"] == trials:
            say(f"[trials] {path.stem}: already run", progress)
            return report
    estimator = evaluation.load_method(method, run, goal_data)
    report = evaluation.run_trials(estimator, evaluation.TrialConfig(trials=trials, seed=seed), cell,
                                   progress=progress)
    report["method"] = method
    evaluation.write(report, path)
    return report


def trials_of(method: str, out: Path, config: ReproduceConfig, cell, progress: bool) -> dict:
    """OUT/trials/METHOD.json: the method's insertion trials (run unless they are there)."""
    trials = config.trials_main if method in MAIN_METHODS else config.trials_other
    return cached_trials(method, out / "runs" / method, out / "trials" / f"{method}.json", trials, config.seed,
                         out / "data" / "train.npz", cell, progress)


def alpha_sweep(out: Path, config: ReproduceConfig, cell, progress: bool) -> list[dict]:
    """Beyond the paper: ts-nvae's error and time to converge for each α (same grasps and starts for every α)."""
    from tsnvae_lite import evaluation
    from tsnvae_lite.control import ControlConfig

    estimator = evaluation.load_method("ts-nvae", out / "runs" / "ts-nvae")
    rows = []
    for alpha in config.alphas:
        trial_config = evaluation.TrialConfig(trials=config.alpha_trials, seed=config.seed + 100,
                                              control=ControlConfig(alpha=alpha))
        summary = evaluation.run_trials(estimator, trial_config, cell, progress=progress)["summary"]
        rows.append({"alpha": alpha, **summary})
        say(f"[alpha] α = {alpha:g}/s: {summary['successes']}/{summary['trials']} inserted, "
             f"{summary['error_mm_mean']:.3f} mm, " + ("none converged" if summary["seconds_mean"] is None else
                                                         f"{summary['seconds_mean']:.2f} s to converge"), progress)
    files.write_json(out / "alpha_sweep.json", rows)
    return rows


def table_markdown(summaries: dict[str, dict], seconds: float, runs: int = 1) -> str:
    """Table I with the paper's column beside ours."""
    lines = ["| Method | paper: success | paper: accuracy [mm] | kit: success | kit: accuracy [mm] | kit: converged, time [s] |",
             "|---|---|---|---|---|---|"]
    for method in METHODS:
        wins, n, accuracy = PAPER[method]
        s = summaries[method]
        converged = f"{s['converged']}/{s['trials']}" + ("" if s["seconds_mean"] is None else f", {s['seconds_mean']:.2f}")
        lines.append(f"| `{method}` | {100 * wins / n:.0f}% ({wins}/{n}) | {accuracy} | "
                     f"{100 * s['successes'] / s['trials']:.0f}% ({s['successes']}/{s['trials']}) | "
                     f"{s['error_mm_mean']:.2f} ± {s['error_mm_std']:.2f} | {converged} |")
    lines += ["", f"Accuracy: the positioning error (plug axis to socket axis when the controller stops), mean ± std "
                  f"over the trials. Success: contact physics of the descent. The whole pipeline took {seconds / 60:.1f} min"
                  + ("." if runs == 1 else f", summed over the {runs} runs that built and resumed it.")]
    return "\n".join(lines) + "\n"


def figures(out: Path, reports: dict[str, dict], val_data, sweep: list[dict]) -> None:
    """OUT/latent_maps.png (the world models' latent maps), OUT/errors.png and OUT/alpha_sweep.png."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tsnvae_lite import metrics, train

    evaluations = {m: metrics.evaluate(train.load_model(out / "runs" / m), val_data) for m in WORLD_MODELS}
    fig = metrics.latent_figure(evaluations, "Latent maps on the validation episodes")
    fig.savefig(out / "latent_maps.png", dpi=100)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(8, 3.6))
    for i, method in enumerate(METHODS):
        errors = np.array([t["error_mm"] for t in reports[method]["trials"]])
        wins = np.array([t["success"] for t in reports[method]["trials"]])
        jitter = np.random.default_rng(i).uniform(-0.2, 0.2, len(errors))  # spread the dots; no effect on figures
        ax.scatter(i + jitter[wins], errors[wins], s=10, c="tab:green", label="inserted" if i == 0 else None)
        ax.scatter(i + jitter[~wins], errors[~wins], s=10, c="tab:red", label="failed" if i == 0 else None)
    ax.set_yscale("log")
    ax.set_xticks(range(len(METHODS)), METHODS, rotation=30, ha="right")
    ax.set_ylabel("positioning error [mm]")
    ax.legend(loc="upper left")
    fig.tight_layout()
    fig.savefig(out / "errors.png", dpi=100)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(4.5, 3.2))
    converged = [r for r in sweep if r["seconds_mean"] is not None]
    ax.plot([r["seconds_mean"] for r in converged], [r["error_mm_mean"] for r in converged], "o-")
    for r in converged:
        ax.annotate(f"α={r['alpha']:g}", (r["seconds_mean"], r["error_mm_mean"]), fontsize=8)
    ax.set_xlabel("time to converge [s]")
    ax.set_ylabel("positioning error [mm]")
    ax.set_title("ts-nvae: accuracy against time as α changes", fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "alpha_sweep.png", dpi=100)
    plt.close(fig)


def run(out: Path, config: ReproduceConfig = ReproduceConfig(), threads: int = 0, progress: bool = True) -> str:
    """The whole pipeline into ``out``; returns Table I as markdown (also in OUT/table1.md)."""
    from tsnvae_lite.sim import Cell

    started = time.perf_counter()
    out = Path(out)
    train_data, val_data = datasets(out, config, progress)
    training = train_all(out, config, train_data, val_data, threads, progress)
    cell = Cell()
    reports = {method: trials_of(method, out, config, cell, progress) for method in METHODS}
    sweep = alpha_sweep(out, config, cell, progress)
    figures(out, reports, val_data, sweep)
    this_run = time.perf_counter() - started
    runs, seconds = 1, this_run
    if (out / "reproduce.json").is_file():  # a resumed pipeline: its time is the sum of its runs
        before = json.loads((out / "reproduce.json").read_text())
        if before["config"] == json.loads(json.dumps(asdict(config))):
            runs, seconds = before.get("runs", 1) + 1, before["seconds"] + this_run
    summaries = {method: reports[method]["summary"] for method in METHODS}
    files.write_json(out / "table1.json", summaries)
    table = table_markdown(summaries, seconds, runs)
    files.write_text(out / "table1.md", table)
    files.write_json(out / "reproduce.json", {"config": asdict(config), "seconds": round(seconds, 1), "runs": runs,
                                              "last_run_seconds": round(this_run, 1), "training": training})
    return table

