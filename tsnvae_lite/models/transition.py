"""Latent transition models shared by the world models."""

from __future__ import annotations

import numpy as np


def transition_mean(x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
    """Mean of TS-NVAE's transition prior, x_{t+1} ~ N(x_t + dt * u_t, sigma_x^2) (eq:transition_prior).

    ``x`` is the latent position in metres, ``u`` the Cartesian reference velocity in m/s and
    ``dt`` the control period in s; ``x`` and ``u`` broadcast against each other.
    """
    _check_dt(dt)
    return x + dt * u


def scale_cost(slope: np.ndarray, step: np.ndarray, sigma_x: float) -> np.ndarray:
    """The transition KL (eq:Lx) a latent scaled by ``slope`` (..., D: latent metres per true metre) pays on one step
    of ``step`` (..., D) m, nats, summed over the axes, with a posterior as sharp as the prior (σ_x, m): the latent
    moves slope · step where eq:transition_prior expects the commanded step."""
    if not sigma_x > 0:
        raise ValueError(f"sigma_x={sigma_x!r} m: the transition's std must be positive (the paper: 1e-4 m).")
    return np.sum(((np.asarray(slope) - 1) * np.asarray(step)) ** 2, axis=-1) / (2 * sigma_x ** 2)


def _check_dt(dt: float) -> None:
    if dt <= 0:
        raise ValueError(f"dt={dt!r} s: the control period must be positive "
                         f"(the paper uses 0.5 s for data collection).")


def finite_velocity(x: np.ndarray, x_prev: np.ndarray, dt: float) -> np.ndarray:
    """NewtonianVAE's velocity v_t = (x_t − x_{t−1}) / Δt from two consecutive latent positions."""
    _check_dt(dt)
    return (x - x_prev) / dt


def newtonian_transition_mean(x: np.ndarray, v: np.ndarray, u: np.ndarray, dt: float,
                              a: np.ndarray | float = 0.0, b: np.ndarray | float = 0.0,
                              c: np.ndarray | float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Mean of NewtonianVAE's transition prior and the next velocity (eq:nvae_trans, eq:nvae_vt).

    v_{t+1} = v_t + Δt (A x_t + B v_t + C u_t) and x_{t+1} ~ N(x_t + Δt v_{t+1}, σ²), with A, B, C
    diagonal, given here by their diagonals (arrays that broadcast against ``x``, or scalars;
    A = 0, B = 0, C = 1 is the fixed setting). ``u`` is an acceleration. Returns (mean, v_{t+1}).
    Works on numpy arrays and torch tensors alike.
    """
    _check_dt(dt)
    v_next = v + dt * (a * x + b * v + c * u)
    return x + dt * v_next, v_next


def acceleration_from_velocity(u: np.ndarray, dt: float) -> np.ndarray:
    """Acceleration actions (..., H, D) for the NewtonianVAE baselines from velocity commands (..., H, D).

    The paper's baselines take accelerations and turn them back into the reference velocity by
    eq:nvae_vt; the data holds the velocities. With the arm at rest before each episode (v_0 = 0),
    a_t = (u_t − u_{t−1}) / Δt, u_{−1} = 0, is the acceleration that makes eq:nvae_vt with A = 0,
    B = 0, C = 1 reproduce u_t exactly.
    """
    _check_dt(dt)
    if isinstance(u, np.ndarray):
        return np.diff(u, axis=-2, prepend=np.zeros_like(u[..., :1, :])) / dt
    import torch

    return torch.diff(u, dim=-2, prepend=torch.zeros_like(u[..., :1, :])) / dt
