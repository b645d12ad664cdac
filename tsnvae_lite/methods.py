"""The nine methods of the paper's Table I, listed once: what each is, its trials and its row in the paper;
and the kit's one method beyond it, TS-NVAE in full pose (the paper's "Future Work").

Every other place that names the methods (the command line, the trials, `reproduce`, `study`, the
models' settings, the CFIL baselines) reads them from here. This module imports nothing else of
the kit, so the command line can list the methods without loading torch.
"""

from __future__ import annotations

import importlib
import os
from dataclasses import dataclass, field
from typing import Any

WORLD_MODEL, CFIL = "world model", "cfil"

# NewtonianVAE as the paper's baselines use it: acceleration actions, σ = 1, the extra N(0, 1) KL, no tactile branch;
# no moved walks, which belong to TS-NVAE's eq:transition_prior.
_NVAE = dict(transition="newtonian", sigma_x=1.0, tactile=False, additional_kl=False, standard_normal_kl=True,
             camera_warp=0.0)
# The camera's networks as the paper's: its head the 2x16 MLP of every head, its convolutions padded with zeros as a
# ResNet's are. Table I's six widen the head and repeat the border (docs/experiments.md#keypoint-padding).
PAPER_CAMERA = dict(camera_hidden=0, keypoint_padding="zeros")


@dataclass(frozen=True)
class Method:
    """One row of Table I."""

    name: str  # the kit's name, as the command line takes it
    label: str  # the paper's name of the row
    kind: str  # WORLD_MODEL (trained by tsnvae_lite.train) or CFIL (tsnvae_lite.baselines.cfil)
    paper_trials: int  # insertion trials the paper ran (40 for its main rows, 10 for the others)
    paper_successes: int
    paper_accuracy_mm: str  # the paper's positioning error, mean ± std as printed ("≫50" where it failed)
    settings: dict[str, Any] = field(default_factory=dict)  # world models: ModelConfig fields unlike TS-NVAE's
    training: dict[str, Any] = field(default_factory=dict)  # world models: TrainConfig fields unlike the kit's

    @property
    def main(self) -> bool:
        """A main row of the paper, evaluated with 40 trials."""
        return self.paper_trials == 40


METHODS: tuple[Method, ...] = (
    Method("ts-nvae", "TS-NVAE", WORLD_MODEL, 40, 40, "0.3 ± 0.1"),  # the paper's method: all defaults
    Method("nvae", "NVAE", WORLD_MODEL, 10, 0, "≫50", _NVAE),  # A = 0, B = 0, C = 1
    Method("nvae-trainabc", "NVAE/trainABC", WORLD_MODEL, 10, 0, "≫50", {**_NVAE, "trainable_abc": True}),
    Method("nvae-tactile", "NVAE+tactile", WORLD_MODEL, 10, 0, "≫50", {**_NVAE, "tactile": True}),  # plus eq:Lz
    Method("ts-nvae-sigma1", "TS-NVAE/σx=1", WORLD_MODEL, 10, 0, "≫50", {"sigma_x": 1.0}),
    Method("ts-nvae-noaddkl", "TS-NVAE/NoAdditionalKL", WORLD_MODEL, 10, 0, "≫50", {"additional_kl": False}),
    Method("cfil", "CFIL", CFIL, 40, 12, "1.7 ± 0.9"),
    Method("cfil-template", "CFIL+Template", CFIL, 40, 11, "1.8 ± 1.2"),
    Method("cfil-tactilecnn", "CFIL+TactileCNN", CFIL, 40, 26, "0.9 ± 0.5"),
)
# Beyond the paper: TS-NVAE with a 3-D latent (x, y, yaw) on the full-pose protocol (CellConfig.full_pose).
# No row of Table I, so no paper figures.
BEYOND_PAPER: tuple[Method, ...] = (
    # The moved walks, the tactile decay and Table I's camera each cost the trials or the yaw here
    # (docs/experiments.md#full-pose).
    Method("ts-nvae-pose", "TS-NVAE (x, y, yaw)", WORLD_MODEL, 0, 0, "",
           {"latent_dim": 3, "camera_warp": 0.0, **PAPER_CAMERA}, {"tactile_weight_decay": 0.0}),
)
NAMES = tuple(m.name for m in METHODS)
TRAINABLE = NAMES + tuple(m.name for m in BEYOND_PAPER)  # what `train --variant` takes
WORLD_MODELS = tuple(m.name for m in METHODS if m.kind == WORLD_MODEL)
CFIL_METHODS = tuple(m.name for m in METHODS if m.kind == CFIL)
MAIN_METHODS = tuple(m.name for m in METHODS if m.main)
# How each kind loads a trained run as a controller's estimator: "module:function(checkpoint, goal_data)".
LOADERS = {WORLD_MODEL: "tsnvae_lite.insertion_trials:world_model_estimator",
           CFIL: "tsnvae_lite.baselines.cfil:estimator"}


def get(name: str, kind: str | None = None) -> Method:
    """The method called ``name`` (of ``kind``, if given), or a ValueError that lists the choices."""
    choices = [m for m in METHODS + BEYOND_PAPER if kind is None or m.kind == kind]
    for method in choices:
        if method.name == name:
            return method
    raise ValueError(f"method={name!r}: use one of {', '.join(m.name for m in choices)}.")


def load(name: str, checkpoint: str | os.PathLike, goal_data: str | os.PathLike | None = None):
    """The estimator (images in, metres out) of method ``name`` from its run folder or checkpoint file.

    ``goal_data`` is a data file whose episode 0 starts at the demonstration's insertion position;
    the world models without a tactile branch take their goal image from it.
    """
    method = get(name)
    module, _, function = LOADERS[method.kind].partition(":")
    estimator = getattr(importlib.import_module(module), function)(checkpoint, goal_data)
    if estimator.variant != name:
        raise ValueError(f"{checkpoint} holds a {estimator.variant!r} model, not {name!r}; "
                         f"give --method {estimator.variant} or another --checkpoint.")
    return estimator
