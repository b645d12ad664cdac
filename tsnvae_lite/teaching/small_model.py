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


@functools.lru_cache(maxsize=4)
def episodes(seed: int, count: int):
    """``count`` episodes of data seed ``seed``, collected once a process."""
    from tsnvae_lite import data
    from tsnvae_lite.sim import CellConfig

    return data.collect(CellConfig(episodes=count, seed=seed), progress=False)


def model_config(**overrides: object) -> ModelConfig:
    """TS-NVAE's camera side alone, every transition decoded: what the paper's eq:Lx trains (without the kit's
    moved walks and k-step KLs, so that a student's L_x is the whole loss), on the paper's camera networks."""
    from tsnvae_lite import methods, models

    return models.variant("ts-nvae", tactile=False, additional_kl=False, decoded_frames=0, walk_kl=False,
                          camera_warp=0.0, **{**methods.PAPER_CAMERA, **overrides})


def train_weights(lx: Callable, seed: int = 0) -> dict[str, torch.Tensor]:
    """Train the small model for :data:`STEPS` steps on data seed ``seed`` with ``lx(model, batch, posterior, noise)``
    (a dict of terms to sum, as :func:`tsnvae_lite.models.tsnvae.lx`) as its loss; returns its weights (what a
    grader measures, away from the student's code)."""
    from tsnvae_lite import compute, models, train
    from tsnvae_lite.models.base import transition_noise

    train_data = episodes(seed, EPISODES[0])
    # One thread, flushing subnormals (a wrong loss can drive the updates there, which is slow): as the record
    # measured the bars, and no waiting on a core that another notebook keeps busy.
    with compute.threads_for(1):
        torch.manual_seed(seed)
        model = models.build(model_config())
        optimizer = torch.optim.Adam(model.parameters(), lr=LEARNING_RATE)
        for step in range(STEPS):
            rows = train.batch_indices(seed, step, len(train_data.camera), BATCH)
            batch = model.batch(train_data.camera[rows, :FRAMES], train_data.action[rows, :FRAMES - 1])
            noise = transition_noise(model, batch, train.step_generator(seed, step, model.device))
            terms = lx(model, batch, model.camera_posterior_of(batch.camera), noise)
            loss = sum(terms.values())
            if not torch.isfinite(loss):
                raise ValueError(f"the loss is {float(loss)} at step {step}: "
                                 "every term must be a finite number of nats.")
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
    return {name: value.detach().clone() for name, value in model.state_dict().items()}


def measure(weights: dict[str, torch.Tensor], seed: int = 0) -> dict[str, list[float]]:
    """The latent of the small model with ``weights`` on the held-out episodes (data seed ``seed + 1``): r and
    slope per axis. Weights of another shape are refused by the model (a RuntimeError naming them)."""
    from tsnvae_lite import compute, latent_metrics, models

    held_out = episodes(seed + 1, EPISODES[1])
    with compute.threads_for(1):
        model = models.build(model_config())
        model.load_state_dict({name: torch.as_tensor(value) for name, value in weights.items()})
        model.eval()
        r, slope, _ = latent_metrics.fit_axes(model.encode(held_out.camera), held_out.eval_position)
    return {"r": [round(v, 3) for v in r], "slope": [round(v, 3) for v in slope]}


def train_latent(lx: Callable, seed: int = 0) -> dict[str, list[float]]:
    """Train with ``lx`` (:func:`train_weights`) and measure the held-out latent (:func:`measure`)."""
    return measure(train_weights(lx, seed), seed)


def meets_bars(figures: dict[str, list[float]]) -> bool:
    return all(r >= R_BAR for r in figures["r"]) and all(SLOPE_BAR[0] <= s <= SLOPE_BAR[1] for s in figures["slope"])


def judged(figures: dict[str, list[float]]) -> str:
    """One line: the figures against the bars."""
    return (f"after {STEPS} steps the held-out latent has r = {figures['r']} (bar: {R_BAR} on both axes) and slope = "
            f"{figures['slope']} latent m per true m (bar: {SLOPE_BAR[0]} to {SLOPE_BAR[1]})")

