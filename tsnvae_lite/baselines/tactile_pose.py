"""Where the plug sits on the gel, mT_o: the two sensor-pose estimators CFIL's compensation needs.

eq:coordinate_transformation needs mT_o, "the current plug pose relative to the tactile sensor
origin", from one of two estimators: ``CFIL+Template``, template matching of a patch of the expert's
tactile image in the current one (li2014localization; pixels become mm by the "CAD" scale,
:data:`MM_PER_PX`), or ``CFIL+TactileCNN``, a CNN regressing the plug's in-plane pose, trained on
labels a person annotated (:func:`annotate` adds their error). Both give a displacement in the sensor
plane only, so the grasp's closing-axis offset, which the gel sees only as a tilt, is not compensated.

The sensor frame m (:func:`sensor_in_gripper`): origin where the gel camera's optical axis meets the
gel's free surface, x_m along the image columns, y_m along the rows, z_m into the gel. In this cell
x_m is world +Y and y_m world -Z; a column to the right is the plug 0.375 mm further along world +Y.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from tsnvae_lite.gl import mujoco
from tsnvae_lite.sim import scene
from tsnvae_lite.sim.scene import GraspPose

TACTILE_SHAPE = (64, 64, 3)  # the kit's tactile images, uint8 RGB
MM_PER_PX = scene.GEL_FIELD * 1000 / TACTILE_SHAPE[1]  # "CAD" scale of the sensor: 24 mm over 64 px = 0.375 mm/px

# The sensor frame in the gel camera's frame: MuJoCo cameras look along -z with y up in the image,
# so m = the camera frame turned 180 deg about its x (x_m = columns, y_m = rows down, z_m = view).
_CAMERA_TO_SENSOR = np.diag([1.0, -1.0, -1.0])


def check_image(image, name: str = "tactile_image", shape: tuple[int, ...] = TACTILE_SHAPE) -> np.ndarray:
    """``image`` as a uint8 array of ``shape``, or a ValueError that names the shape and the fix."""
    array = np.asarray(image)
    if array.shape != shape:
        raise ValueError(f"{name} has shape {array.shape}; expected {shape} uint8 RGB, one image as the cell's "
                         f"{'cell.tactile_image()' if 'tactile' in name else 'cell.camera_image()'} returns it "
                         f"(for a dataset row, pass e.g. dataset.{'tactile[i]' if 'tactile' in name else 'camera[i, t]'}).")
    if array.dtype != np.uint8:
        raise ValueError(f"{name} has dtype {array.dtype}; expected uint8 RGB (0..255), as the cell renders it.")
    return array


# ---------------------------------------------------------------- frames from the "CAD" (assets/cell.xml)

def _frames(model, data, grasp: GraspPose) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World poses (4x4) of the gripper (TCP site), the sensor frame and the plug, for ``grasp``."""
    scene.apply_grasp(model, grasp)
    mujoco.mj_forward(model, data)
    tcp = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tcp")
    cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "gel")
    plug = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "plug")
    bTg = np.eye(4)
    bTg[:3, :3], bTg[:3, 3] = data.site_xmat[tcp].reshape(3, 3), data.site_xpos[tcp]
    bTm = np.eye(4)
    bTm[:3, :3] = data.cam_xmat[cam].reshape(3, 3) @ _CAMERA_TO_SENSOR
    bTm[:3, 3] = data.cam_xpos[cam] + scene.GEL_SURFACE_DISTANCE * bTm[:3, 2]  # on the gel's free surface
    bTo = np.eye(4)
    bTo[:3, :3], bTo[:3, 3] = data.xmat[plug].reshape(3, 3), data.xpos[plug]
    return bTg, bTm, bTo


def sensor_in_gripper() -> np.ndarray:
    """gT_m as the CAD gives it: the sensor frame in the gripper (TCP) frame, fingers straight (4x4, m)."""
    model = scene.build_model()
    bTg, bTm, _ = _frames(model, mujoco.MjData(model), GraspPose(0.0, 0.0))
    return np.linalg.inv(bTg) @ bTm


def plug_in_sensor(grasps: np.ndarray) -> np.ndarray:
    """The true in-plane plug position (x_m, y_m) in mm in the (tilted) sensor frame, for each grasp.

    ``grasps`` is (N, 2) or (N, 3) rows of (offset_x m, offset_y m[, tilt]) as in ``eval_grasp``. This is
    what a careful annotator would mark on the image before their own error; the plug frame's origin is
    its tip, off the gel, but only differences between two grasps ever enter the compensation.
    """
    grasps = np.atleast_2d(np.asarray(grasps, float))
    model = scene.build_model()
    data = mujoco.MjData(model)
    out = np.empty((len(grasps), 2))
    for i, row in enumerate(grasps):
        _, bTm, bTo = _frames(model, data, GraspPose(float(row[0]), float(row[1])))
        out[i] = (np.linalg.inv(bTm) @ bTo)[:2, 3] * 1000
    return out


def in_plane_pose(xy_mm: np.ndarray) -> np.ndarray:
    """mT_o as the estimators give it: a translation (x_m, y_m) mm in the sensor plane, no rotation, no z (4x4, m)."""
    T = np.eye(4)
    T[:2, 3] = np.asarray(xy_mm, float).reshape(2) / 1000
    return T


# ---------------------------------------------------------------- the annotation error of the CNN's labels

# A person marks the plug's reference point on each 64 x 64 tactile image by a click. The blurred gel
# print has no crisp corner; rounding to the pixel alone is 1/sqrt(12) = 0.29 px, and judging a soft
# edge by eye adds about as much again in each direction: 1 px (0.375 mm) per axis, independent per image.
ANNOTATION_SIGMA_MM = MM_PER_PX


def annotate(true_mm: np.ndarray, sigma_mm: float = ANNOTATION_SIGMA_MM, seed: int = 0) -> np.ndarray:
    """The labels an annotator would give: ``true_mm`` plus seeded Gaussian noise of ``sigma_mm`` per axis."""
    if not sigma_mm >= 0:
        raise ValueError(f"sigma_mm={sigma_mm!r}: the annotation error is a standard deviation, zero or positive (mm).")
    true_mm = np.asarray(true_mm, float)
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x7AC7]))
    return true_mm + sigma_mm * rng.standard_normal(true_mm.shape)


# ---------------------------------------------------------------- template matching (CFIL+Template)

def ncc_map(template: np.ndarray, image: np.ndarray) -> np.ndarray:
    """Normalised cross-correlation of ``template`` (h, w, C) at every placement in ``image`` (H, W, C).

    (H-h+1, W-w+1) scores in [-1, 1]; 1 is identical up to brightness and contrast.
    """
    windows = np.lib.stride_tricks.sliding_window_view(image.astype(float), template.shape)[..., 0, :, :, :]
    reference = template.astype(float)
    reference = (reference - reference.mean()) / max(reference.std(), 1e-12)
    centred = windows - windows.mean(axis=(-3, -2, -1), keepdims=True)
    return (centred * reference).mean(axis=(-3, -2, -1)) / np.maximum(centred.std(axis=(-3, -2, -1)), 1e-12)


def match_template(template: np.ndarray, image: np.ndarray) -> tuple[int, int, float]:
    """Best placement of ``template`` in ``image`` by :func:`ncc_map`: (row, column) of its top-left corner, and the score."""
    score = ncc_map(template, image)
    row, col = np.unravel_index(int(np.argmax(score)), score.shape)
    return int(row), int(col), float(score[row, col])


def subpixel_peak(score: np.ndarray) -> tuple[float, float, float]:
    """(row, column, score) of the maximum, refined by a parabola through it and its neighbours on each axis."""
    row, col = np.unravel_index(int(np.argmax(score)), score.shape)
    refined = [float(row), float(col)]
    for axis, index in ((0, row), (1, col)):
        if 0 < index < score.shape[axis] - 1:
            pick = (lambda k: score[k, col]) if axis == 0 else (lambda k: score[row, k])
            left, centre, right = pick(index - 1), pick(index), pick(index + 1)
            curvature = left - 2 * centre + right
            if curvature < 0:
                refined[axis] += float(np.clip(0.5 * (left - right) / curvature, -0.5, 0.5))
    return refined[0], refined[1], float(score[row, col])


@dataclass(frozen=True)
class TemplateConfig:
    """How the template is cut from the expert's tactile image and matched."""

    size: int = 40  # px, square template cut from the centre of the expert's print (a 12 px margin: ±4.5 mm of shift)
    subtract_background: bool = False  # match (image - no-contact frame); off: worse on the training images (docs/experiments.md#tactile-cnn)
    subpixel: bool = True  # refine the NCC peak by a parabola (else whole pixels, 0.375 mm steps)

    def __post_init__(self) -> None:
        if not 8 <= self.size <= TACTILE_SHAPE[0] - 2:
            raise ValueError(f"template size={self.size!r} px: use 8 to {TACTILE_SHAPE[0] - 2} (40 is the default).")


class TemplateMatcher:
    """mT_o by template matching (CFIL+Template): a patch of the expert's image found in the current one.

    The patch is cut around the centre of mass of the expert's print (where it differs from the
    no-contact frame). The match's shift in pixels times the CAD scale is the plug's in-plane
    displacement from the expert's; mT_o^EX is the patch's own position. Nothing is learned: lighting
    that depends on where the print lies, and the lens's barrel distortion, are what make it err.
    """

    def __init__(self, expert_image: np.ndarray, background: np.ndarray, config: TemplateConfig = TemplateConfig()):
        self.config = config
        self.background = check_image(background, "background").astype(float)
        expert = self._prepared(check_image(expert_image, "expert tactile image"))
        contact = np.abs(check_image(expert_image, "expert tactile image").astype(float) - self.background).sum(-1)
        weight = np.where(contact > np.percentile(contact, 75), contact, 0.0)
        rows, cols = np.indices(contact.shape)
        centre = (float((rows * weight).sum() / weight.sum()), float((cols * weight).sum() / weight.sum()))
        limit = TACTILE_SHAPE[0] - config.size
        self.corner = tuple(int(np.clip(round(c - config.size / 2), 0, limit)) for c in centre)  # (row, col), px
        r, c = self.corner
        self.template = expert[r:r + config.size, c:c + config.size]

    def _prepared(self, image: np.ndarray) -> np.ndarray:
        image = image.astype(float)
        return image - self.background if self.config.subtract_background else image

    def match(self, tactile_image: np.ndarray) -> tuple[float, float, float]:
        """(row, column) of the template's corner in ``tactile_image``, px (sub-pixel), and the NCC score."""
        image = self._prepared(check_image(tactile_image))
        if self.config.subpixel:
            return subpixel_peak(ncc_map(self.template, image))
        row, col, score = match_template(self.template, image)
        return float(row), float(col), score

    def expert_pose_mm(self) -> np.ndarray:
        """mT_o^EX's in-plane part: the template's centre in the expert image, mm from the image centre (x_m, y_m)."""
        return self._to_mm(*self.corner)

    def pose_mm(self, tactile_image: np.ndarray) -> np.ndarray:
        """mT_o's in-plane part, (x_m, y_m) mm: where the template's centre lands in ``tactile_image``."""
        row, col, _ = self.match(tactile_image)
        return self._to_mm(row, col)

    def _to_mm(self, row: float, col: float) -> np.ndarray:
        half = (self.config.size - TACTILE_SHAPE[0]) / 2  # corner of a centred template
        return np.array([col - half, row - half]) * MM_PER_PX  # x_m along columns, y_m along rows

    def state(self) -> dict:
        """What a checkpoint keeps (tensors and numbers only)."""
        return {"template_size": self.config.size, "subtract_background": self.config.subtract_background,
                "subpixel": self.config.subpixel}


# ---------------------------------------------------------------- the tactile CNN (CFIL+TactileCNN)

class TactilePoseNet(nn.Module):
    """Tactile image (B, 3, 64, 64) in [0, 1] -> the plug's in-plane pose (x_m, y_m), in units of ``scale_mm``.

    A spatial soft-argmax encoder (:class:`~tsnvae_lite.models.networks.KeypointEncoder`) and an MLP:
    the print's position is what is asked, and keypoints move linearly with it. A better shallow
    regressor may exist; this is the paper's kind of model (docs/experiments.md#tactile-cnn).
    """

    def __init__(self, keypoints: int = 8, width: int = 16, hidden: int = 32):
        super().__init__()
        from tsnvae_lite.models.networks import MLP, KeypointEncoder

        self.encoder = KeypointEncoder(3, TACTILE_SHAPE[0], keypoints=keypoints, width=width)
        self.head = MLP(self.encoder.features, 2, hidden, 2)

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        return self.head(self.encoder(image))


def to_tensor(images: np.ndarray) -> torch.Tensor:
    """uint8 (..., H, W, 3) images -> float (B, 3, H, W) in [0, 1]."""
    array = np.asarray(images)
    return torch.as_tensor(array.reshape(-1, *array.shape[-3:])).permute(0, 3, 1, 2).float().div_(255.0)


def rotation(rx: float, ry: float, rz: float) -> np.ndarray:
    """A 3x3 rotation, x then y then z about the fixed axes (rad)."""
    cx, sx, cy, sy, cz, sz = math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry), math.cos(rz), math.sin(rz)
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx
