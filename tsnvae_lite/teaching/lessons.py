"""The kit's lessons, in the order they are taught, and what they train: data and runs kept for reuse.

:data:`WORLD_MODELS` names the models each lesson trains; :func:`prepare` trains them all once
(``python -m tsnvae_lite lessons prepare``), so a class does not wait for training.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tsnvae_lite import paths, runmode

SIGMA_SWEEP = (1.0, 1e-2, 1e-4)  # σ_x, m: lesson 04's sweep, from NewtonianVAE's 1 to the paper's 1e-4
WORLD_MODELS = {  # lesson -> (the label it shows, the variant, its settings), trained by train_lesson
    "03_newtonian_vae": (("nvae", "nvae", {}), ("nvae-trainabc", "nvae-trainabc", {})),
    "04_sigma_x_failure": tuple((f"sigma_x = {s:g} m", "ts-nvae-sigma1" if s == 1.0 else "ts-nvae", {"sigma_x": s})
                                for s in SIGMA_SWEEP),
    "05_ts_nvae": (("ts-nvae", "ts-nvae", {}), ("ts-nvae-noaddkl", "ts-nvae-noaddkl", {})),
    "06_control_vs_cfil": (("ts-nvae", "ts-nvae", {}),),
}


@dataclass(frozen=True)
class Lesson:
    stem: str
    title: str
    teaches: str

    def path(self, folder: str = "notebooks") -> Path:
        return paths.ROOT / folder / f"{self.stem}.ipynb"

    @property
    def available(self) -> bool:
        return self.path("notebooks").exists()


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


def budget() -> tuple[int, float]:
    """(steps, minutes) of a lesson's training: the paper's 200 k steps, stopped by a 10-minute cap first;
    a short run in test mode."""
    return runmode.pick(full=200_000, test=150), runmode.pick(full=10.0, test=0.0)


def train_lesson(lesson: str, datasets, progress: bool = True) -> dict[str, tuple]:
    """Train (or pick up) the world models of ``lesson``: {label: (model, Evaluation, metrics)}."""
    from tsnvae_lite import models

    if lesson not in WORLD_MODELS:
        raise KeyError(f"lesson {lesson!r} trains no world model; these do: {', '.join(WORLD_MODELS)}.")
    steps, minutes = budget()
    return {label: run(models.variant(variant, **settings), datasets, steps, minutes, progress=progress)
            for label, variant, settings in WORLD_MODELS[lesson]}


def cfil_config():
    """Lesson 06's CFIL settings: the kit's step counts, or a few steps in test mode."""
    from tsnvae_lite.baselines import cfil

    return cfil.CFILConfig(coarse_steps=runmode.pick(full=2000, test=30), tactile_steps=runmode.pick(full=600, test=20))


def train_cfil(datasets, cell=None, progress: bool = True) -> dict[str, Path]:
    """Train (or pick up) lesson 06's three CFIL baselines on the lessons' data: {variant: run folder}."""
    from tsnvae_lite.baselines import cfil

    config = cfil_config()
    key = hashlib.sha1(json.dumps(config.to_dict(), sort_keys=True).encode())
    for array in (datasets[0].camera, datasets[0].tactile, datasets[1].camera):
        key.update(np.ascontiguousarray(array).data)
    folders = {variant: paths.LESSON_RUNS / f"{variant}-{key.hexdigest()[:8]}" for variant in cfil.VARIANTS}
    for variant, folder in folders.items():
        metrics = folder / cfil.METRICS
        if not metrics.exists() or "stale" in json.loads(metrics.read_text()):  # else trained with these settings
            cfil.train(variant, datasets[0], folder, seconds=3600, validation=datasets[1], config=config, cell=cell,
                       progress=progress)
    return folders


def prepare(progress: bool = True) -> list[str]:
    """Train every run the lessons reuse, once: each lesson's world models and lesson 06's CFIL baselines.

    Runs already there are picked up, and an interrupted one resumes. Returns what was prepared.
    """
    data = datasets()
    done = []
    for lesson in WORLD_MODELS:
        for label in train_lesson(lesson, data, progress):
            done.append(f"{lesson}: {label}")
    done += [f"06_control_vs_cfil: {variant}" for variant in train_cfil(data, progress=progress)]
    return done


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
