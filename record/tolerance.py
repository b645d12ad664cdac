"""docs/experiments.md#tolerance: ts-nvae's positioning error and convergence against the controller's
stopping tolerance, on Table I's trained model, the same 40 trials (seed 0) for each tolerance.

``python record/tolerance.py [RESULTS] [TOLERANCES_M...]`` (defaults: the kit's ``results/`` and
1e-4 5e-5 3e-5 m). Prints ``name: value unit`` lines; a few minutes a tolerance on one core.
"""

from __future__ import annotations

import sys
from pathlib import Path

import torch

from tsnvae_lite import insertion_trials, methods, paths
from tsnvae_lite.control import ControlConfig


def table_one_ts_nvae(entry: str):
    """Table I's ts-nvae from the ``reproduce`` folder on the command line (default results/), on one thread;
    None after saying what to run."""
    results = Path(sys.argv[1]) if len(sys.argv) > 1 else paths.ROOT / "results"
    run = results / "runs" / "ts-nvae"
    if not (run / "checkpoint.pt").is_file():
        print(f"{entry}: no ts-nvae run in {results}; run `python -m tsnvae_lite reproduce --out {results}` first")
        return None
    torch.set_num_threads(1)
    return methods.load("ts-nvae", run)


def main() -> None:
    estimator = table_one_ts_nvae("tolerance")
    if estimator is None:
        return
    tolerances = [float(v) for v in sys.argv[2:]] or [1e-4, 5e-5, 3e-5]
    for tolerance in tolerances:
        config = insertion_trials.TrialConfig(trials=40, seed=0, control=ControlConfig(tolerance=tolerance))
        s = insertion_trials.run_trials(estimator, config, progress=False)["summary"]
        name = f"tolerance {tolerance:g} m"
        print(f"{name} inserted: {s['successes']}/{s['trials']} trials")
        print(f"{name} error: {s['error_mm_mean']:.3f} ± {s['error_mm_std']:.3f} mm")
        print(f"{name} converged: {s['converged']}/{s['trials']} trials")


if __name__ == "__main__":
    main()
