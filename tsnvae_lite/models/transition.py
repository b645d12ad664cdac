"""Latent transition models shared by the world models."""

from __future__ import annotations

import numpy as np


def transition_mean(x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
    """Mean of TS-NVAE's transition prior, x_{t+1} ~ N(x_t + dt * u_t, sigma_x^2) (eq:transition_prior).

    ``x`` is the latent position in metres, ``u`` the Cartesian reference velocity in m/s and
    ``dt`` the control period in s; ``x`` and ``u`` broadcast against each other.
    """
    if dt <= 0:
        raise ValueError(f"dt={dt!r} s: the control period must be positive (the paper uses 0.5 s for data collection).")
    return x + dt * u
