"""The kit's lessons, in the order they are taught, and what they train: data and runs kept for reuse."""

from __future__ import annotations

from dataclasses import dataclass
import hashlib
import json
from pathlib import Path

import numpy as np

from tsnvae_lite import paths



@dataclass(frozen=True)
class Lesson:
    stem: str
    title: str
    teaches: str

    def path(self, folder: str = "notebooks") -> Path:
        return paths.ROOT / folder / f"{self.stem}.ipynb"

    @property
    def available(self) -> bool:
        return self.path("solutions").exists()


LESSONS = (
    Lesson("00_start_here", "Start here", "what the kit teaches, the environment check, how exercises work"),
    Lesson("01_the_cell", "The simulated cell", "UR5e, gripper, GelSight finger, USB plug and hub; the data protocol; insertion by physics"),
    Lesson("02_gelsight_sensor_model", "The GelSight sensor model", "from the plug pressed into the gel to a tactile image"),
    Lesson("03_newtonian_vae", "The NewtonianVAE baseline", "a latent space with Newtonian dynamics, and what goes wrong on this task"),
    Lesson("04_sigma_x_failure", "Why sigma_x = 1 fails", "the transition uncertainty pins the latent to metres"),
    Lesson("05_ts_nvae", "TS-NVAE", "the tactile branch and the domain-knowledge KLs"),
    Lesson("06_control_vs_cfil", "Proportional control versus CFIL", "positioning in the latent space, judged by insertion"),
)


def table() -> str:
    """A markdown table of the lessons, marking those not yet in this copy of the kit."""
    rows = ["| notebook | lesson | what it teaches |", "|---|---|---|"]
    for lesson in LESSONS:
        name = f"`{lesson.stem}`" if lesson.available else f"`{lesson.stem}` (not in this version yet)"
        rows.append(f"| {name} | {lesson.title} | {lesson.teaches} |")
    return "\n".join(rows)


def datasets(train_episodes: int = 30, val_episodes: int = 70):
    """The lessons' training (seed 0) and validation (seed 1) episodes, collected afresh (seconds)."""
    from tsnvae_lite import data
    from tsnvae_lite.sim import CellConfig

    return tuple(data.collect(CellConfig(episodes=episodes, seed=seed), progress=False)
                 for episodes, seed in ((train_episodes, 0), (val_episodes, 1)))


def run(config, datasets, steps: int, minutes: float = 0.0, seed: int = 0, progress: bool = True):
    """Train ``config`` (or pick up its finished run) for a lesson; returns (model, Evaluation, metrics).

    Runs live in runs/lessons/, one folder per settings and budget, so a notebook run again, or
    another lesson with the same model, reuses the checkpoint instead of training again.
    """
    from tsnvae_lite import latent_metrics, train

    train_data, val_data = datasets
    # The key names everything the run depends on: the settings, the checkpoint format and the training
    # data's content (so a changed simulator or model, which changes those, never serves an old run).
    digest = hashlib.sha1(json.dumps([config.to_dict(), steps, minutes, seed, train.FORMAT_VERSION],
                                     sort_keys=True).encode())
    for array in (train_data.camera, train_data.tactile, train_data.action):
        digest.update(np.ascontiguousarray(array).data)
    out = paths.LESSON_RUNS / f"{config.variant}-sigma_x{config.sigma_x:g}-{digest.hexdigest()[:8]}"
    # a short (test-mode) run gets a tactile phase no longer than itself
    train_config = train.TrainConfig(steps=steps, time_budget_s=60 * minutes, seed=seed,
                                     tactile_phase_steps=min(steps, train.TrainConfig.tactile_phase_steps))
    result = train.train(config, train_config, train_data, out, val_data, progress=progress)
    model = train.load_model(out)
    return model, latent_metrics.evaluate(model, val_data), result
