"""A training step on a shared machine: ts-nvae's step time with 1 and 2 torch threads, and with the
count training chooses (threads = 0: ``compute.use_cpu`` at the start, then ``compute.CoreWatch`` every
step), while another process keeps one core busy for the whole run, from halfway, or until halfway.

Prints ``name: value unit`` lines: each setting's mean step time over the first and the second half
of ``--steps`` steps (the paper's mini-batch, as bench/bench_train.py), and its ratio to the idle
1-thread step, timed over ``--steps`` / 2 steps just before each setting. The busy process is a
pure-Python loop (one core, like a second notebook's kernel at work). Run it on an otherwise idle
machine.

    python bench/bench_contention.py --steps 40
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time

import numpy as np
import torch

from bench_train import optimiser_step  # bench/ is the script's folder, first on the path
from tsnvae_lite import compute

# (name, the other process: busy in the first half, busy in the second half)
SETTINGS = (("idle", False, False), ("busy_from_start", True, True), ("busy_from_halfway", False, True),
            ("busy_then_idle", True, False))


def busy() -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", "while True: pass"])


def halves(step, steps: int, first_busy: bool, second_busy: bool, threads: int) -> tuple[float, float]:
    """Mean step time (ms) over each half, the other process running as the setting says; threads 0: chosen."""
    other = busy() if first_busy else None
    if threads:
        torch.set_num_threads(threads)
    else:
        time.sleep(0.5)  # the other process under way, as a training that starts beside it finds it
        compute.use_cpu(0)
    watch = None if threads else compute.CoreWatch()
    times = []
    try:
        for k in range(steps):
            if k == steps // 2 and first_busy != second_busy:
                if other is None:
                    other = busy()
                else:
                    other.kill()
                    other.wait()
                    other = None
            started = time.perf_counter()
            step()
            times.append(time.perf_counter() - started)
            if watch is not None:
                watch.tick(k)
    finally:
        if other is not None:
            other.kill()
            other.wait()
    half = steps // 2
    return float(np.mean(times[:half]) * 1e3), float(np.mean(times[half:]) * 1e3)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=40, help="steps a setting (two halves)")
    args = p.parse_args()
    compute.flush_subnormals()
    step = optimiser_step("ts-nvae")
    for threads in (1, 2, 0):
        for name, first, second in SETTINGS:
            # The idle 1-thread step again just before each setting: a shared machine's speed drifts within minutes,
            # so a reference taken once at the start would move every ratio (docs/experiments.md#thread-choice).
            torch.set_num_threads(1)
            step()
            reference = float(np.mean(halves(step, args.steps // 2, False, False, 1)))
            torch.set_num_threads(threads or 2)
            step()  # warm up at this thread count
            first_ms, second_ms = halves(step, args.steps, first, second, threads)
            label = f"{threads}_threads" if threads else "chosen_threads"
            print(f"step_{label}_{name}_reference: {reference:.0f} ms (the idle 1-thread step, just before)")
            for half, ms in (("first_half", first_ms), ("second_half", second_ms)):
                print(f"step_{label}_{name}_{half}: {ms:.0f} ms ({ms / reference:.2f}x the idle 1-thread step)",
                      flush=True)


if __name__ == "__main__":
    main()
