"""A small training that judges a loss by what it learns: the latent of a camera-only TS-NVAE.

The outcome-graded checks train this model with a student's L_x (eq:Lx) for a fixed number of steps on
a few seeded episodes, then measure its latent against the true positions of held-out episodes. Same
seed, same figures; the bars tell a right L_x from a wrong one on every seed tried
(docs/experiments.md#outcome-bars).
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, Callable

import torch

if TYPE_CHECKING:
    from tsnvae_lite.models.config import ModelConfig

R_BAR = 0.9  # Pearson r the latent must reach on both axes
SLOPE_BAR = (0.5, 2.0)  # latent metres per true metre, both axes: a latent in the robot's units
STEPS = 150  # optimiser steps
FRAMES = 10  # the first frames of each episode a sequence holds: 9 transitions
BATCH = 4  # sequences a step
LEARNING_RATE = 1e-3  # Adam's step size: a few steps must move the latent a long way
EPISODES = (6, 10)  # training and held-out episodes (these encoded whole)


@functools.lru_cache(maxsize=2)
def episodes(seed: int):
    """Training (data seed ``seed``) and held-out (``seed + 1``) episodes, collected once a process."""
    from tsnvae_lite import data
    from tsnvae_lite.sim import CellConfig

    return tuple(data.collect(CellConfig(episodes=n, seed=seed + i), progress=False) for i, n in enumerate(EPISODES))


def model_config(**overrides: object) -> ModelConfig:
    """TS-NVAE's camera side alone, every transition decoded: what the paper's eq:Lx trains (without the kit's
    moved walks and k-step KLs, so that a student's L_x is the whole loss), on the paper's camera networks."""
    from tsnvae_lite import methods, models

    return models.variant("ts-nvae", tactile=False, additional_kl=False, decoded_frames=0, walk_kl=False,
                          camera_warp=0.0, **{**methods.PAPER_CAMERA, **overrides})


def train_latent(lx: Callable, seed: int = 0) -> dict[str, list[float]]:
    """Train the small model for :data:`STEPS` steps with ``lx(model, batch, generator)`` (a dict of terms to
    sum) as its loss; returns the held-out latent's r and slope per axis."""
    from tsnvae_lite import compute, latent_metrics, models, train

    train_data, held_out = episodes(seed)
    # One thread, flushing subnormals (a wrong loss can drive the updates there, which is slow): as the record
    # measured the bars, and no waiting on a core that another notebook keeps busy.
    with compute.threads_for(1):
        torch.manual_seed(seed)
        model = models.build(model_config())
        optimizer = torch.optim.Adam(model.parameters(), lr=LEARNING_RATE)
        for step in range(STEPS):
            rows = train.batch_indices(seed, step, len(train_data.camera), BATCH)
            batch = model.batch(train_data.camera[rows, :FRAMES], train_data.action[rows, :FRAMES - 1])
            terms = lx(model, batch, train.step_generator(seed, step, model.device))
            loss = sum(terms.values())
            if not torch.isfinite(loss):
                raise ValueError(f"the loss is {float(loss)} at step {step}: every term must be a finite number of nats.")
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
        model.eval()
        r, slope, _ = latent_metrics.fit_axes(model.encode(held_out.camera), held_out.eval_position)
    return {"r": [round(v, 3) for v in r], "slope": [round(v, 3) for v in slope]}


def meets_bars(figures: dict[str, list[float]]) -> bool:
    return all(r >= R_BAR for r in figures["r"]) and all(SLOPE_BAR[0] <= s <= SLOPE_BAR[1] for s in figures["slope"])


def judged(figures: dict[str, list[float]]) -> str:
    """One line: the figures against the bars."""
    return (f"after {STEPS} steps the held-out latent has r = {figures['r']} (bar: {R_BAR} on both axes) and slope = "
            f"{figures['slope']} latent m per true m (bar: {SLOPE_BAR[0]} to {SLOPE_BAR[1]})")

