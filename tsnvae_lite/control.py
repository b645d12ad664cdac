"""Proportional control in the latent space (paper, Experiment 2): u_t = α (x_g − x_t).

x_t is inferred from the current camera image and x_g from the tactile image; u_t is the
Cartesian reference velocity the arm follows for one control period. Because TS-NVAE's latent has
the robot's axes and metres, this is the whole controller. It sees only images: the estimator
maps images to latent positions, and :func:`run` never reads the simulator's state to decide.
In full pose (x, y, yaw) the same law turns the tool too: the yaw rate is α times the wrapped
yaw error, and the controller stops once both the position and the yaw are within tolerance.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class ControlConfig:
    """The paper's controller settings."""

    alpha: float = 1.0  # α, 1/s: proportional gain (paper: 1)
    period: float = 0.05  # Δt, s: 20 Hz control
    tolerance: float = 5e-5  # m: stop when the latent error |x_g − x_t| < this (kit; docs/experiments.md#tolerance)
    max_steps: int = 200  # step limit: 10 s at 20 Hz
    max_speed: float = 0.05  # m/s: commands are scaled down to this speed
    yaw_tolerance: float = 1e-3  # rad (0.06 deg), full pose: and stop once the latent yaw error is below this (kit)
    max_yaw_rate: float = 0.2  # rad/s, full pose: yaw-rate commands are clipped to this (kit)

    def __post_init__(self) -> None:
        for name in ("alpha", "period", "tolerance", "max_speed", "yaw_tolerance", "max_yaw_rate"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}={getattr(self, name)!r}: it must be positive.")
        if self.max_steps < 1:
            raise ValueError(f"max_steps={self.max_steps!r}: it must be at least 1.")


def p_control(x_goal: np.ndarray, x_now: np.ndarray, alpha: float) -> np.ndarray:
    """The reference velocity u_t = α (x_g − x_t) (m/s, for positions in m and α in 1/s)."""
    return alpha * (np.asarray(x_goal, float) - np.asarray(x_now, float))


def wrapped(angle):
    """``angle`` (rad) as the smallest turn with the same effect, in [-π, π)."""
    return (np.asarray(angle, float) + np.pi) % (2 * np.pi) - np.pi


def pose_error(x_goal: np.ndarray, x_now: np.ndarray) -> np.ndarray:
    """x_g − x_t, with the yaw's difference (full pose, the third value) wrapped."""
    error = np.asarray(x_goal, float) - np.asarray(x_now, float)
    if error.shape[-1] == 3:
        error[..., 2] = wrapped(error[..., 2])
    return error


def limit_speed(u: np.ndarray, max_speed: float) -> np.ndarray:
    """``u`` scaled down, direction kept, so its speed is at most ``max_speed``."""
    speed = float(np.linalg.norm(u))
    return u if speed <= max_speed else u * (max_speed / speed)


class Estimator(Protocol):
    """What a controller needs from a learned model: images in, positions in metres out."""

    def position(self, camera_image: np.ndarray) -> np.ndarray:
        """x_t, (2,) m (full pose: (3,) m, m, rad), from one wrist-camera image."""

    def goal(self, tactile_image: np.ndarray) -> np.ndarray:
        """x_g, (2,) m (full pose: (3,)), the insertion position read from one tactile image."""


class Plant(Protocol):
    """What the controller drives: the simulated cell (or the real arm)."""

    def camera_image(self) -> np.ndarray: ...

    def step(self, velocity_xy: np.ndarray, period: float) -> np.ndarray: ...


@dataclass
class Trajectory:
    """What one controlled approach did, frame by frame (latent values are the controller's view)."""

    goal: np.ndarray  # x_g, (2,) m
    latent: list[np.ndarray] = field(default_factory=list)  # x_t at each step, m
    commands: list[np.ndarray] = field(default_factory=list)  # u_t, m/s
    converged: bool = False
    seconds: float = 0.0  # simulated time to converge (steps × Δt), s
    wall_seconds: float = 0.0


def run(plant: Plant, estimator: Estimator, tactile_image: np.ndarray,
        config: ControlConfig = ControlConfig()) -> Trajectory:
    """Drive ``plant`` towards the insertion position until the latent error is below tolerance."""
    started = time.perf_counter()
    trajectory = Trajectory(goal=np.asarray(estimator.goal(tactile_image), float))
    for _ in range(config.max_steps):
        x_now = np.asarray(estimator.position(plant.camera_image()), float)
        trajectory.latent.append(x_now)
        error = pose_error(trajectory.goal, x_now)
        if np.linalg.norm(error[:2]) < config.tolerance and (len(error) == 2 or abs(error[2]) < config.yaw_tolerance):
            trajectory.converged = True
            break
        u = limit_speed(p_control(trajectory.goal[:2], x_now[:2], config.alpha), config.max_speed)
        if len(error) == 3:  # full pose: the wrapped yaw error turns the tool, its rate clipped
            u = np.append(u, np.clip(config.alpha * error[2], -config.max_yaw_rate, config.max_yaw_rate))
        trajectory.commands.append(u)
        plant.step(u, config.period)
    trajectory.seconds = len(trajectory.commands) * config.period
    trajectory.wall_seconds = time.perf_counter() - started
    return trajectory
