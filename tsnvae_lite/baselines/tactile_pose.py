"""Where the plug sits on the gel, mT_o: the two sensor-pose estimators CFIL's compensation needs.

eq:coordinate_transformation needs mT_o, "the current plug pose relative to the tactile sensor
origin", from one of two estimators: ``CFIL+Template``, template matching of a patch of the expert's
tactile image in the current one (li2014localization; pixels become mm by the "CAD" scale,
:data:`MM_PER_PX`), or ``CFIL+TactileCNN``, a CNN regressing the plug's in-plane pose, trained on
labels a person annotated (:func:`annotate` adds their error). Both give a displacement in the sensor
plane only, so the grasp's closing-axis offset, which the gel sees only as a tilt, is not compensated.
In the full-pose cell both also estimate the plug's yaw: the template among prints of known turns,
the CNN as a third output (:func:`annotate_yaw`).

The sensor frame m (:func:`sensor_in_gripper`): origin where the gel camera's optical axis meets the
gel's free surface, x_m along the image columns, y_m along the rows, z_m into the gel. In this cell
x_m is world +Y and y_m world -Z; a column to the right is the plug 0.375 mm further along world +Y.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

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
                         f"(for a dataset row, pass e.g. "
                         f"dataset.{'tactile[i]' if 'tactile' in name else 'camera[i, t]'}).")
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


@lru_cache(maxsize=1)
def _nominal_plug_in_sensor() -> np.ndarray:
    model = scene.build_model()
    _, bTm, bTo = _frames(model, mujoco.MjData(model), GraspPose(0.0, 0.0))
    return np.linalg.inv(bTm) @ bTo


def turned_pose(nominal: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """``nominal`` (4x4, m), the plug's pose on the gel for the nominal grasp, turned by ``pose``'s yaw (rad) about
    its own z (the plug's insertion axis) and moved to ``pose``'s (x_m mm, y_m mm) in the sensor plane, its depth
    kept."""
    T = np.array(nominal, float)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    T[:3, :3] = T[:3, :3] @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    T[:2, 3] = np.asarray(pose[:2], float) / 1000
    return T


def in_plane_pose(pose: np.ndarray) -> np.ndarray:
    """mT_o as the estimators give it (4x4, m), from (x_m mm, y_m mm) or, in full pose, (x_m mm, y_m mm, yaw rad).

    (x_m, y_m): a translation in the sensor plane, no rotation, no z; only differences of two such
    poses enter the compensation. With a yaw the plug's orientation and depth matter, so they are the
    CAD's for the nominal grasp, turned as :func:`turned_pose` says.
    """
    pose = np.asarray(pose, float).reshape(-1)
    if pose.shape not in ((2,), (3,)):
        raise ValueError(f"sensor pose {pose.tolist()}: give (x_m mm, y_m mm) or (x_m mm, y_m mm, yaw rad).")
    if len(pose) == 3:
        return turned_pose(_nominal_plug_in_sensor(), pose)
    T = np.eye(4)
    T[:2, 3] = pose / 1000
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


# The yaw label: the annotator clicks both ends of the face's 16 mm wide print, each 1 px off as above;
# the line through them is off by sqrt(2) px over the width.
ANNOTATION_SIGMA_DEG = math.degrees(math.sqrt(2) * ANNOTATION_SIGMA_MM / (scene.PLUG_FACE_WIDTH * 1000))


def annotate_yaw(true_rad: np.ndarray, sigma_deg: float = ANNOTATION_SIGMA_DEG, seed: int = 0) -> np.ndarray:
    """Yaw labels (rad): ``true_rad`` plus seeded Gaussian noise of ``sigma_deg``, drawn apart from
    :func:`annotate`'s."""
    if not sigma_deg >= 0:
        raise ValueError(f"sigma_deg={sigma_deg!r}: the annotation error is a standard deviation, "
                         "zero or positive (deg).")
    true_rad = np.asarray(true_rad, float)
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x7AC8]))
    return true_rad + math.radians(sigma_deg) * rng.standard_normal(true_rad.shape)


# ---------------------------------------------------------------- template matching (CFIL+Template)

def ncc_map(template: np.ndarray, image: np.ndarray) -> np.ndarray:
    """Normalised cross-correlation of ``template`` (h, w, C) at every placement in ``image`` (H, W, C).

    (H-h+1, W-w+1) scores in [-1, 1]; 1 is identical up to brightness and contrast.
    """
    centred = _centred_windows(image, template.shape)
    reference = _normalised(template)
    return (centred * reference).mean(axis=(-3, -2, -1)) / np.maximum(centred.std(axis=(-3, -2, -1)), 1e-12)


def ncc_maps(templates: list[np.ndarray], image: np.ndarray) -> np.ndarray:
    """:func:`ncc_map` of several templates of one shape, (K, H-h+1, W-w+1): the windows centred once, for speed."""
    centred = _centred_windows(image, templates[0].shape)
    references = np.stack([_normalised(template) for template in templates])
    products = np.einsum("ijhwc,khwc->kij", centred, references, optimize=True) / references[0].size
    return products / np.maximum(centred.std(axis=(-3, -2, -1)), 1e-12)


def _centred_windows(image: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    windows = np.lib.stride_tricks.sliding_window_view(image.astype(float), shape)[..., 0, :, :, :]
    return windows - windows.mean(axis=(-3, -2, -1), keepdims=True)


def _normalised(template: np.ndarray) -> np.ndarray:
    reference = template.astype(float)
    return (reference - reference.mean()) / max(reference.std(), 1e-12)


def match_template(template: np.ndarray, image: np.ndarray) -> tuple[int, int, float]:
    """Best placement of ``template`` in ``image`` by :func:`ncc_map`: (row, column) of its top-left corner, and
    the score."""
    score = ncc_map(template, image)
    row, col = np.unravel_index(int(np.argmax(score)), score.shape)
    return int(row), int(col), float(score[row, col])


def parabola_offset(left: float, centre: float, right: float) -> float:
    """Where the parabola through three equally spaced scores peaks, in steps from the centre (within ±0.5)."""
    curvature = left - 2 * centre + right
    return float(np.clip(0.5 * (left - right) / curvature, -0.5, 0.5)) if curvature < 0 else 0.0


def subpixel_peak(score: np.ndarray) -> tuple[float, float, float]:
    """(row, column, score) of the maximum, refined by a parabola through it and its neighbours on each axis."""
    row, col = np.unravel_index(int(np.argmax(score)), score.shape)
    refined = [float(row), float(col)]
    if 0 < row < score.shape[0] - 1:
        refined[0] += parabola_offset(score[row - 1, col], score[row, col], score[row + 1, col])
    if 0 < col < score.shape[1] - 1:
        refined[1] += parabola_offset(score[row, col - 1], score[row, col], score[row, col + 1])
    return refined[0], refined[1], float(score[row, col])


@dataclass(frozen=True)
class TemplateConfig:
    """How the template is cut from the expert's tactile image and matched."""

    size: int = 40  # px, square template cut from the centre of the expert's print (a 12 px margin: ±4.5 mm of shift)
    # match (image - no-contact frame); off: worse on the training images (docs/experiments.md#tactile-cnn)
    subtract_background: bool = False
    subpixel: bool = True  # refine the NCC peak by a parabola (else whole pixels, 0.375 mm steps)
    yaw_step_deg: float = 2.0  # deg, full pose: the expert's prints at known turns lie this far apart over ±θ_g
    yaw_subtract_background: bool = True  # full pose: pick the yaw on (image - no-contact frame), where the print's
    #                                       depth gradient stands out (docs/experiments.md#template-yaw)

    def __post_init__(self) -> None:
        if not 8 <= self.size <= TACTILE_SHAPE[0] - 2:
            raise ValueError(f"template size={self.size!r} px: use 8 to {TACTILE_SHAPE[0] - 2} (40 is the default).")
        if not 0.1 <= self.yaw_step_deg <= 10:
            raise ValueError(f"yaw_step_deg={self.yaw_step_deg!r}: use 0.1 to 10 deg (2 is the default).")


class TemplateMatcher:
    """mT_o by template matching (CFIL+Template): a patch of the expert's image found in the current one.

    The patch is cut around the centre of mass of the expert's print (where it differs from the
    no-contact frame). The match's shift in pixels times the CAD scale is the plug's in-plane
    displacement from the expert's; mT_o^EX is the patch's own position. Nothing is learned: lighting
    that depends on where the print lies, and the lens's barrel distortion, are what make it err.

    Full pose (``bank``: the expert's prints at known yaws, evenly spaced): the yaw turns the plug
    about the sensor's y_m, out of the image plane, so turning the template in the image would match
    a turn that never happens; the patch of every print is matched instead (on the images less the
    no-contact frame), the best scores' parabola gives the yaw, and the shift is read between the
    two prints nearest it.
    """

    def __init__(self, expert_image: np.ndarray, background: np.ndarray, config: TemplateConfig = TemplateConfig(),
                 bank: tuple[np.ndarray, np.ndarray] | None = None):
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
        self.bank_yaws, self.bank = None, None
        if bank is not None:
            yaws, images = np.asarray(bank[0], float), np.asarray(bank[1])
            steps = np.diff(yaws)
            if len(yaws) < 3 or len(images) != len(yaws) or not np.allclose(steps, steps[0]) or steps[0] <= 0:
                raise ValueError(f"the template bank needs 3 or more images at evenly rising yaws; got {len(images)} "
                                 f"images at {np.round(np.degrees(yaws), 2).tolist()} deg.")
            self.bank_yaws = yaws
            self.bank = [[self._prepared(check_image(im, "expert tactile image"), subtract)[r:r + config.size,
                                                                                           c:c + config.size]
                          for im in images]
                         for subtract in (config.yaw_subtract_background, config.subtract_background)]

    def _prepared(self, image: np.ndarray, subtract: bool | None = None) -> np.ndarray:
        image = image.astype(float)
        return image - self.background if (self.config.subtract_background if subtract is None else subtract) else image

    def _peak(self, score: np.ndarray) -> tuple[float, float, float]:
        if self.config.subpixel:
            return subpixel_peak(score)
        row, col = np.unravel_index(int(np.argmax(score)), score.shape)
        return float(row), float(col), float(score[row, col])

    def match(self, tactile_image: np.ndarray) -> tuple[float, float, float]:
        """(row, column) of the template's corner in ``tactile_image``, px (sub-pixel), and the NCC score."""
        return self._peak(ncc_map(self.template, self._prepared(check_image(tactile_image))))

    def expert_pose(self) -> np.ndarray:
        """mT_o^EX's in-plane part: the template's centre in the expert image, mm from the image centre (x_m, y_m);
        with a bank, and the expert's yaw, 0 rad."""
        xy = self._to_mm(*self.corner)
        return xy if self.bank is None else np.append(xy, 0.0)

    def pose(self, tactile_image: np.ndarray) -> np.ndarray:
        """mT_o's in-plane part, (x_m mm, y_m mm), where the template's centre lands in ``tactile_image``;
        with a bank, (x_m mm, y_m mm, yaw rad) from the best-matching print."""
        if self.bank is None:
            return self._to_mm(*self.match(tactile_image)[:2])
        image = check_image(tactile_image)
        for_yaw, for_shift = self.bank
        seen = self._prepared(image, self.config.yaw_subtract_background)
        best = ncc_maps(for_yaw, seen).max(axis=(1, 2))
        k = int(np.argmax(best))
        turn = parabola_offset(best[k - 1], best[k], best[k + 1]) if 0 < k < len(best) - 1 else 0.0
        # The print's centre moves with the yaw, so the shift is read from the two prints nearest the yaw found.
        plain = self._prepared(image)
        corner = np.array(self._peak(ncc_map(for_shift[k], plain))[:2])
        if turn:
            neighbour = np.array(self._peak(ncc_map(for_shift[k + int(np.sign(turn))], plain))[:2])
            corner += abs(turn) * (neighbour - corner)
        return np.append(self._to_mm(*corner), self.bank_yaws[k] + turn * (self.bank_yaws[1] - self.bank_yaws[0]))

    def _to_mm(self, row: float, col: float) -> np.ndarray:
        half = (self.config.size - TACTILE_SHAPE[0]) / 2  # corner of a centred template
        return np.array([col - half, row - half]) * MM_PER_PX  # x_m along columns, y_m along rows

    def state(self) -> dict:
        """What a checkpoint keeps (tensors and numbers only)."""
        return {"template_size": self.config.size, "subtract_background": self.config.subtract_background,
                "subpixel": self.config.subpixel}


# ---------------------------------------------------------------- the tactile CNN (CFIL+TactileCNN)

class TactilePoseNet(nn.Module):
    """Tactile image (B, 3, 64, 64) in [0, 1] -> the plug's in-plane pose (x_m, y_m[, yaw]), in label units.

    A spatial soft-argmax encoder (:class:`~tsnvae_lite.models.networks.KeypointEncoder`) and an MLP:
    the print's position is what is asked, and keypoints move linearly with it. A better shallow
    regressor may exist; this is the paper's kind of model (docs/experiments.md#tactile-cnn).
    """

    def __init__(self, keypoints: int = 8, width: int = 16, hidden: int = 32, outputs: int = 2):
        super().__init__()
        from tsnvae_lite.models.networks import MLP, KeypointEncoder

        self.encoder = KeypointEncoder(3, TACTILE_SHAPE[0], keypoints=keypoints, width=width)
        self.head = MLP(self.encoder.features, outputs, hidden, 2)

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
