"""Every exercise of the kit, with the inputs its check draws. One entry an exercise."""

from __future__ import annotations

import numpy as np

from tsnvae_lite.teaching.exercises import Exercise, register


def _latent_and_velocity(rng: np.random.Generator) -> dict:
    batch = int(rng.integers(1, 5))
    return {
        "x": rng.uniform(-0.03, 0.03, size=(batch, 2)),  # latent position, m
        "u": rng.uniform(-0.01, 0.01, size=(batch, 2)),  # reference velocity, m/s
        "dt": float(rng.choice([0.05, 0.5])),  # control and collection periods, s
    }


register(Exercise(
    name="transition_mean",
    reference="tsnvae_lite.models.transition:transition_mean",
    make_inputs=_latent_and_velocity,
    hint="the plug moves at velocity u for dt seconds.",
))
