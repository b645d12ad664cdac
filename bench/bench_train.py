"""Speed of training the world models: one optimiser step of each variant, and the networks' parts.

Prints ``name: value unit`` lines. A step is the paper's mini-batch, 8 sequences of 21 frames at
64x64, forward and backward. Set TSNVAE_LITE_BENCH_THREADS (default 1: on a 2-core machine shared
with anything else, 2 torch threads lose more to contention than they gain).
"""

from __future__ import annotations

import os
import statistics
import time

import numpy as np
import torch

from tsnvae_lite import compute, methods, models, train
from tsnvae_lite.experiments.reproduce import ReproduceConfig
from tsnvae_lite.models.networks import ConvDecoder, ConvEncoder, KeypointEncoder

REFERENCE_STEPS = 2437  # the budget the kit trained at Adam's 3e-4, before docs/experiments.md#learning-rate


def per_call_ms(fn, repeats: int = 5, warm_up: int = 10) -> float:
    for _ in range(warm_up):  # a new model's first steps run slower
        fn()
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - start) / repeats * 1e3


def interleaved_ms(steps: dict, rounds: int = 15, warm_up: int = 10) -> dict:
    """Median ms of each of ``steps`` (name: fn), called in turn round after round: their ratios then hold
    at one moment of a machine whose speed drifts."""
    for fn in steps.values():
        for _ in range(warm_up):
            fn()
    times = {name: [] for name in steps}
    for _ in range(rounds):
        for name, fn in steps.items():
            start = time.perf_counter()
            fn()
            times[name].append((time.perf_counter() - start) * 1e3)
    return {name: statistics.median(t) for name, t in times.items()}


def optimiser_step(variant: str, encode_twice: bool = False, **settings):
    """One optimiser step of ``variant`` (``settings``: ModelConfig fields changed) on a fixed random mini-batch
    (8 sequences of 21 frames, raw gel depth).

    ``encode_twice``: the reference step, which also encodes frames 1..H a second time for the transition
    KL (forward and backward), as the kit's loss once did; the bench prints the kit's step beside it."""
    rng = np.random.default_rng(0)
    camera = rng.integers(0, 256, size=(8, 21, 64, 64, 3), dtype=np.uint8)
    action = rng.uniform(-0.01, 0.01, size=(8, 20, 2))
    tactile = rng.uniform(0.018, 0.025, size=(8, 64, 64)).astype(np.float32)
    torch.manual_seed(0)
    model = models.build(variant, **settings)
    model.fit_normaliser(tactile)
    optimizer = torch.optim.Adam(model.parameters(), lr=train.TrainConfig.learning_rate)
    batch = model.batch(camera, action, tactile)

    def step() -> None:
        loss, _ = model.loss(batch, torch.Generator().manual_seed(0))
        if encode_twice:
            loss = loss + 0.0 * sum(part.sum() for part in model.camera_posterior_of(batch.camera[:, 1:]))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()

    return step


def main() -> None:
    threads = int(os.environ.get("TSNVAE_LITE_BENCH_THREADS", "1"))
    torch.set_num_threads(threads)
    compute.flush_subnormals()  # as training does
    print(f"threads: {threads} count")
    print(f"load_average_1min: {os.getloadavg()[0]:.2f} runnable")

    images = torch.rand(168, 3, 64, 64)
    for name, encoder in (("keypoints", KeypointEncoder(3)), ("conv_stack", ConvEncoder(3))):
        ms = per_call_ms(lambda encoder=encoder: encoder(images).sum().backward())
        print(f"camera_encoder_{name}_168_images: {ms:.0f} ms")
    latents = torch.randn(168, 2)
    decoder = ConvDecoder(2, 3)
    print(f"camera_decoder_168_images: {per_call_ms(lambda: decoder(latents).sum().backward()):.0f} ms")

    for name in models.VARIANTS:
        ms = per_call_ms(optimiser_step(name))
        print(f"train_step_{name.replace('-', '_')}: {ms:.0f} ms")
        print(f"train_steps_in_10_min_{name.replace('-', '_')}: {600e3 / ms:.0f} steps")
    timed = interleaved_ms({"kit": optimiser_step("ts-nvae"), "twice": optimiser_step("ts-nvae", encode_twice=True),
                            "unmoved": optimiser_step("ts-nvae", camera_warp=0.0),
                            "paper_camera": optimiser_step("ts-nvae", **methods.PAPER_CAMERA)})
    kit, twice, unmoved = timed["kit"], timed["twice"], timed["unmoved"]
    steps = ReproduceConfig().world_model_steps
    print(f"train_step_ts_nvae_interleaved: {kit:.0f} ms (the four steps below timed in turn, medians)")
    print(f"train_step_ts_nvae_encoding_twice: {twice:.0f} ms (the reference: frames 1..H encoded again)")
    print(f"train_step_ts_nvae_over_reference: {kit / twice:.2f} ratio")
    print(f"train_step_ts_nvae_walks_unmoved: {unmoved:.0f} ms (camera_warp=0; the kit's step over it: "
          f"{kit / unmoved:.2f} ratio)")
    print(f"train_step_ts_nvae_paper_camera: {timed['paper_camera']:.0f} ms (zero padding, 16-unit camera head; the "
          f"kit's step over it: {kit / timed['paper_camera']:.2f} ratio)")
    print(f"train_time_table_one_budget_ts_nvae: {steps * kit / 60e3:.1f} min ({steps} steps; reference "
          f"{REFERENCE_STEPS * twice / 60e3:.1f} min, {REFERENCE_STEPS} steps encoding twice)")


if __name__ == "__main__":
    main()
