"""CFIL and its two grasp-compensated instances, the baselines of the paper's Table I.

    from tsnvae_lite.baselines import cfil
    result = cfil.train("cfil-template", dataset, "runs/cfil-template", validation=val)
    estimator = cfil.load("runs/cfil-template")      # .position(camera) and .goal(tactile), metres

**cfil** (coarse-to-fine imitation learning, Johns 2021): a CNN regresses the bottleneck pose
relative to the current pose from the wrist-camera image, trained self-supervised on the random-walk
data. **cfil-template** and **cfil-tactilecnn** add the paper's compensation on the same network,
eq:calc_bTo and eq:coordinate_transformation, with the plug's pose on the gel mT_o from template
matching or a tactile CNN (:mod:`tsnvae_lite.baselines.tactile_pose`); :class:`CFILEstimator` says
how, and where each loses accuracy. Trained on full-pose data (``collect --full-pose``) every
estimate gains the yaw: the coarse CNN regresses the relative turn, the sensor pose gains the plug's
yaw, and the compensation carries the rotation. Checkpoints load with ``torch.load(weights_only=True)``.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from tsnvae_lite import checkpoints, control, files, limits, methods, settings
from tsnvae_lite.baselines import compensation
from tsnvae_lite.baselines import tactile_pose as tp
from tsnvae_lite.checkpoints import CHECKPOINT
from tsnvae_lite.models.networks import MLP, KeypointEncoder, in_chunks
from tsnvae_lite.sim.cell import tool_yaw

VARIANTS = methods.CFIL_METHODS
METRICS = checkpoints.METRICS
FORMAT = "tsnvae-lite/cfil-checkpoint"
FORMAT_VERSION = 1
CAMERA_SHAPE = (64, 64, 3)
NEAR_BOTTLENECK = 0.005  # m: the coarse error is also reported for frames this close to the bottleneck


def check_variant(variant: str) -> str:
    return methods.get(variant, methods.CFIL).name


@dataclass(frozen=True)
class MountingError:
    """How the real sensor sits otherwise than the CAD says: gT_m^CAD = gT_m^true · δT, δT drawn once.

    A fixed property of the robot, so it has its own seed (not the training seed). Realistic for a
    sensor on a 3D-printed finger adapter: a couple of degrees and half a millimetre.

    Why the translation part does not matter and the rotation does: with mT_o^EX = Trans(t_EX) and
    mT_o = Trans(t), eq:calc_bTo and eq:coordinate_transformation give
    bT_g = bT_g^CF · gT_m · Trans(t_EX - t) · gT_m^-1. Put gT_m^CAD = gT_m · δT in it:
    δT · Trans(d) · δT^-1 = Trans(δR d), so δT's translation cancels and its rotation δR turns the
    correction d. A turn about the sensor's y_m (world vertical) moves part of a world-Y correction
    into world X, about θ·d (2 deg on a 3 mm correction: 0.1 mm). Translation errors would stop
    cancelling only if the plug also turned in the sensor plane, which these grasps never do.
    """

    rotation_sigma_deg: float = 2.0  # deg, per axis of the sensor frame
    translation_sigma_mm: float = 0.5  # mm, per axis (cancels, see above; kept so that it is shown to)
    seed: int = 2022  # the robot's: one fixed draw (its turn about y_m leaks a world-Y correction into X)

    def transform(self) -> np.ndarray:
        """δT (4x4, m): the draw."""
        rng = np.random.default_rng(self.seed)
        angles = np.radians(self.rotation_sigma_deg) * rng.standard_normal(3)
        T = np.eye(4)
        T[:3, :3] = tp.rotation(*angles)
        T[:3, 3] = self.translation_sigma_mm / 1000 * rng.standard_normal(3)
        return T


@dataclass(frozen=True)
class CFILConfig:
    """Everything that fixes a CFIL run besides the variant, data and seed (units in the comments).

    The step counts, not the time, fix the result: ``train(seconds=...)`` only caps the wall time
    (a run cut short says so in its result), so the same seed gives the same weights.
    """

    # coarse network: camera image -> bottleneck pose relative to the current pose
    coarse_steps: int = 2000  # Adam steps (about 90 s on one idle CPU thread)
    coarse_batch: int = 32  # images a step
    coarse_lr: float = 1e-3  # Adam's step size, cosine-decayed to 0 over coarse_steps
    coarse_keypoints: int = 16  # soft-argmax keypoints of the KeypointEncoder
    coarse_hidden: int = 64  # units of the MLP's two hidden layers
    label_scale: float = 0.01  # m per network output unit
    yaw_label_scale: float = 0.1  # rad per output unit, full pose (coarse and tactile CNN): the walks' ±0.4 rad in ±4
    # tactile CNN (cfil-tactilecnn): tactile image -> the plug's in-plane pose in the sensor frame
    tactile_steps: int = 600  # full-batch Adam steps on the labelled images
    tactile_lr: float = 3e-3  # cosine-decayed
    tactile_weight_decay: float = 1e-4  # AdamW: 30 noisy labels
    annotation_sigma_mm: float = tp.ANNOTATION_SIGMA_MM  # mm per axis, the annotator's error (tactile_pose.py)
    annotation_sigma_deg: float = tp.ANNOTATION_SIGMA_DEG  # deg, full pose: the annotator's yaw error (1.9 deg)
    # template matching (cfil-template)
    template: tp.TemplateConfig = field(default_factory=tp.TemplateConfig)
    # gT_m (both compensated variants: the same robot, the same CAD)
    mounting: MountingError = field(default_factory=MountingError)
    mounting_error: bool = True  # False: gT_m is exact (to measure what the error costs)

    def __post_init__(self) -> None:
        for name in ("coarse_steps", "coarse_batch", "coarse_keypoints", "coarse_hidden"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name}={getattr(self, name)!r}: it must be at least 1.")
        if self.tactile_steps < 0:
            raise ValueError(f"tactile_steps={self.tactile_steps!r}: zero or more.")
        for name in ("coarse_lr", "tactile_lr", "label_scale", "yaw_label_scale"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}={getattr(self, name)!r}: it must be positive.")
        if self.annotation_sigma_mm < 0 or self.annotation_sigma_deg < 0 or self.tactile_weight_decay < 0:
            raise ValueError("annotation_sigma_mm, annotation_sigma_deg and tactile_weight_decay must be zero "
                             "or positive.")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, values: dict, source: str = "CFIL settings") -> "CFILConfig":
        return settings.from_dict(cls, values, source)


# ---------------------------------------------------------------- the expert demonstration

@dataclass
class Demonstration:
    """What the one expert demonstration leaves: the bottleneck pose and the tactile image there."""

    bottleneck: np.ndarray  # bT_g^CF, 4x4 m: the TCP pose at the expert's insertion position
    tactile: np.ndarray  # (64, 64, 3) uint8, the expert's tactile image (for mT_o^EX)
    background: np.ndarray  # (64, 64, 3) uint8, the gel with nothing pressed on it (same sensor)
    full_pose: bool = False  # the full-pose cell: poses are (x, y, yaw)
    bank_yaws: np.ndarray | None = None  # (K,) rad, full pose: the known turns of the expert's prints below
    bank: np.ndarray | None = None  # (K, 64, 64, 3) uint8: the expert grasp's print at each of those yaws

    @property
    def pose(self) -> np.ndarray:
        """The bottleneck as the controller counts poses: (x, y) m, or (x, y, yaw) m, m, rad."""
        xy = self.bottleneck[:2, 3].astype(float)
        return np.append(xy, tool_yaw(self.bottleneck)) if self.full_pose else xy


def demonstrate(cell=None, cell_config=None, yaw_step_deg: float = tp.TemplateConfig.yaw_step_deg) -> Demonstration:
    """Record the expert demonstration: grasp GraspPose(0, 0), stand at its insertion position.

    The bottleneck is read from the arm (its forward kinematics at the end of the demonstration), as
    CFIL does, not from the socket's position. In the full-pose cell the expert also presses the
    plug turned by known yaws, ``yaw_step_deg`` apart over ±θ_g (a jig), for template matching.
    Each tactile reading's noise is seeded afresh, the expert's with the cell's seed (the draw a new
    cell makes first), so a demonstration on a cell that sensed before is the same as on a new one.
    """
    from tsnvae_lite.sim import Cell, CellConfig, GraspPose

    own = cell is None
    cell = cell or Cell(cell_config or CellConfig())
    try:
        grasp = GraspPose(0.0, 0.0)
        cell.reset(grasp, cell.insertion_position(grasp), noise_seed=cell.config.seed)
        bottleneck = np.eye(4)
        bottleneck[:3, :3], bottleneck[:3, 3] = cell.tcp_rotation(), cell.tcp_position()
        demonstration = Demonstration(bottleneck, cell.tactile_image(), cell.sensor.background())
        if cell.config.is_full_pose:
            limit = cell.config.grasp_yaw
            yaws = np.linspace(-limit, limit, int(round(2 * np.degrees(limit) / yaw_step_deg)) + 1)
            bank = []
            for k, yaw in enumerate(yaws):
                turned = GraspPose(0.0, 0.0, float(yaw))
                cell.reset(turned, cell.insertion_position(turned), noise_seed=(2022, k))
                bank.append(cell.tactile_image())
            demonstration.full_pose, demonstration.bank_yaws, demonstration.bank = True, yaws, np.stack(bank)
        return demonstration
    finally:
        if own:
            cell.close()


def _cell_config_of(dataset):
    from tsnvae_lite.sim import CellConfig

    saved = (getattr(dataset, "meta", None) or {}).get("config") or {}
    return settings.from_dict(CellConfig, saved, "the data file's cell settings")


# ---------------------------------------------------------------- networks

class CoarseNet(nn.Module):
    """Camera image (B, 3, 64, 64) in [0, 1] -> the bottleneck's pose relative to the TCP, in label units.

    A spatial soft-argmax encoder: it generalises across positions from 30 random walks, where a
    flattened conv map ties position to pixels (networks.py).
    """

    def __init__(self, keypoints: int = 16, hidden: int = 64, outputs: int = 2):
        super().__init__()
        self.encoder = KeypointEncoder(3, CAMERA_SHAPE[0], keypoints=keypoints)
        self.head = MLP(self.encoder.features, outputs, hidden, 2)

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        return self.head(self.encoder(image))


def _cosine(lr: float, step: int, steps: int) -> float:
    return lr * 0.5 * (1 + np.cos(np.pi * step / max(steps, 1)))


def _predict(net: nn.Module, images: np.ndarray) -> np.ndarray:
    return in_chunks(lambda chunk: net(tp.to_tensor(chunk)), images).numpy()


# ---------------------------------------------------------------- the estimator

class CFILEstimator:
    """A trained CFIL variant as the controller's Estimator: ``position(camera)``, ``goal(tactile)``, metres.

    The CNN trains on images labelled by the robot's own pose (``eval_position``: the arm's forward
    kinematics, which CFIL may use; the world models never see it). The bottleneck is the end of one
    expert demonstration with the expert grasp ``GraspPose(0, 0)``, where the expert's tactile image
    mT_o^EX is also recorded. ``position(camera)`` is the bottleneck minus the regressed relative move,
    so goal minus position *is* that move; naive CFIL's ``goal`` is the bottleneck bT_g^CF, blind to
    the grasp. The trials re-query the CNN each control step (a closed-loop coarse stage, its strongest
    form); ``cell.insert()``'s straight descent is the fine stage. The compensated variants compute

        bT_o = bT_g^CF  gT_m  mT_o^EX                    (eq:calc_bTo)
        bT_g = bT_o  (mT_o)^-1  (gT_m)^-1                (eq:coordinate_transformation)

    and lose accuracy for the paper's three reasons, each present here and measured by :func:`evaluate`:
    the tactile CNN's labels carry an annotator's error (``annotation_sigma_mm``); gT_m comes from the
    CAD while the sensor is mounted slightly otherwise (:class:`MountingError`); and mT_o is a
    displacement in the sensor plane only, so the closing-axis offset (world X), which the gel sees
    only as a tilt of the plug, stays uncompensated. In full pose that offset also turns with the
    yaw, so it leaks into Y by about offset_x · sin(yaw).
    """

    def __init__(self, variant: str, config: CFILConfig, coarse: CoarseNet, demonstration: Demonstration,
                 tactile_net: tp.TactilePoseNet | None = None, tactile_scale: np.ndarray | float = 1.0):
        self.variant = check_variant(variant)
        self.config = config
        self.coarse = coarse.eval()
        self.demonstration = demonstration
        self.dimensions = 3 if demonstration.full_pose else 2  # (x, y[, yaw])
        self.bottleneck = np.asarray(demonstration.bottleneck, float)  # bT_g^CF
        self.gTm_true = tp.sensor_in_gripper()
        # The gT_m the method uses: the CAD's, i.e. the true mounting seen through the mounting error.
        self.gTm = self.gTm_true @ config.mounting.transform() if config.mounting_error else self.gTm_true
        self.tactile_net = None if tactile_net is None else tactile_net.eval()
        self.tactile_scale = np.asarray(tactile_scale, float)  # units of the tactile CNN's outputs (mm, mm[, rad])
        bank = (demonstration.bank_yaws, demonstration.bank) if demonstration.full_pose else None
        self.matcher = (tp.TemplateMatcher(demonstration.tactile, demonstration.background, config.template, bank)
                        if variant == "cfil-template" else None)
        self.expert_pose = None if variant == "cfil" else self.sensor_pose(demonstration.tactile)  # mT_o^EX

    def relative(self, camera_image: np.ndarray) -> np.ndarray:
        """The CNN's bottleneck pose relative to the current one, (2,) m, or (3,) m, m, rad (what the coarse stage
        moves by)."""
        image = tp.check_image(camera_image, "camera_image", CAMERA_SHAPE)
        return _predict(self.coarse, image[None])[0].astype(float) * _label_units(self.config, self.dimensions)

    def position(self, camera_image: np.ndarray) -> np.ndarray:
        """x_t, (2,) m or (3,) m, m, rad: the robot pose the CNN reads, bT_g^CF minus the regressed relative move."""
        return self.demonstration.pose - self.relative(camera_image)

    def sensor_pose(self, tactile_image: np.ndarray) -> np.ndarray:
        """mT_o's in-plane part (x_m mm, y_m mm[, yaw rad]) by this variant's estimator (naive CFIL has none)."""
        image = tp.check_image(tactile_image)
        if self.variant == "cfil-template":
            return self.matcher.pose(image)
        if self.variant == "cfil-tactilecnn":
            return _predict(self.tactile_net, image[None])[0].astype(float) * self.tactile_scale
        raise ValueError("naive cfil estimates no sensor pose; use cfil-template or cfil-tactilecnn.")

    def goal_from_sensor_pose(self, pose: np.ndarray, gTm: np.ndarray | None = None) -> np.ndarray:
        """bT_g's XY (m), and its yaw (rad) in full pose, by eq:calc_bTo and eq:coordinate_transformation."""
        gTm = self.gTm if gTm is None else gTm
        bTg = compensation.compensated_goal(self.bottleneck, gTm, tp.in_plane_pose(self.expert_pose),
                                            tp.in_plane_pose(pose))
        return np.append(bTg[:2, 3], tool_yaw(bTg)) if self.dimensions == 3 else bTg[:2, 3].copy()

    def goal(self, tactile_image: np.ndarray) -> np.ndarray:
        """x_g, (2,) m or (3,): bT_g^CF for naive CFIL (the tactile image is ignored), else the compensated goal."""
        image = tp.check_image(tactile_image)
        if self.variant == "cfil":
            return self.demonstration.pose
        return self.goal_from_sensor_pose(self.sensor_pose(image))

    def __repr__(self) -> str:
        return f"CFILEstimator({self.variant!r}, bottleneck {np.round(self.bottleneck[:2, 3], 4)} m)"


# ---------------------------------------------------------------- training

def _label_units(config: CFILConfig, dimensions: int) -> np.ndarray:
    """What one network output is worth on each axis: (m, m[, rad])."""
    return np.array([config.label_scale] * 2 + [config.yaw_label_scale] * (dimensions - 2))


def _check_dataset(dataset) -> None:
    for key in ("camera", "tactile", "eval_position", "eval_grasp"):
        if not hasattr(dataset, key):
            raise ValueError(f"the dataset has no {key!r}; pass a tsnvae_lite.data.Dataset (data.load(path)).")
    camera, tactile = np.asarray(dataset.camera), np.asarray(dataset.tactile)
    if camera.ndim != 5 or camera.shape[2:] != CAMERA_SHAPE or camera.dtype != np.uint8:
        raise ValueError(f"dataset.camera has shape {camera.shape} {camera.dtype}; CFIL needs (N, H+1) {CAMERA_SHAPE} "
                         f"uint8 images (collect with the default camera_resolution=64).")
    if tactile.shape[1:] != tp.TACTILE_SHAPE or tactile.dtype != np.uint8:
        raise ValueError(f"dataset.tactile has shape {tactile.shape} {tactile.dtype}; CFIL's tactile estimators need "
                         f"(N,) {tp.TACTILE_SHAPE} uint8 RGB images (the kit's default tactile data).")


def _train_coarse(config: CFILConfig, dataset, bottleneck: np.ndarray, seed: int, deadline: float,
                  progress: bool) -> tuple[CoarseNet, int]:
    torch.manual_seed(seed)
    dimensions = len(bottleneck)
    net = CoarseNet(config.coarse_keypoints, config.coarse_hidden, dimensions)
    images = tp.to_tensor(dataset.camera)
    # the bottleneck from the robot's own pose
    relative = bottleneck - np.asarray(dataset.eval_position).reshape(-1, dimensions)
    if dimensions == 3:
        relative[:, 2] = control.wrapped(relative[:, 2])
    labels = torch.as_tensor(relative / _label_units(config, dimensions), dtype=torch.float32)
    optimizer = torch.optim.Adam(net.parameters(), lr=config.coarse_lr)
    generator = torch.Generator().manual_seed(seed)
    net.train()
    step = 0
    while step < config.coarse_steps and time.perf_counter() < deadline:
        for group in optimizer.param_groups:
            group["lr"] = _cosine(config.coarse_lr, step, config.coarse_steps)
        index = torch.randint(0, len(images), (config.coarse_batch,), generator=generator)
        loss = ((net(images[index]) - labels[index]) ** 2).mean()
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        step += 1
        if progress and (step % 250 == 0 or step == config.coarse_steps):
            print(f"  coarse step {step}/{config.coarse_steps}: train RMS {float(loss.detach().sqrt()):.3f} "
                  f"label units ({config.label_scale * 1000:g} mm each)", flush=True)
    return net.eval(), step


def tactile_labels(dataset, config: CFILConfig, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(true, annotated) in-plane plug poses (N, 2) mm for the dataset's tactile images; full pose (N, 3) with the
    yaw, rad."""
    grasps = np.asarray(dataset.eval_grasp)
    true = tp.plug_in_sensor(grasps)
    annotated = tp.annotate(true, config.annotation_sigma_mm, seed)
    if grasps.shape[1] == 4:  # (offset_x, offset_y, tilt, yaw)
        true = np.c_[true, grasps[:, 3]]
        annotated = np.c_[annotated, tp.annotate_yaw(grasps[:, 3], config.annotation_sigma_deg, seed)]
    return true, annotated


def _train_tactile(config: CFILConfig, dataset, seed: int, deadline: float,
                   progress: bool) -> tuple[tp.TactilePoseNet, np.ndarray, int]:
    _, labels = tactile_labels(dataset, config, seed)
    centre = labels.mean(axis=0)
    scale = np.array([1.0, 1.0, config.yaw_label_scale][:labels.shape[1]])  # mm, mm[, rad] an output: of order 1
    torch.manual_seed(seed + 1)
    net = tp.TactilePoseNet(outputs=labels.shape[1])
    images = tp.to_tensor(dataset.tactile)
    with torch.no_grad():  # start from the mean label, so the fit only has to find the variation
        net.head.net[-1].bias.copy_(torch.as_tensor(centre / scale, dtype=torch.float32))
    target = torch.as_tensor(labels / scale, dtype=torch.float32)
    optimizer = torch.optim.AdamW(net.parameters(), lr=config.tactile_lr, weight_decay=config.tactile_weight_decay)
    net.train()
    step = 0
    while step < config.tactile_steps and time.perf_counter() < deadline:
        for group in optimizer.param_groups:
            group["lr"] = _cosine(config.tactile_lr, step, config.tactile_steps)
        loss = ((net(images) - target) ** 2).mean()
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        step += 1
    if progress:
        print(f"  tactile CNN: {step} steps, train RMS {float(loss.detach().sqrt()) if step else float('nan'):.3f} "
              f"label units (mm) against labels with {config.annotation_sigma_mm:.3f} mm annotation error", flush=True)
    return net.eval(), scale, step


def _state(variant: str, config: CFILConfig, seed: int, estimator: CFILEstimator, extra: dict) -> dict:
    demo = estimator.demonstration
    return {"format": FORMAT, "format_version": FORMAT_VERSION, "variant": variant, "config": config.to_dict(),
            "seed": seed, "coarse": estimator.coarse.state_dict(),
            "tactile": {} if estimator.tactile_net is None else estimator.tactile_net.state_dict(),
            "tactile_scale": torch.as_tensor(estimator.tactile_scale, dtype=torch.float64),
            "bottleneck": torch.as_tensor(demo.bottleneck, dtype=torch.float64),
            "expert_tactile": torch.as_tensor(demo.tactile), "background": torch.as_tensor(demo.background),
            "full_pose": demo.full_pose,
            **({"bank_yaws": torch.as_tensor(demo.bank_yaws), "bank": torch.as_tensor(demo.bank)}
               if demo.full_pose else {}),
            **extra}


def train(variant: str, dataset, out: str | Path, seconds: float = 120.0, seed: int = 0, progress: bool = True,
          validation=None, config: CFILConfig | None = None, cell=None) -> dict:
    """Train ``variant`` on ``dataset`` into folder ``out`` (OUT/checkpoint.pt, OUT/metrics.json); returns the result.

    Uses the camera images, the tactile images and the robot's own poses (``eval_position``) and, for
    cfil-tactilecnn, annotated plug poses (the true ones from ``eval_grasp`` plus the annotator's
    error). ``seconds`` caps the wall time of the training; the step counts of ``config`` fix the
    result, so the same seed gives the same weights unless the cap cut the run short (the result's
    ``stopped_by_time_limit``). ``cell`` (optional) is the cell to record the demonstration on.
    With ``validation``, metrics.json gets the coarse regression's RMSE per axis, the sensor-pose error
    and the goal error, in mm (see :func:`evaluate`).
    """
    check_variant(variant)
    limits.check_seed(seed)
    config = config or CFILConfig()
    if not seconds > 0:
        raise ValueError(f"seconds={seconds!r}: the training time cap must be positive.")
    _check_dataset(dataset)
    if validation is not None:
        _check_dataset(validation)
    out = Path(out)
    checkpoints.claim(out, variant)
    started = time.perf_counter()
    deadline = started + seconds
    demo = demonstrate(cell, None if cell is not None else _cell_config_of(dataset), config.template.yaw_step_deg)
    if demo.full_pose != (np.asarray(dataset.eval_position).shape[-1] == 3):
        raise ValueError(f"the demonstration's cell is {'full-pose' if demo.full_pose else 'the paper’s'} and the data "
                         f"are {np.asarray(dataset.eval_position).shape[-1]}-D; record both in the same cell.")
    if progress:
        print(f"{variant}: bottleneck bT_g^CF at {np.round(demo.bottleneck[:2, 3] * 1000, 2)} mm; training", flush=True)
    tactile_net, tactile_scale, tactile_steps = None, np.ones(demo.pose.size), 0
    if variant == "cfil-tactilecnn":
        tactile_net, tactile_scale, tactile_steps = _train_tactile(config, dataset, seed, deadline, progress)
    coarse, coarse_steps = _train_coarse(config, dataset, demo.pose, seed, deadline, progress)
    train_seconds = time.perf_counter() - started
    estimator = CFILEstimator(variant, config, coarse, demo, tactile_net, tactile_scale)
    stopped = coarse_steps < config.coarse_steps or (variant == "cfil-tactilecnn"
                                                     and tactile_steps < config.tactile_steps)
    result = {"variant": variant, "seed": seed, "coarse_steps": coarse_steps, "tactile_steps": tactile_steps,
              "train_seconds": round(train_seconds, 3), "stopped_by_time_limit": bool(stopped),
              "bottleneck_mm": [round(float(v) * 1000, 3) for v in demo.bottleneck[:2, 3]],
              "mounting_error": config.mounting_error}
    out.mkdir(parents=True, exist_ok=True)
    checkpoints.write(out / CHECKPOINT, _state(variant, config, seed, estimator, {"result": dict(result)}))
    if validation is not None:
        result.update(evaluate(estimator, validation))
        files.write_json(out / METRICS, result)
    else:
        checkpoints.mark_stale(out, "measured on an earlier training; train again with --val to measure this one")
    if progress and stopped:
        print(f"  stopped by the {seconds:.0f} s cap before the configured steps: "
              "the weights depend on the machine's speed.")
    return result


# ---------------------------------------------------------------- loading

def read_checkpoint(path: str | Path) -> dict:
    """A CFIL checkpoint's contents (a file or a run folder), loaded without pickle, its format checked."""
    return checkpoints.read(path, FORMAT, FORMAT_VERSION,
                            fix="train one with `python -m tsnvae_lite train --variant cfil-template --out FOLDER`")


def load(path: str | Path) -> CFILEstimator:
    """The estimator of a CFIL checkpoint (or of a folder holding OUT/checkpoint.pt)."""
    state = read_checkpoint(path)
    variant = check_variant(state["variant"])
    config = CFILConfig.from_dict(state["config"], f"{checkpoints.locate(path)}: CFIL settings")
    full_pose = bool(state.get("full_pose", False))
    dimensions = 3 if full_pose else 2
    coarse = CoarseNet(config.coarse_keypoints, config.coarse_hidden, dimensions)
    coarse.load_state_dict(state["coarse"])
    tactile_net = None
    if variant == "cfil-tactilecnn":
        tactile_net = tp.TactilePoseNet(outputs=dimensions)
        tactile_net.load_state_dict(state["tactile"])
    demo = Demonstration(state["bottleneck"].numpy(), state["expert_tactile"].numpy(), state["background"].numpy(),
                         full_pose, *((state["bank_yaws"].numpy(), state["bank"].numpy()) if full_pose else ()))
    scale = state["tactile_scale"].numpy() if "tactile_scale" in state else np.full(2, float(state["tactile_scale_mm"]))
    return CFILEstimator(variant, config, coarse, demo, tactile_net, scale)


def estimator(checkpoint: str | Path, goal_data=None) -> CFILEstimator:
    """The estimator of a CFIL run (:data:`tsnvae_lite.methods.LOADERS`); CFIL needs no goal image."""
    return load(checkpoint)


# ---------------------------------------------------------------- measuring

def _rmse(name: str, error: np.ndarray, suffix: str = "") -> dict:
    """{NAME_rmse{SUFFIX}_mm: [X, Y] mm} of (n, 2) errors in m; of (n, 3) (m, m, rad) also NAME_yaw_rmse{SUFFIX}_deg."""
    rms = np.sqrt(np.mean(np.square(error), axis=0))
    out = {f"{name}_rmse{suffix}_mm": [round(float(v), 4) for v in rms[:2] * 1000]}
    if len(rms) == 3:
        out[f"{name}_yaw_rmse{suffix}_deg"] = round(float(np.degrees(rms[2])), 4)
    return out


def evaluate(estimator: CFILEstimator, dataset) -> dict:
    """What each part of the method gets wrong on ``dataset`` (its ``eval_`` ground truth), RMSE per axis in mm.

    * ``coarse_rmse_mm``: the CNN's robot pose against the true TCP, all frames; ``coarse_near_rmse_mm``
      for frames within 5 mm of the bottleneck, where the controller ends.
    * ``sensor_pose_rmse_mm``: mT_o relative to mT_o^EX, against the true in-plane displacement (x_m, y_m).
    * ``goal_rmse_mm``: goal(tactile) against the true insertion position for the episode's grasp (X, Y);
      ``goal_rmse_exact_gTm_mm``: the same with the true gT_m (what the mounting error costs);
      ``goal_rmse_true_sensor_pose_mm``: with the true in-plane pose and true gT_m: what is left is the
      uncompensated closing-axis offset (reason 3).

    Full pose: each of these gains a ``*_yaw_rmse_deg`` beside it, for the yaw.
    """
    pose = estimator.dimensions == 3
    position = np.asarray(dataset.eval_position)
    if position.shape[-1] != estimator.dimensions:
        raise ValueError(f"{estimator.variant} was trained on {estimator.dimensions}-D poses and these data are "
                         f"{position.shape[-1]}-D; evaluate it on data of its own cell.")
    bottleneck = estimator.demonstration.pose
    units = _label_units(estimator.config, estimator.dimensions)
    predicted = bottleneck - _predict(estimator.coarse, dataset.camera).reshape(position.shape) * units
    error = control.pose_error(predicted, position).reshape(-1, estimator.dimensions)
    near = np.linalg.norm(position.reshape(-1, estimator.dimensions)[:, :2] - bottleneck[:2], axis=1) < NEAR_BOTTLENECK
    insertion = np.asarray(dataset.eval_insertion_position)
    result = {"validation_episodes": int(position.shape[0]), **_rmse("coarse", error),
              **(_rmse("coarse_near", error[near]) if near.any() else {"coarse_near_rmse_mm": None}),
              "coarse_near_frames": int(near.sum())}
    if estimator.variant == "cfil":
        result |= _rmse("goal", control.pose_error(np.array([estimator.goal(image) for image in dataset.tactile]),
                                                   insertion))
    else:
        seen = np.array([estimator.sensor_pose(image) for image in dataset.tactile])  # once: template matching is slow
        goals = np.array([estimator.goal_from_sensor_pose(p) for p in seen])
        result |= _rmse("goal", control.pose_error(goals, insertion))
        grasps = np.asarray(dataset.eval_grasp)
        true = tp.plug_in_sensor(grasps) - tp.plug_in_sensor([[0.0, 0.0]])[0]
        if pose:
            true = np.c_[true, grasps[:, 3]]
        estimated = seen - estimator.expert_pose
        in_metres = estimated - true
        in_metres[:, :2] /= 1000
        result |= _rmse("sensor_pose", in_metres)
        exact = np.array([estimator.goal_from_sensor_pose(p, estimator.gTm_true)
                          for p in estimated + estimator.expert_pose])
        result |= _rmse("goal", control.pose_error(exact, insertion), "_exact_gTm")
        ideal = np.array([estimator.goal_from_sensor_pose(p, estimator.gTm_true) for p in true + estimator.expert_pose])
        result |= _rmse("goal", control.pose_error(ideal, insertion), "_true_sensor_pose")
    return result
