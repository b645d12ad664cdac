"""A design choice switched off (or changed), judged on several data seeds: the script behind the entries
of docs/experiments.md that compare a setting of ``ModelConfig``, ``TrainConfig`` or ``CellConfig``.

For each data seed k it collects new training (``--train-episodes``, 30, seed 2k) and validation (70
episodes, seed 2k + 1) data, trains ts-nvae as the kit does and with the change, both for ``--steps``, and
prints each one's validation figures and its insertion trials (seed k), as ``name: value unit``
lines. Data seed 0 is Table I's data. Runs and their trials are kept in ``--out`` and picked up when run again.

    python record/ablation.py --set model.linear_skip=False --data-seeds 0 1
    python record/ablation.py --set train.average_decay=0 --set cell.mask_robot=False
    python record/ablation.py --set model.additional_kl=False --train-episodes 5 --steps 1200 --tactile-phase-steps 1750

Its runs take minutes each (docs/experiments.md says how long a record took).
"""

from __future__ import annotations

import argparse
import ast
import json
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import torch

from tsnvae_lite import data, insertion_trials, methods, models, paths, train
from tsnvae_lite.experiments.reproduce import ReproduceConfig
from tsnvae_lite.sim import Cell, CellConfig

# Table I's: episodes, steps, phase steps
DEFAULT_BUDGET = (30, ReproduceConfig.world_model_steps, train.TrainConfig.tactile_phase_steps)
CONFIGS = {"model": "the world model (ModelConfig)", "train": "training (TrainConfig)",
           "cell": "the data protocol (CellConfig)"}


def parse_changes(pairs: list[str]) -> dict[str, dict]:
    """``model.linear_skip=False`` ... -> {"model": {"linear_skip": False}, ...}, values as Python literals."""
    changes = {name: {} for name in CONFIGS}
    for pair in pairs:
        key, _, value = pair.partition("=")
        config, _, field = key.partition(".")
        if config not in CONFIGS or not field or not value:
            raise SystemExit(f"--set {pair!r}: give CONFIG.FIELD=VALUE, CONFIG one of {', '.join(CONFIGS)}.")
        changes[config][field] = ast.literal_eval(value)
    return changes


def tag(changes: dict[str, dict]) -> str:
    return ("-".join(f"{c}.{f}={v}" for c, fields in changes.items() for f, v in fields.items()).replace(" ", "")
            or "kit")


def datasets(out: Path, seed: int, cell_changes: dict, train_episodes: int) -> tuple[data.Dataset, data.Dataset]:
    loaded = []
    for name, episodes, data_seed in (("train", train_episodes, 2 * seed), ("val", 70, 2 * seed + 1)):
        config = replace(CellConfig(episodes=episodes, seed=data_seed), **cell_changes)
        path = out / f"data-{tag({'cell': cell_changes})}" / f"{name}-{data_seed}-{episodes}.npz"
        if path.is_file() and data.same_protocol(data.load(path), config):
            loaded.append(data.load(path))
        else:
            loaded.append(data.collect(config, progress=False))
            data.save(loaded[-1], path)
    return loaded[0], loaded[1]


def measure(name: str, out: Path, changes: dict, seed: int, args: argparse.Namespace, run_tag: str = "") -> dict:
    """Train (or pick up) one run and its trials; prints its figures and returns them with the run's metrics.

    ``run_tag`` names the run's folder when the change is not in ``changes`` (a script's own)."""
    train_data, val_data = datasets(out, seed, changes["cell"], args.train_episodes)
    config = models.variant("ts-nvae", **changes["model"])
    train_config = replace(train.TrainConfig(steps=args.steps, threads=args.threads,
                                             tactile_phase_steps=args.tactile_phase_steps), **changes["train"])
    budget = (args.train_episodes, args.steps, args.tactile_phase_steps)
    run = out / "runs" / (f"{run_tag or tag(changes)}-data-{seed}"
                          + ("" if budget == DEFAULT_BUDGET else "-n{}-s{}-p{}".format(*budget)))
    name, trials = f"{name} n {args.train_episodes}", args.trials
    result = train.train(config, train_config, train_data, run, val_data, progress=False)
    print(f"{name} data {seed} r: {result['r'][0]:.4f} / {result['r'][1]:.4f} X / Y")
    print(f"{name} data {seed} slope: {result['slope'][0]:.3f} / {result['slope'][1]:.3f} X / Y")
    print(f"{name} data {seed} xg_error: {result['xg_error_mm']:.3f} mm")
    kept = run / f"trials-{trials}-seed-{seed}.json"
    if kept.is_file():
        report = json.loads(kept.read_text())["summary"]
    else:
        with Cell(replace(CellConfig(), **changes["cell"])) as cell:  # the trials see what the data saw
            full = insertion_trials.run_trials(methods.load("ts-nvae", run),
                                               insertion_trials.TrialConfig(trials=trials, seed=seed), cell,
                                               progress=False)
        insertion_trials.write(full, kept)
        report = full["summary"]
    print(f"{name} data {seed} inserted: {report['successes']}/{report['trials']} trials")
    print(f"{name} data {seed} error: {report['error_mm_mean']:.3f} ± {report['error_mm_std']:.3f} mm", flush=True)
    return {"run": run.name, "metrics": result, "trials": report}


def kept_runs(args: argparse.Namespace, changes: dict) -> Iterator[tuple[str, object, data.Dataset, data.Dataset]]:
    """For each of ``args.data_seeds``: the run with ``changes`` (trained, with its trials, if absent) as
    (its name and data seed, its model, the training data, the validation data), for the scripts that probe it."""
    out = Path(args.out)
    for seed in args.data_seeds:
        kept = measure(tag(changes), out, changes, seed, args)
        train_data, val_data = datasets(out, seed, changes["cell"], args.train_episodes)
        yield (f"{tag(changes)} data {seed}", train.load_model(out / "runs" / kept["run"], device="cpu"),
               train_data, val_data)


def probed_runs(description: str) -> Iterator[tuple[str, object, data.Dataset, data.Dataset]]:
    """For a script that probes kept runs: its command line (:func:`parser`'s options and ``--set``) parsed,
    torch on ``--threads`` (at least one), and :func:`kept_runs` of it."""
    p = parser(description)
    p.add_argument("--set", action="append", default=[], metavar="CONFIG.FIELD=VALUE",
                   help="the run's change (repeatable)")
    args = p.parse_args()
    torch.set_num_threads(max(args.threads, 1))
    return kept_runs(args, parse_changes(args.set))


def parser(description: str = __doc__.splitlines()[0]) -> argparse.ArgumentParser:
    """The options of every run: data seeds, budget, trials, threads, where runs are kept."""
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--data-seeds", type=int, nargs="+", default=[0, 1], help="data seeds k (0 is Table I's data)")
    p.add_argument("--train-episodes", type=int, default=DEFAULT_BUDGET[0], help="training episodes (paper: 30)")
    p.add_argument("--steps", type=int, default=DEFAULT_BUDGET[1],
                   help="optimiser steps of every run (Table I's budget)")
    p.add_argument("--tactile-phase-steps", type=int, default=DEFAULT_BUDGET[2],
                   help="steps of the closing tactile phase")
    p.add_argument("--trials", type=int, default=40, help="insertion trials a run")
    p.add_argument("--threads", type=int, default=0, help="CPU threads for torch (0: the idle cores)")
    p.add_argument("--out", default=str(paths.ROOT / "runs" / "record"), help="where data and runs are kept")
    return p


def main() -> None:
    p = parser()
    p.add_argument("--set", action="append", default=[], metavar="CONFIG.FIELD=VALUE", help="the change (repeatable)")
    args = p.parse_args()
    changes = parse_changes(args.set)
    for seed in args.data_seeds:
        measure("kit", Path(args.out), {name: {} for name in CONFIGS}, seed, args)
        measure(tag(changes), Path(args.out), changes, seed, args)


if __name__ == "__main__":
    main()
