"""The paper's Experiment 2: insertion trials with fresh grasps, judged by physics.

A trial: grasp the plug with a random pose (±3 mm in X and Y), put the arm at a random start
near the hub, read the tactile image once, drive the arm with the P-controller of
:mod:`tsnvae_lite.control` until it stops, then descend (:meth:`Cell.insert`): contact physics says
whether the plug went in. Every method, world model or CFIL baseline, is an
:class:`~tsnvae_lite.control.Estimator` (images in, positions in metres out) driven by the same
loop, so the table compares what the methods *see*, nothing else. In the full-pose cell the grasp
also turns (±θ_g) and the start's yaw varies, and each trial records the plug's yaw error.

    estimator = methods.load("ts-nvae", "runs/ts-nvae")
    report = insertion_trials.run_trials(estimator, TrialConfig(trials=40, seed=0))
    report["summary"]   # {"trials": 40, "successes": ..., "error_mm_mean": ..., "error_mm_std": ...}
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from tsnvae_lite import control, files, limits
from tsnvae_lite.control import ControlConfig, Estimator


@dataclass(frozen=True)
class TrialConfig:
    """How the trials are drawn. Lengths in metres."""

    trials: int = 40  # the paper: 40 for TS-NVAE and the CFILs, 10 for the other rows
    seed: int = 0  # seeds every grasp and start position
    grasp_offset: float = 0.003  # m: in-hand offset, uniform in ±3 mm along X and Y (paper)
    start_range: float = 0.01  # m: start uniform in ±10 mm of the insertion position in X and Y (kit: inside
    #                            the ±15 mm the random walks of the training data cover)
    start_yaw_range: float = 0.17  # rad, full pose: start yaw uniform in ± this (9.7 deg) of the insertion yaw (kit:
    #                                inside the walks' ±22 deg)
    control: ControlConfig = field(default_factory=ControlConfig)

    def __post_init__(self) -> None:
        limits.check_seed(self.seed)
        if self.trials < 1:
            raise ValueError(f"trials={self.trials!r}: run at least one trial.")
        if not 0 <= self.start_range <= limits.START_RANGE:
            raise ValueError(f"start_range={self.start_range!r} m: use 0 to {limits.START_RANGE} m, so starts stay "
                             f"inside the ±25 mm workspace whatever the grasp.")


class WorldModelEstimator:
    """A trained world model as a controller's estimator: x_t = E[q(x|I_t)], x_g = E[p(x_g|z)].

    A model without a tactile branch (``nvae``, ``nvae-trainabc``) cannot read the grasp, so its
    goal is the latent of a goal image, E[q(x|I_g)]: the first frame of a demonstration episode,
    as NewtonianVAE is used.
    """

    def __init__(self, model, goal_image: np.ndarray | None = None):
        self.model = model
        self.variant = model.config.variant
        self.dimensions = model.config.latent_dim  # 2: x, y; 3: x, y, yaw
        if model.tactile_branch is None and goal_image is None:
            raise ValueError(f"variant {self.variant!r} has no tactile branch; give a goal image "
                             f"(the first camera frame of a demonstration episode).")
        self._goal = None if goal_image is None else model.encode(np.asarray(goal_image)[None])[0]

    def position(self, camera_image: np.ndarray) -> np.ndarray:
        return self.model.encode(np.asarray(camera_image)[None])[0]

    def goal(self, tactile_image: np.ndarray) -> np.ndarray:
        if self.model.tactile_branch is None:
            return self._goal
        return self.model.predict_insertion(np.asarray(tactile_image)[None])[0]


def world_model_estimator(checkpoint: str | os.PathLike,
                          goal_data: str | os.PathLike | None = None) -> WorldModelEstimator:
    """A trained world model's estimator, from its run folder or checkpoint (:data:`tsnvae_lite.methods.LOADERS`).

    The world models without a tactile branch take their goal image from ``goal_data``'s episode 0,
    which starts at the demonstration's insertion position.
    """
    from tsnvae_lite import data, train

    model = train.load_model(checkpoint)
    goal_image = None
    if model.tactile_branch is None:
        if goal_data is None:
            raise ValueError(f"{model.config.variant} reads no tactile image, so it needs a goal image: give the "
                             f"training data (--goal-data data/train.npz), whose first episode starts at its "
                             f"insertion position.")
        goal_image = data.load(goal_data).camera[0, 0]
        if goal_image.shape[0] != model.config.camera_size:
            raise ValueError(f"{goal_data}: its camera images are {goal_image.shape[0]} px and the model reads "
                             f"{model.config.camera_size} px; give goal data collected with --resolution "
                             f"{model.config.camera_size}.")
    return WorldModelEstimator(model, goal_image)


class _Logged:
    """The cell as the controller's plant, logging the true TCP after every step (for the record only)."""

    def __init__(self, cell):
        self.cell = cell
        self.path = [cell.tcp_pose()]

    def camera_image(self) -> np.ndarray:
        return self.cell.camera_image()

    def step(self, velocity_xy: np.ndarray, period: float) -> np.ndarray:
        self.path.append(self.cell.step(velocity_xy, period))
        return self.path[-1]


def trial(cell, estimator: Estimator, grasp, start_xy: np.ndarray, config: ControlConfig = ControlConfig(),
          noise_seed: int | tuple[int, ...] = 0) -> dict:
    """One trial from ``start_xy`` (TCP, m; full pose: and yaw, rad) with ``grasp``; the record holds the paths for
    plots.

    The cell's reset reseeds the tactile sensor's noise with ``noise_seed``: otherwise its draws
    would depend on every image the cell took before, and the same trial run after other trials
    would read a different tactile image.
    """
    from tsnvae_lite.sim import WorkspaceError

    cell.reset(grasp, start_xy, noise_seed=noise_seed)
    plant = _Logged(cell)
    stopped = "converged"
    try:
        path = control.run(plant, estimator, cell.tactile_image(), config)
        if not path.converged:
            stopped = "step limit"
    except WorkspaceError:  # the controller asked for a move out of the safety box: the arm refused it
        path, stopped = None, "left the workspace"
    result = cell.insert()
    yaw = {"yaw_error_deg": result.yaw_error_deg} if cell.config.is_full_pose else {}
    return {"success": result.success, "error_mm": result.error_mm, "error_xy_mm": list(result.error_xy_mm), **yaw,
            "depth_mm": result.depth_mm, "stopped": stopped,
            "seconds": path.seconds if path is not None and path.converged else None,
            "steps": len(plant.path) - 1,
            "goal_m": None if path is None else path.goal.tolist(),
            "latent_m": None if path is None else np.asarray(path.latent).tolist(),
            "tcp_m": np.asarray(plant.path).tolist(),
            "insertion_position_m": cell.insertion_position(grasp).tolist()}


def summarise(trials: list[dict]) -> dict:
    """The table's figures: successes, and the positioning error's mean and std (mm)."""
    errors = np.array([t["error_mm"] for t in trials])
    converged = [t["seconds"] for t in trials if t["seconds"] is not None]
    yaw = np.abs([t["yaw_error_deg"] for t in trials if "yaw_error_deg" in t])
    return {"trials": len(trials), "successes": int(sum(t["success"] for t in trials)),
            "error_mm_mean": float(errors.mean()), "error_mm_std": float(errors.std()),
            "converged": len(converged), "seconds_mean": float(np.mean(converged)) if converged else None,
            **({"yaw_error_deg_mean": float(yaw.mean()), "yaw_error_deg_std": float(yaw.std())} if len(yaw) else {})}


def error_against_grasp(trials: list[dict]) -> dict:
    """Where a method's positioning error comes from: per axis, the least-squares fit
    error = a·(grasp offset X) + b·(grasp offset Y) + c over the trials (mm against mm).

    An estimator that compensates the grasp fully has a = b = 0; one blind to it, slope 1 on its own
    axis (the plug lands where it would have with no offset). ``c`` is a constant bias and
    ``residual_mm`` (std) what no grasp term explains. Needs 4 trials or more.
    """
    if len(trials) < 4:
        raise ValueError(f"{len(trials)} trials: the fit of 3 coefficients needs at least 4.")
    grasp = np.array([t["grasp_mm"] for t in trials])
    error = np.array([t["error_xy_mm"] for t in trials])
    design = np.c_[grasp, np.ones(len(grasp))]
    out = {}
    for axis, name in enumerate("XY"):
        coef, *_ = np.linalg.lstsq(design, error[:, axis], rcond=None)
        out[name] = {"per_mm_grasp_x": float(coef[0]), "per_mm_grasp_y": float(coef[1]), "bias_mm": float(coef[2]),
                     "residual_mm": float((error[:, axis] - design @ coef).std())}
    return out


def run_trials(estimator: Estimator, config: TrialConfig = TrialConfig(), cell=None, progress: bool = True,
               keep_paths: bool = False) -> dict:
    """``config.trials`` seeded trials; returns {"config", "summary", "trials"} (paths only if ``keep_paths``)."""
    from tqdm.auto import tqdm

    from tsnvae_lite.sim import Cell, CellConfig, GraspPose

    dimensions = getattr(estimator, "dimensions", 2)  # the CFIL baselines estimate X and Y
    cell = cell or Cell(CellConfig.full_pose() if dimensions == 3 else CellConfig())
    if dimensions != (3 if cell.config.is_full_pose else 2):
        kind = "the full-pose cell (x, y, yaw)" if cell.config.is_full_pose else "the paper's cell (x, y)"
        raise ValueError(f"{getattr(estimator, 'variant', 'this estimator')} estimates {dimensions}-D poses, and the "
                         f"trials run in {kind}; give a method of that cell (ts-nvae-pose for the full pose).")
    rng = np.random.default_rng(config.seed)
    records = []
    bar = tqdm(range(config.trials), desc=f"trials {getattr(estimator, 'variant', '')}".strip(), unit="trial",
               disable=not progress)
    pose = cell.config.is_full_pose
    for k in bar:
        grasp = GraspPose.sample(rng, config.grasp_offset)
        if pose:  # the grasp's yaw, and the start's, drawn after what the paper's trials draw
            grasp = GraspPose(grasp.offset_x, grasp.offset_y, float(rng.uniform(-1, 1) * cell.config.grasp_yaw))
            goal = cell.insertion_position(grasp)
            start = np.append(goal[:2] + rng.uniform(-config.start_range, config.start_range, size=2),
                              goal[2] + rng.uniform(-config.start_yaw_range, config.start_yaw_range))
        else:
            start = cell.insertion_position(grasp) + rng.uniform(-config.start_range, config.start_range, size=2)
        record = trial(cell, estimator, grasp, start, config.control, noise_seed=(config.seed, k))
        if not keep_paths:
            for key in ("latent_m", "tcp_m"):
                record.pop(key)
        records.append({"trial": k, "grasp_mm": [grasp.offset_x * 1e3, grasp.offset_y * 1e3],
                        **({"grasp_yaw_deg": float(np.degrees(grasp.yaw))} if pose else {}),
                        "start_m": start.tolist(), **record})
        wins = sum(r["success"] for r in records)
        bar.set_postfix_str(f"{wins}/{len(records)} inserted")
    bar.close()
    return {"config": asdict(config), "summary": summarise(records), "trials": records}


def write(report: dict, path: str | os.PathLike) -> Path:
    """Write a :func:`run_trials` report as JSON, atomically."""
    return files.write_json(path, report)


def inserted_from(offsets: np.ndarray, targets: np.ndarray) -> tuple[int, float]:
    """Physics' verdict on TCP targets (N, 2), m from the socket's axis, for grasps of these offsets (N, 2), m:
    (how many inserted, the largest distance of the plug's axis from the socket's at the start, mm)."""
    from tsnvae_lite.sim import Cell, GraspPose

    inserted, worst = 0, 0.0
    with Cell() as cell:
        for offset, target in zip(np.asarray(offsets, float), np.asarray(targets, float).reshape(-1, 2), strict=True):
            cell.reset(GraspPose(*offset), start_xy=cell.socket_position[:2] + target)
            result = cell.insert()
            inserted, worst = inserted + bool(result.success), max(worst, result.error_mm)
    return inserted, worst
