"""Where a joint training step's time goes: torch.profiler over steps of one variant, by op and input shape.

The step is training's (``model.batch``, ``train.training_step``, ``WeightAverage.update``) on
bench/bench_train.py's fixed mini-batch, 8 sequences of 21 frames at 64x64, one thread by default. Prints
``name: value unit`` lines, each op's share of the self CPU time, the largest first.

    python bench/bench_profile.py [--variant ts-nvae] [--steps 10] [--rows 25] [--threads 1]
"""

from __future__ import annotations

import argparse

import numpy as np
import torch
from torch.profiler import ProfilerActivity, profile

from tsnvae_lite import compute, models, train


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--variant", default="ts-nvae", help="the world model to profile")
    p.add_argument("--steps", type=int, default=10, help="steps profiled, after as many unprofiled")
    p.add_argument("--rows", type=int, default=25, help="ops printed")
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    args = p.parse_args()
    compute.use_cpu(args.threads)
    rng = np.random.default_rng(0)
    camera = rng.integers(0, 256, size=(8, 21, 64, 64, 3), dtype=np.uint8)
    action = rng.uniform(-0.01, 0.01, size=(8, 20, 2))
    tactile = rng.uniform(0.018, 0.025, size=(8, 64, 64)).astype(np.float32)
    torch.manual_seed(0)
    model = models.build(args.variant)
    model.fit_normaliser(tactile)
    optimizer = torch.optim.Adam(model.parameters(), lr=train.TrainConfig.learning_rate)
    average = train.WeightAverage(model, train.TrainConfig.average_decay)

    def step(k: int) -> None:
        batch = model.batch(camera, action, tactile)
        train.training_step(model, optimizer, batch, train.step_generator(0, k, torch.device("cpu")))
        average.update(model)

    for k in range(args.steps):
        step(k)
    with profile(activities=[ProfilerActivity.CPU], record_shapes=True) as profiled:
        for k in range(args.steps, 2 * args.steps):
            step(k)
    ops = sorted(profiled.key_averages(group_by_input_shape=True), key=lambda op: -op.self_cpu_time_total)
    total = sum(op.self_cpu_time_total for op in ops)
    print(f"self_cpu_ms_a_step: {total / args.steps / 1e3:.0f} ms")
    for op in ops[:args.rows]:
        shapes = ",".join("x".join(map(str, shape)) for shape in op.input_shapes if shape)
        print(f"{op.key}[{shapes}]: {100 * op.self_cpu_time_total / total:.1f} %")


if __name__ == "__main__":
    main()
