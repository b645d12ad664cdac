"""`python -m tsnvae_lite reproduce`: the paper's Table I from nothing, in one command.

Stages, each kept in the output folder so that a second run resumes where the first stopped:

    OUT/data/{train,val}.npz          the data protocol: 30 training episodes, 70 validation episodes
    OUT/runs/<method>/                 the six world models and the three CFIL baselines, trained
    OUT/trials/<method>.json           the insertion trials of each (40 for ts-nvae and the CFILs, 10 others)
    OUT/alpha_sweep.json, .png         beyond the paper: accuracy against time as the gain α changes
    OUT/table1.md, OUT/table1.json     the paper's numbers beside ours
    OUT/latent_maps.png, errors.png    the figures

Every number in the table is measured here; only the paper's column is copied, from its Table I
(:mod:`tsnvae_lite.methods`). The committed reference table, docs/results/table1.md, is this
command's output (``python -m tsnvae_lite reference results`` copies it there).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from tsnvae_lite import files, methods, settings
from tsnvae_lite.experiments.common import cached_trials, say, timing, took, train_method
from tsnvae_lite.methods import MAIN_METHODS, NAMES, WORLD_MODELS


@dataclass(frozen=True)
class ReproduceConfig:
    """The pipeline's sizes. Defaults: the paper's protocol on the kit's step budget."""

    train_episodes: int = 30  # N (paper)
    val_episodes: int = 70  # held-out episodes for the latent metrics (paper)
    world_model_steps: int = 1000  # kit: optimiser steps of each world model, the same for all six (paper: 200 000);
    #                                steps, not minutes, so the table does not hang on the machine's speed
    #                                (docs/experiments.md#step-budget, #learning-rate)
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

    @classmethod
    def fast(cls) -> "ReproduceConfig":
        """A few minutes end to end, for CI: every stage runs, on tiny sizes (the figures mean little)."""
        return cls(train_episodes=4, val_episodes=3, world_model_minutes=0.0, world_model_steps=20,
                   tactile_phase_steps=20, cfil_steps=20, tactile_steps=10, trials_main=2, trials_other=1,
                   alphas=(1.0, 4.0), alpha_trials=1)


def saved_config(out: Path) -> ReproduceConfig:
    """The ReproduceConfig that made ``out`` (from OUT/reproduce.json)."""
    path = Path(out) / "reproduce.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no finished reproduce run there; run `python -m tsnvae_lite reproduce "
                                f"--out {out}` first.")
    record = files.read_json(path, f"run `python -m tsnvae_lite reproduce --out {out}` again to remake it")
    return settings.from_dict(ReproduceConfig, record.get("config") if isinstance(record, dict) else record,
                              f"{path}: config")


def datasets(folder: Path, train_episodes: int, val_episodes: int, seed: int, progress: bool,
             cell_settings: dict | None = None):
    """FOLDER/train.npz (seed ``seed``) and val.npz (seed + 1), collected unless a file of the same protocol is there.

    ``cell_settings``: CellConfig fields that differ from the paper's (e.g. ``sim.config.FULL_POSE``)."""
    from tsnvae_lite import data
    from tsnvae_lite.sim import CellConfig

    loaded = []
    for name, episodes, data_seed in (("train", train_episodes, seed), ("val", val_episodes, seed + 1)):
        path = folder / f"{name}.npz"
        cell_config = CellConfig(episodes=episodes, seed=data_seed, **(cell_settings or {}))
        existing = data.load(path) if path.exists() else None
        if existing is not None and data.same_protocol(existing, cell_config):
            say(f"[data] {path}: already collected", progress)
            loaded.append(existing)
            continue
        say(f"[data] collecting {episodes} episodes (seed {data_seed}) into {path}", progress)
        dataset = data.collect(cell_config, progress=progress)
        data.save(dataset, path)
        loaded.append(dataset)
    return tuple(loaded)


def train_all(out: Path, config: ReproduceConfig, train_data, val_data, threads: int, progress: bool) -> dict:
    """Train (or resume) every method; returns each method's training metrics."""
    return {method: train_method(method, out / "runs" / method, train_data, val_data, config.seed,
                                 config.world_model_steps, config.tactile_phase_steps, config.cfil_steps,
                                 config.tactile_steps, threads, progress, minutes=config.world_model_minutes)
            for method in NAMES}


def trials_of(method: str, out: Path, config: ReproduceConfig, cell, progress: bool) -> dict:
    """OUT/trials/METHOD.json: the method's insertion trials (run unless they are there)."""
    trials = config.trials_main if method in MAIN_METHODS else config.trials_other
    return cached_trials(method, out / "runs" / method, out / "trials" / f"{method}.json", trials, config.seed,
                         out / "data" / "train.npz", cell, progress)


def alpha_sweep(out: Path, config: ReproduceConfig, cell, progress: bool) -> list[dict]:
    """Beyond the paper: ts-nvae's error and time to converge for each α (same grasps and starts for every α)."""
    from tsnvae_lite import insertion_trials
    from tsnvae_lite.control import ControlConfig

    estimator = methods.load("ts-nvae", out / "runs" / "ts-nvae")
    rows = []
    for alpha in config.alphas:
        trial_config = insertion_trials.TrialConfig(trials=config.alpha_trials, seed=config.seed + 100,
                                              control=ControlConfig(alpha=alpha))
        summary = insertion_trials.run_trials(estimator, trial_config, cell, progress=progress)["summary"]
        rows.append({"alpha": alpha, **summary})
        say(f"[alpha] α = {alpha:g}/s: {summary['successes']}/{summary['trials']} inserted, "
             f"{summary['error_mm_mean']:.3f} mm, " + ("none converged" if summary["seconds_mean"] is None else
                                                         f"{summary['seconds_mean']:.2f} s to converge"), progress)
    files.write_json(out / "alpha_sweep.json", rows)
    return rows


def table_markdown(summaries: dict[str, dict], times: dict) -> str:
    """Table I with the paper's column beside ours; ``times``: the pipeline's (common.timing)."""
    lines = ["| Method | paper: success | paper: accuracy [mm] | kit: success | kit: accuracy [mm] "
             "| kit: converged, time [s] |",
             "|---|---|---|---|---|---|"]
    for method in methods.METHODS:
        wins, n, accuracy = method.paper_successes, method.paper_trials, method.paper_accuracy_mm
        s = summaries[method.name]
        converged = f"{s['converged']}/{s['trials']}" + ("" if s["seconds_mean"] is None
                                                         else f", {s['seconds_mean']:.2f}")
        lines.append(f"| `{method.name}` | {100 * wins / n:.0f}% ({wins}/{n}) | {accuracy} | "
                     f"{100 * s['successes'] / s['trials']:.0f}% ({s['successes']}/{s['trials']}) | "
                     f"{s['error_mm_mean']:.2f} ± {s['error_mm_std']:.2f} | {converged} |")
    lines += ["", f"Accuracy: the positioning error (plug axis to socket axis when the controller stops), mean ± std "
                  f"over the trials. Success: contact physics of the descent. {took('pipeline', times)}"]
    return "\n".join(lines) + "\n"


def figures(out: Path, reports: dict[str, dict], val_data, sweep: list[dict]) -> None:
    """OUT/latent_maps.png (the world models' latent maps), OUT/errors.png and OUT/alpha_sweep.png."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tsnvae_lite import latent_metrics, train

    evaluations = {m: latent_metrics.evaluate(train.load_model(out / "runs" / m), val_data) for m in WORLD_MODELS}
    fig = latent_metrics.latent_figure(evaluations, "Latent maps on the validation episodes")
    files.savefig(fig, out / "latent_maps.png", dpi=100)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(8, 3.6))
    for i, method in enumerate(NAMES):
        errors = np.array([t["error_mm"] for t in reports[method]["trials"]])
        wins = np.array([t["success"] for t in reports[method]["trials"]])
        jitter = np.random.default_rng(i).uniform(-0.2, 0.2, len(errors))  # spread the dots; no effect on figures
        ax.scatter(i + jitter[wins], errors[wins], s=10, c="tab:green", label="inserted" if i == 0 else None)
        ax.scatter(i + jitter[~wins], errors[~wins], s=10, c="tab:red", label="failed" if i == 0 else None)
    ax.set_yscale("log")
    ax.set_xticks(range(len(NAMES)), NAMES, rotation=30, ha="right")
    ax.set_ylabel("positioning error [mm]")
    ax.legend(loc="upper left")
    fig.tight_layout()
    files.savefig(fig, out / "errors.png", dpi=100)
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
    files.savefig(fig, out / "alpha_sweep.png", dpi=100)
    plt.close(fig)


def run(out: Path, config: ReproduceConfig = ReproduceConfig(), threads: int = 0, progress: bool = True) -> str:
    """The whole pipeline into ``out``; returns Table I as markdown (also in OUT/table1.md). The caller holds
    ``out`` (``files.one_at_a_time``), so its time is its own, from here to the end."""
    from tsnvae_lite.sim import Cell

    started = time.perf_counter()
    out = Path(out)
    train_data, val_data = datasets(out / "data", config.train_episodes, config.val_episodes, config.seed, progress)
    training = train_all(out, config, train_data, val_data, threads, progress)
    cell = Cell()
    reports = {method: trials_of(method, out, config, cell, progress) for method in NAMES}
    sweep = alpha_sweep(out, config, cell, progress)
    figures(out, reports, val_data, sweep)
    times = timing(out / "reproduce.json", asdict(config), time.perf_counter() - started)
    summaries = {method: reports[method]["summary"] for method in NAMES}
    files.write_json(out / "table1.json", summaries)
    table = table_markdown(summaries, times)
    files.write_text(out / "table1.md", table)
    files.write_json(out / "reproduce.json",
                     {"config": asdict(config), **times, "threads": threads, "training": training})
    return table



BEGIN_TABLE, END_TABLE = "<!-- table1: begin -->", "<!-- table1: end -->"  # README's copy of the reference table


def machine() -> str:
    """This machine in a few words: its CPU model, core count and widest vector instructions. The last
    matters: torch's kernels differ between AVX2 and AVX-512, and training rounds otherwise on each."""
    import os
    import platform

    model, vectors = platform.processor() or platform.machine(), ""
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.is_file():
        lines = cpuinfo.read_text().splitlines()
        names = [line.split(":", 1)[1].strip() for line in lines if line.startswith("model name")]
        flags = next((line.split(":", 1)[1].split() for line in lines if line.startswith("flags")), [])
        model = names[0] if names else model
        vectors = ", AVX-512" if "avx512f" in flags else ", AVX2" if "avx2" in flags else ""
    return f"{model}, {os.cpu_count()} cores{vectors}"


def publish(results: Path, reference: Path, readme: Path) -> Path:
    """Make ``results``' Table I the kit's reference: ``reference`` (its table, the command, the machine,
    the date) and the README's copy between its table markers, so a rerun replaces files, not prose."""
    import datetime

    record = files.read_json(results / "reproduce.json", f"run `python -m tsnvae_lite reproduce --out {results}` first")
    config = settings.from_dict(ReproduceConfig, record.get("config"), f"{results / 'reproduce.json'}: config")
    if config != ReproduceConfig(**{**asdict(config), "world_model_minutes": ReproduceConfig.world_model_minutes}):
        raise ValueError(f"{results} was made with other sizes than the defaults; "
                         "the reference is the paper's protocol.")
    table = (results / "table1.md").read_text().strip()
    threads = f" --threads {record['threads']}" if record.get("threads") else ""
    text = (f"# Table I, reproduced\n\nMade by `python -m tsnvae_lite reproduce --out {results.name}{threads}` "
            f"(seed {config.seed}) on {machine()}, {datetime.date.today().isoformat()}; copied here by "
            f"`python -m tsnvae_lite reference {results.name}`.\n\n{table}\n")
    files.write_text(reference, text)
    splice_readme(readme, table)
    return reference


def splice_readme(readme: Path, table: str) -> None:
    """Put ``table`` between the README's table markers."""
    text = readme.read_text()
    if BEGIN_TABLE not in text or END_TABLE not in text:
        raise ValueError(f"{readme} has no {BEGIN_TABLE} ... {END_TABLE} markers for Table I.")
    head, rest = text.split(BEGIN_TABLE, 1)
    files.write_text(readme, f"{head}{BEGIN_TABLE}\n{table}\n{END_TABLE}{rest.split(END_TABLE, 1)[1]}")


def reference_table(reference: Path) -> str:
    """The table part of the committed reference (what the README must show)."""
    text = reference.read_text()
    return text[text.index("| Method |"):].strip()
