"""What the live training plot costs a lesson's training: the same training with it and without, timed in turn.

Prints ``name: value unit`` lines. The run is the lesson's first world model on the lesson's data, its
settings and thread count, in the mode this environment sets (``TSNVAE_LITE_TEST=1``: test mode). "plain"
trains as before the plot (no r rows, no report); "live" records r on all validation episodes every
``train.r_every_for`` steps and redraws a :class:`TrainingPlot` (its PNG made, then dropped, as a
notebook's display would take it) every few seconds. ``--steps N`` times only the first N joint steps
(the full setting's lessons take minutes a run); by default the whole training, tactile phase included.
Each kind runs ``--rounds`` times, alternating. On a machine whose other load comes and goes, the wall
times of two trainings differ more than the plot costs: ``live_plot_share`` (the time the live runs spent
measuring r and redrawing, over the rest of their time, timed inside the same runs) is the figure to read.

    TSNVAE_LITE_TEST=1 python bench/bench_training_plot.py
    python bench/bench_training_plot.py --steps 300
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from tsnvae_lite import models, runmode, train
from tsnvae_lite.teaching import lessons
from tsnvae_lite.viz.training_plot import TrainingPlot


class DroppedDisplay:
    """A notebook's display that takes every image and shows none: the plot's own cost, without a browser."""

    def __init__(self):
        self.redraws = 0

    def __call__(self, image, display_id: bool = True) -> "DroppedDisplay":
        self.redraws += 1
        return self

    def update(self, image) -> None:
        self.redraws += 1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lesson", default="05_ts_nvae", choices=list(lessons.BUDGETS))
    parser.add_argument("--steps", type=int, default=None, help="time only the first N joint steps")
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()
    label, variant, settings = lessons.WORLD_MODELS[args.lesson][0]
    config, budget = models.variant(variant, **settings), lessons.budget(args.lesson)
    train_data, val_data = lessons.lesson_datasets(args.lesson)
    train_config = lessons.train_config(budget)
    r_every = train.r_every_for(budget.steps)
    print(f"mode: {'test' if runmode.is_test_mode() else 'full'}")
    print(f"run: {args.lesson} {label}, {args.steps or budget.steps} of {budget.steps} steps"
          f"{'' if args.steps else f' and {budget.tactile_phase_steps} of the tactile phase'}, "
          f"{train_config.threads} threads, r every {r_every} steps on {len(val_data.camera)} episodes")
    seconds, redraws, spent = {"plain": [], "live": []}, [], {"r": 0.0, "redraws": 0.0}
    measure_r = train._LatentR.__call__

    def timed_r(self, average):
        started = time.perf_counter()
        try:
            return measure_r(self, average)
        finally:
            spent["r"] += time.perf_counter() - started

    train._LatentR.__call__ = timed_r  # the bench's own stopwatch around each r measurement

    def timed(report):
        def call(history, final):
            started = time.perf_counter()
            report(history, final)
            spent["redraws"] += time.perf_counter() - started
        return call

    with tempfile.TemporaryDirectory() as folder:
        for round_ in range(args.rounds):
            for kind in ("plain", "live") if round_ % 2 == 0 else ("live", "plain"):
                out = Path(folder) / f"{kind}-{round_}"
                display = DroppedDisplay()
                report = timed(TrainingPlot(args.lesson, display=display).reporter(label)) if kind == "live" else None
                started = time.perf_counter()
                train.train(config, train_config, train_data, out, val_data, progress=False,
                            max_steps_this_run=args.steps, r_every=r_every if kind == "live" else 0, report=report)
                seconds[kind].append(time.perf_counter() - started)
                if kind == "live":
                    redraws.append(display.redraws)
    plain, live = statistics.median(seconds["plain"]), statistics.median(seconds["live"])
    print(f"training_plain: {plain:.1f} s (the reference: {', '.join(f'{s:.1f}' for s in seconds['plain'])})")
    print(f"training_live: {live:.1f} s ({', '.join(f'{s:.1f}' for s in seconds['live'])})")
    print(f"redraws_live: {statistics.median(redraws):.0f} count (one every {live / statistics.median(redraws):.1f} s)")
    print(f"live_plot_overhead: {(live / plain - 1) * 100:.1f} % (wall times of different runs)")
    live_total, plot_total = sum(seconds["live"]), spent["r"] + spent["redraws"]
    print(f"r_measuring_live: {spent['r'] / args.rounds:.1f} s a run")
    print(f"redrawing_live: {spent['redraws'] / args.rounds:.1f} s a run")
    print(f"live_plot_share: {plot_total / (live_total - plot_total) * 100:.1f} % (of the rest of the live runs' time)")


if __name__ == "__main__":
    main()
