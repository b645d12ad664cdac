"""Time of a joint training step, this checkout against earlier commits, in one sitting: each kit's own
``train`` loop (batch, loss, backward, Adam, weight average) on the same training file, in rounds of
one process a kit, taken in turn, so a machine whose speed drifts (or is shared) drifts for both alike.

Earlier kits are unpacked from git (``git archive REF``, as bench/bench_versus.py does). Each
process trains ``--warm-up`` steps, then times ``--steps`` more through the kit's ``train(report=...)``
callback (every 10 steps), with no tactile phase and one checkpoint at the end. Prints, for each kit
and variant, the median over the rounds of the ms a step (all timed steps), of the best 10 steps' ms a
step, and of the CPU ms a step (the process's user and system time: with one thread, what other
processes on a shared machine disturb least), and their ratios (kit / ref). With ``--tactile-steps N``
each process then times N steps of the closing tactile phase too (CPU ms a step); with ``--project``,
every world model of Table I is timed and this checkout's budgets are costed at each kit's speed: Table I's
world models (joint steps and tactile phases) and each lesson's runs from nothing (the full-pose lesson aside),
in CPU seconds on one thread.

    python bench/bench_step.py REF [REF ...] --data runs/train.npz [--variants ts-nvae nvae] [--rounds 5]
    python bench/bench_step.py REF --data runs/train.npz --project --tactile-steps 50 --rounds 1
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench_versus import unpack  # this folder's bench: a script's folder is first on the path
from tsnvae_lite import paths


def worker(variant: str, data: str, warm_up: int, steps: int, threads: int, tactile_steps: int = 0) -> None:
    """Print [ms a step, best 10 steps' ms a step, CPU ms a step, CPU ms a tactile-phase step (0 without)] of the kit
    on PYTHONPATH, as JSON: trained in a fresh folder, then discarded."""
    from tsnvae_lite import data as data_files
    from tsnvae_lite import models, train

    dataset = data_files.load(data)
    marks: dict[int, tuple[float, float]] = {}
    model = models.variant(variant)
    tactile_steps = tactile_steps if model.tactile else 0
    config = train.TrainConfig(steps=warm_up + steps, checkpoint_every=warm_up + steps,
                               tactile_phase_steps=tactile_steps, threads=threads)
    with tempfile.TemporaryDirectory() as out:
        train.train(model, config, dataset, out, progress=False,
                    report=lambda history, final: marks.setdefault(history.loss[-1][0],
                                                                  (time.perf_counter(), time.process_time())))
        ended = time.process_time()
    first, last = marks[warm_up], marks[warm_up + steps]
    windows = [(marks[k + 10][0] - marks[k][0]) / 10 * 1e3 for k in range(warm_up, warm_up + steps, 10)]
    tactile_ms = (ended - last[1]) / tactile_steps * 1e3 if tactile_steps else 0.0  # the phase and the last save
    print(json.dumps([(last[0] - first[0]) / steps * 1e3, min(windows), (last[1] - first[1]) / steps * 1e3,
                      tactile_ms]))


def projections(cpu_ms: dict[str, float], tactile_ms: dict[str, float]) -> dict[str, float]:
    """CPU s on one thread of this checkout's budgets at one kit's step costs (ms a step, by variant): Table I's
    world models, and each lesson's world-model runs from nothing."""
    from tsnvae_lite.experiments.reproduce import ReproduceConfig
    from tsnvae_lite.methods import WORLD_MODELS
    from tsnvae_lite.teaching import lessons

    def cost(variant: str, steps: int, tactile_steps: int) -> float:
        return (steps * cpu_ms[variant] + tactile_steps * tactile_ms[variant]) / 1e3

    table = ReproduceConfig()
    found = {"table1_world_models": sum(cost(v, table.world_model_steps, table.tactile_phase_steps)
                                        for v in WORLD_MODELS)}
    for lesson in lessons.LESSONS:
        variants = [v for _, v, _ in lesson.runs]
        # a lesson that goes on with an earlier one's runs trains nothing; full pose needs data of its own
        if variants and not lesson.earlier and all(v in cpu_ms for v in variants):
            found[f"lesson_{lesson.stem[:2]}"] = sum(cost(v, lesson.budget.steps, lesson.budget.tactile_phase_steps)
                                                     for v in variants)
    return found


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("refs", nargs="*", help="earlier commits (any name git knows)")
    p.add_argument("--data", help="a training file (`python -m tsnvae_lite collect --episodes 30 --seed 0`)")
    p.add_argument("--variants", nargs="+", default=["ts-nvae", "nvae"], help="world models to time")
    p.add_argument("--rounds", type=int, default=5, help="processes a kit and variant, taken in turn")
    p.add_argument("--warm-up", type=int, default=20, help="steps before the timed ones (a multiple of 10)")
    p.add_argument("--steps", type=int, default=30, help="steps timed a process (a multiple of 10)")
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument("--tactile-steps", type=int, default=0, help="tactile-phase steps timed a process (0: none)")
    p.add_argument("--project", action="store_true",
                   help="time every world model of Table I and cost Table I's and the lessons' budgets")
    p.add_argument("--out", default=str(paths.ROOT / "runs" / "bench" / "step"),
                   help="where the earlier kit is unpacked")
    p.add_argument("--worker", help=argparse.SUPPRESS)  # a variant: time it with the kit on PYTHONPATH
    args = p.parse_args()
    if args.warm_up % 10 or args.steps % 10 or args.warm_up < 10 or args.steps < 10:
        p.error(f"--warm-up {args.warm_up} and --steps {args.steps}: give multiples of 10, at least 10 (the "
                f"report's period).")
    if args.worker:
        return worker(args.worker, args.data, args.warm_up, args.steps, args.threads, args.tactile_steps)
    if not args.refs or not args.data:
        p.error("give REF and --data.")
    if args.project:
        from tsnvae_lite.methods import WORLD_MODELS

        if not args.tactile_steps:
            p.error("--project costs the tactile phases too: give --tactile-steps (e.g. 50).")
        args.variants = list(WORLD_MODELS)
    kits = {"kit": paths.ROOT}
    for name in args.refs:
        ref = subprocess.run(["git", "-C", str(paths.ROOT), "rev-parse", "--short", name], check=True,
                             capture_output=True, text=True).stdout.strip()
        kits[f"ref_{ref}"] = unpack(ref, Path(args.out) / f"kit-{ref}")
    times: dict[tuple[str, str], list[list[float]]] = {(k, v): [] for k in kits for v in args.variants}
    for _ in range(args.rounds):
        for (name, variant), found in times.items():
            command = [sys.executable, __file__, "--worker", variant, "--data", str(Path(args.data).resolve()),
                       "--warm-up", str(args.warm_up), "--steps", str(args.steps), "--threads", str(args.threads),
                       "--tactile-steps", str(args.tactile_steps)]
            env = {**os.environ, "PYTHONPATH": str(kits[name])}
            found.append(json.loads(subprocess.run(command, cwd=kits[name], env=env, check=True, capture_output=True,
                                                   text=True).stdout.splitlines()[-1]))
            wall, best, cpu, tactile = found[-1]
            print(f"round {len(found)} {name} {variant}: {wall:.0f} ms a step, best 10 steps {best:.0f} ms, "
                  f"CPU {cpu:.0f} ms" + (f", a tactile-phase step CPU {tactile:.0f} ms" if tactile else ""),
                  flush=True)
    print(f"threads: {args.threads} count")
    print(f"load_average_1min: {os.getloadavg()[0]:.2f} runnable")
    for variant in args.variants:
        label = variant.replace("-", "_")
        for which, column in (("", 0), ("_best_10", 1), ("_cpu", 2), ("_tactile_cpu", 3)):
            if column == 3 and not any(t[3] for name in kits for t in times[name, variant]):
                continue
            median = {name: statistics.median(t[column] for t in times[name, variant]) for name in kits}
            for name in kits:
                rounds = ", ".join(f"{t[column]:.0f}" for t in times[name, variant])
                print(f"train_step_{label}{which}_{name}: {median[name]:.0f} ms (rounds {rounds})")
            for name in list(kits)[1:]:
                print(f"train_step_{label}{which}_ratio_kit_over_{name}: {median['kit'] / median[name]:.2f} ratio")

    if args.project:
        median = {name: {v: [statistics.median(t[c] for t in times[name, v]) for c in (2, 3)] for v in args.variants}
                  for name in kits}
        costed = {name: projections({v: m[0] for v, m in found.items()}, {v: m[1] for v, m in found.items()})
                  for name, found in median.items()}
        for what in costed["kit"]:
            for name in kits:
                print(f"{what}_projected_cpu_{name}: {costed[name][what]:.0f} s")
            for name in list(kits)[1:]:
                print(f"{what}_projected_ratio_kit_over_{name}: {costed['kit'][what] / costed[name][what]:.2f} ratio")


if __name__ == "__main__":
    main()
