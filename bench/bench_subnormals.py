"""Speed of a training step from trained checkpoints, with subnormal floats kept and flushed.

Prints ``name: value unit`` lines. Trained weights and gradients drift below float32's normal range
(1.2e-38), where the CPU's arithmetic takes a slow path; ``compute.flush_subnormals`` flushes them to zero.
Reads the checkpoints of a ``reproduce`` run: ``python bench/bench_subnormals.py [RESULTS]``
(default: the kit's ``results/``; without one it says so and measures nothing).
Set TSNVAE_LITE_BENCH_THREADS (default 2); run it on an idle machine.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np
import torch

from tsnvae_lite import compute, data, paths, train

VARIANTS = ("ts-nvae", "nvae", "nvae-tactile", "ts-nvae-sigma1")


def step_ms(run: Path, dataset: data.Dataset, steps: int = 12) -> float:
    """Median wall time of one optimiser step from the checkpoint in ``run`` (the first two steps are warm-up)."""
    state = train.read_checkpoint(run / train.CHECKPOINT)
    model = train.load_model(run, device="cpu").train()
    model.load_state_dict(state["model"])  # the last step's weights, the ones training steps on
    optimizer = torch.optim.Adam(model.parameters(), lr=train.TrainConfig.learning_rate)
    optimizer.load_state_dict(state["optimizer"])
    camera = torch.as_tensor(dataset.camera)
    times = []
    for k in range(steps):
        index = train.batch_indices(0, k, len(dataset.action), 8)
        started = time.perf_counter()
        batch = model.batch(camera[torch.as_tensor(index)], dataset.action[index],
                            dataset.tactile[index] if model.config.tactile else None)
        loss, _ = model.loss(batch, train.step_generator(0, k, model.device))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        times.append(time.perf_counter() - started)
    return float(np.median(times[2:]) * 1e3)


def main() -> None:
    results = Path(sys.argv[1]) if len(sys.argv) > 1 else paths.ROOT / "results"
    if not (results / "data" / "train.npz").is_file():
        print(f"subnormals: no reproduce run in {results}; run `python -m tsnvae_lite reproduce --out {results}` first")
        return
    torch.set_num_threads(int(os.environ.get("TSNVAE_LITE_BENCH_THREADS", "2")))
    print(f"threads: {torch.get_num_threads()} count")
    dataset = data.load(results / "data" / "train.npz")
    for name in VARIANTS:
        run = results / "runs" / name
        if not (run / train.CHECKPOINT).exists():
            print(f"{name}: no checkpoint in {run}; run `python -m tsnvae_lite reproduce --out {results}` first")
            continue
        for flush in (False, True):
            compute.flush_subnormals(flush)
            label = "flushed" if flush else "kept"
            print(f"train_step_{name.replace('-', '_')}_subnormals_{label}: {step_ms(run, dataset):.0f} ms")


if __name__ == "__main__":
    main()
