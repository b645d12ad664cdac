"""Every exercise and open question of the kit: its lesson, its points, and for an exercise where its
reference lives and the seeded inputs its check draws.

:data:`EXERCISES` lists them in the order the lessons teach them; :mod:`tsnvae_lite.teaching.exercises`
checks a student's function against them, and the notebooks' grading metadata takes its points from
here (:data:`QUESTIONS` for the answers a lecturer reads).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

InputMaker = Callable[[np.random.Generator], dict[str, Any]]


VISIBLE_SEED, HIDDEN_SEED = 0, 20260  # the student's check draws its cases from the first; grading also from the second


@dataclass(frozen=True)
class Exercise:
    """One exercise: its lesson and points, where its reference lives, and how to draw test inputs for it."""

    name: str
    lesson: str  # the notebook's stem, e.g. "00_start_here"
    points: int  # what the check cell scores when graded
    reference: str  # "module:function", imported only when checked
    make_inputs: InputMaker  # seeded generator -> keyword arguments
    cases: int = 20
    rtol: float = 1e-6
    atol: float = 1e-9
    hint: str = ""

    def reference_function(self) -> Callable[..., Any]:
        module, _, attr = self.reference.partition(":")
        return getattr(importlib.import_module(module), attr)


def _latent_and_velocity(rng: np.random.Generator) -> dict:
    batch = int(rng.integers(1, 5))
    return {
        "x": rng.uniform(-0.03, 0.03, size=(batch, 2)),  # latent position, m
        "u": rng.uniform(-0.01, 0.01, size=(batch, 2)),  # reference velocity, m/s
        "dt": float(rng.choice([0.05, 0.5])),  # control and collection periods, s
    }


TRANSITION_MEAN = Exercise(
    name="transition_mean",
    lesson="00_start_here",
    points=1,
    reference="tsnvae_lite.models.transition:transition_mean",
    make_inputs=_latent_and_velocity,
    hint="the plug moves at velocity u for dt seconds.",
)


def _height_map(rng: np.random.Generator) -> dict:
    rows, cols = (int(n) for n in rng.integers(4, 12, size=2))
    shape = (rows, cols) if rng.random() < 0.5 else (int(rng.integers(1, 4)), rows, cols)
    return {
        "height_mm": rng.uniform(-0.2, 1.0, size=shape),  # gel surface pushed toward the camera, mm
        "mm_per_px": (float(rng.uniform(0.1, 0.4)), float(rng.uniform(0.1, 0.4))),  # pixel size along x, y, mm
    }


SURFACE_NORMALS = Exercise(
    name="surface_normals",
    lesson="02_gelsight_sensor_model",
    points=2,
    reference="tsnvae_lite.sim.gelsight:surface_normals",
    make_inputs=_height_map,
    hint="np.gradient over axes (-2, -1) returns the slope along rows (y) first, then along columns (x), each with its own pixel size.",
)


def _normals_and_leds(rng: np.random.Generator) -> dict:
    shape = (int(rng.integers(1, 3)), int(rng.integers(2, 6)), int(rng.integers(2, 6)), 3)
    normals = rng.normal(size=shape) * [0.5, 0.5, 1.0]
    normals[..., 2] = np.abs(normals[..., 2]) + 0.1  # facing the camera
    azimuth = rng.uniform(0, 2 * np.pi) + np.arange(3) * 2 * np.pi / 3  # three LEDs, 120 deg apart
    elevation = rng.uniform(np.radians(20), np.radians(60))
    return {
        "normals": normals / np.linalg.norm(normals, axis=-1, keepdims=True),
        "light_dirs": np.stack([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth),
                                np.full(3, np.sin(elevation))], axis=-1),
        "light_rgb": rng.uniform(0, 1, size=(3, 3)),  # one colour a LED, relative radiance
        "ambient_rgb": rng.uniform(0, 0.2, size=3),
        "diffuse": float(rng.uniform(0.5, 1.0)),
        "specular": float(rng.uniform(0.0, 0.5)),
        "shininess": float(rng.choice([5.0, 12.0, 30.0])),
    }


SHADE = Exercise(
    name="shade",
    lesson="02_gelsight_sensor_model",
    points=3,
    reference="tsnvae_lite.sim.gelsight:shade",
    make_inputs=_normals_and_leds,
    hint="normals @ light_dirs.T gives n.l for every light at once; clip n.l and r.v at zero before the power.",
)


def _socket_tcp_and_tip(rng: np.random.Generator) -> dict:
    batch = int(rng.integers(1, 5))
    tcp = rng.uniform(-0.5, 0.5, size=(batch, 2))  # TCP XY, m
    return {
        "socket_xy": rng.uniform(-0.5, 0.5, size=(batch, 2)),  # target socket axis, m
        "tcp_xy": tcp,
        "tip_xy": tcp + rng.uniform(-0.003, 0.003, size=(batch, 2)),  # plug tip, within the ±3 mm grasp offset
    }


INSERTION_POSITION = Exercise(
    name="insertion_position",
    lesson="01_the_cell",
    points=2,
    reference="tsnvae_lite.sim.cell:insertion_position",
    make_inputs=_socket_tcp_and_tip,
    hint="move the TCP by the vector that carries the tip onto the socket; the tip moves with the TCP.",
)


def _two_gaussians(rng: np.random.Generator) -> dict:
    import torch

    shape = tuple(int(n) for n in rng.integers(1, 5, size=int(rng.integers(1, 3))))
    tensor = lambda a: torch.as_tensor(a, dtype=torch.float64)  # noqa: E731
    return {"mean_q": tensor(rng.normal(0, 2, shape)), "std_q": tensor(rng.uniform(0.05, 3, shape)),
            "mean_p": tensor(rng.normal(0, 2, shape)), "std_p": tensor(rng.uniform(0.05, 3, shape))}


GAUSSIAN_KL = Exercise(
    name="gaussian_kl",
    lesson="03_newtonian_vae",
    points=2,
    reference="tsnvae_lite.models.distributions:gaussian_kl",
    make_inputs=_two_gaussians,
    hint="KL = log(std_p / std_q) + (std_q² + (mean_q − mean_p)²) / (2 std_p²) − 1/2, element by element, with torch.log.",
)


def _newtonian_state(rng: np.random.Generator) -> dict:
    batch = int(rng.integers(1, 5))
    trainable = rng.random() < 0.5
    return {
        "x": rng.uniform(-1, 1, size=(batch, 2)),  # latent position
        "v": rng.uniform(-0.1, 0.1, size=(batch, 2)),  # latent velocity
        "u": rng.uniform(-0.05, 0.05, size=(batch, 2)),  # acceleration action
        "dt": float(rng.choice([0.05, 0.5])),
        "a": rng.normal(0, 0.5, size=(batch, 2)) if trainable else 0.0,
        "b": -np.exp(rng.normal(0, 0.5, size=(batch, 2))) if trainable else 0.0,  # B < 0
        "c": np.exp(rng.normal(0, 0.5, size=(batch, 2))) if trainable else 1.0,  # C > 0
    }


NEWTONIAN_TRANSITION_MEAN = Exercise(
    name="newtonian_transition_mean",
    lesson="03_newtonian_vae",
    points=2,
    reference="tsnvae_lite.models.transition:newtonian_transition_mean",
    make_inputs=_newtonian_state,
    hint="first the new velocity v + dt (a x + b v + c u), then the position moves by dt times the *new* velocity; return both.",
)


def _goal_gaussians(rng: np.random.Generator) -> dict:
    inputs = _two_gaussians(rng)
    inputs["sigma_g"] = float(rng.choice([0.15, 1.5, 1.0]))
    return inputs


ADDITIONAL_KL = Exercise(
    name="additional_kl",
    lesson="05_ts_nvae",
    points=2,
    reference="tsnvae_lite.models.tactile:additional_kl",
    make_inputs=_goal_gaussians,
    hint="two KLs to N(0, sigma_g²), one of q and one of p, added, then summed over the last axis (.sum(-1)).",
)


def _goal_and_latent(rng: np.random.Generator) -> dict:
    shape = (int(rng.integers(1, 4)), 2) if rng.random() < 0.5 else (2,)
    return {
        "x_goal": rng.uniform(-0.03, 0.03, size=shape),  # x_g, latent insertion position, m
        "x_now": rng.uniform(-0.03, 0.03, size=shape),  # x_t, latent position now, m
        "alpha": float(rng.choice([0.25, 1.0, 4.0])),  # α, 1/s (paper: 1)
    }


P_CONTROL = Exercise(
    name="p_control",
    lesson="06_control_vs_cfil",
    points=1,
    reference="tsnvae_lite.control:p_control",
    make_inputs=_goal_and_latent,
    hint="u_t = α (x_g − x_t): the gain times the way still to go, goal minus now.",
)


def _rigid(rng: np.random.Generator, reach: float) -> np.ndarray:
    """A random rigid transform: a rotation from a random unit quaternion, a translation within ±reach m."""
    q = rng.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    T = np.eye(4)
    T[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                 [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                 [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]
    T[:3, 3] = rng.uniform(-reach, reach, size=3)
    return T


def _compensation_frames(rng: np.random.Generator) -> dict:
    return {
        "bTg_cf": _rigid(rng, 0.5),  # CFIL's goal for the expert grasp, in the robot base
        "gTm": _rigid(rng, 0.05),  # the tactile sensor in the gripper (the CAD's)
        "mTo_expert": _rigid(rng, 0.01),  # the plug on the gel in the expert's tactile image
        "mTo_current": _rigid(rng, 0.01),  # and in the current one
    }


COMPENSATED_GOAL = Exercise(
    name="compensated_goal",
    lesson="06_control_vs_cfil",
    points=3,
    reference="tsnvae_lite.baselines.compensation:compensated_goal",
    make_inputs=_compensation_frames,
    hint="first bTo = bTg_cf @ gTm @ mTo_expert (eq:calc_bTo), then bTg = bTo @ inv(mTo_current) @ inv(gTm); "
         "the order of the products matters.",
)

EXERCISES: tuple[Exercise, ...] = (
    TRANSITION_MEAN,
    INSERTION_POSITION,
    SURFACE_NORMALS,
    SHADE,
    GAUSSIAN_KL,
    NEWTONIAN_TRANSITION_MEAN,
    ADDITIONAL_KL,
    P_CONTROL,
    COMPENSATED_GOAL,
)


@dataclass(frozen=True)
class Question:
    """An open question: a markdown answer a lecturer reads and scores by the rubric in its solution."""

    name: str  # the answer cell says <!-- question: NAME -->
    lesson: str
    points: int


QUESTIONS: tuple[Question, ...] = (
    Question("sigma_x_prediction", "04_sigma_x_failure", 3),
)
