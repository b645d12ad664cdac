"""The cell's MuJoCo model: ``assets/cell.xml`` plus textures generated here, and the grasp.

Textures are drawn with numpy from a fixed seed (nothing is downloaded, and every build of the
scene is identical). They exist because the wrist camera must localise the hub to a fraction of
a millimetre from 64x64 pixels: over a plain bench the hub's seven identical ports make X
ambiguous once its ends leave the view (``shared/notes/anchors.md``), so the bench board carries
a wood grain that never repeats, and the hub a printed label and one LED.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from tsnvae_lite import paths
from tsnvae_lite.gl import mujoco

SCENE_XML = paths.ASSETS / "cell.xml"

# Geom groups (see assets/cell.xml): what each camera draws.
GROUP_WORLD, GROUP_GEL, GROUP_HOUSING, GROUP_PLUG = 0, 1, 2, 3

# Gripper geometry from assets/cell.xml, in metres, flange frame (z_f out of the flange, down).
TCP_IN_FLANGE = np.array([0.0, 0.0, 0.169])  # nominal plug tip: the tool centre point
FINGER_LENGTH = 0.033  # knuckle to gel centre: the lever that turns a closing-axis offset into a tilt
PAD_KNUCKLE = np.array([0.0, 0.003, 0.112])
PLAIN_KNUCKLE = np.array([0.0, -0.0035, 0.112])
GEL_SURFACE_DISTANCE = 0.020  # m, gel camera to the gel's free surface
GEL_THICKNESS = 0.003  # m
GEL_FIELD = 0.024  # m, the square field of view on the gel surface
PLUG_FACE_WIDTH = 0.016  # m, the plug body's face that presses on the gel (plug_body, 2 x 8 mm)
PLUG_QUAT = np.array([0.0, 1.0, 0.0, 0.0])  # plug frame in the flange frame: z_p up, the thin axis along world X

MAX_OFFSET_X, MAX_OFFSET_Y = 0.01, 0.004  # m, the largest in-hand offsets the model represents
MAX_YAW = math.radians(20)  # rad: the plug face's 8 mm half width then reaches 2.7 mm into the 3 mm gel

TEXTURE_SEED = 20221023  # the scene's own seed: the same bench in every run


@dataclass(frozen=True)
class GraspPose:
    """Where the plug sits in the hand, relative to a perfect grasp (metres, radians).

    ``offset_x`` is along world X, the fingers' closing axis; ``offset_y`` along world Y, across the
    finger, in the gel's plane. The fingers pivot at their knuckles (the RH-P12-RN(A) is
    underactuated), so a plug off-centre along the closing axis is met by fingers turned by
    ``tilt = -asin(offset_x / FINGER_LENGTH)``: the plug stands tilted out of the sensor plane,
    which the gel sees as an indentation that deepens from one edge to the other. ``offset_y``
    moves the contact across the gel image. Both are therefore visible to the tactile sensor,
    which is what lets TS-NVAE read the insertion position from it. ``yaw`` (the full-pose cell)
    turns the plug about its insertion axis, through its tip: the gel, which keeps the fingers'
    plane, sees its face pressed deeper at one side than at the other.
    """

    offset_x: float = 0.0  # m, along the closing axis (world X)
    offset_y: float = 0.0  # m, across the finger (world Y)
    yaw: float = 0.0  # rad, about the insertion axis (world +Z, counter-clockwise seen from above)

    def __post_init__(self) -> None:
        # Beyond these the fingers would have to turn more than ~18 deg, or the plug's 16 mm face
        # would slide off the 24 mm gel: the sensor model and the insertion stop meaning anything.
        if not abs(self.offset_x) <= MAX_OFFSET_X:
            raise ValueError(f"offset_x={self.offset_x!r} m: keep the closing-axis offset within "
                             f"±{MAX_OFFSET_X * 1000:.0f} mm (the paper's grasps vary by ±3 mm).")
        if not abs(self.offset_y) <= MAX_OFFSET_Y:
            raise ValueError(f"offset_y={self.offset_y!r} m: keep the offset across the finger within "
                             f"±{MAX_OFFSET_Y * 1000:.0f} mm so the plug stays on the gel "
                             "(the paper's grasps vary by ±3 mm).")
        if not abs(self.yaw) <= MAX_YAW:
            raise ValueError(f"yaw={self.yaw!r} rad: keep the in-hand yaw within ±{math.degrees(MAX_YAW):.0f} deg "
                             f"({MAX_YAW:.3f} rad), where the plug's 16 mm face still presses into the 3 mm gel.")

    @property
    def tilt(self) -> float:
        """rad: the fingers' (and the gel's) turn relative to the plug about the finger-width axis."""
        return -math.asin(self.offset_x / FINGER_LENGTH)

    def as_array(self, with_yaw: bool = False) -> np.ndarray:
        """(offset_x m, offset_y m, tilt rad[, yaw rad]): the row stored in data files as ``eval_grasp``."""
        return np.array([self.offset_x, self.offset_y, self.tilt] + ([self.yaw] if with_yaw else []))

    @classmethod
    def sample(cls, rng: np.random.Generator, offset: float) -> "GraspPose":
        """A grasp with both offsets uniform in ±``offset`` m (the paper's ±3 mm)."""
        dx, dy = rng.uniform(-offset, offset, size=2)
        return cls(float(dx), float(dy))

    @classmethod
    def stratified(cls, rng: np.random.Generator, offset: float, count: int, yaw: float = 0.0) -> list["GraspPose"]:
        """``count`` grasps of a Latin hypercube over ±``offset`` m (and ±``yaw`` rad when it is not 0): each
        axis cut into ``count`` equal strata, one grasp in each, at a uniform point inside it, the axes'
        strata paired at random.

        Each value is still uniform in its range, but a data set of 30 covers the range, which 30
        independent draws need not (docs/experiments.md#stratified-grasps).
        """
        if count < 1:
            raise ValueError(f"count={count!r}: ask for at least one grasp.")
        axes = 3 if yaw else 2  # the 2-D cell draws exactly what it always drew
        strata = np.stack([rng.permutation(count) for _ in range(axes)], axis=1)
        unit = (strata + rng.uniform(size=(count, axes))) / count  # in [0, 1), one point a stratum
        return [cls(float(offset * u[0]), float(offset * u[1]), float(yaw * u[2]) if yaw else 0.0)
                for u in 2.0 * unit - 1.0]


def _quat_rx(angle: float) -> np.ndarray:
    return np.array([math.cos(angle / 2), math.sin(angle / 2), 0.0, 0.0])


def _quat_times_rz(quat: np.ndarray, angle: float) -> np.ndarray:
    """``quat`` followed by a turn of ``angle`` about its own z axis (Hamilton product, w first)."""
    w, x, y, z = quat
    c, s = math.cos(angle / 2), math.sin(angle / 2)
    return np.array([w * c - z * s, x * c + y * s, y * c - x * s, z * c + w * s])


def apply_grasp(model, grasp: GraspPose) -> None:
    """Place the plug and turn both fingers for ``grasp`` (edits ``model``; call mj_forward after).

    The arm is kinematic, so the grasp is a fixed in-hand transform: the plug body is moved in the
    flange frame (world X is the flange's y_f, world Y its x_f at the held orientation).
    """
    plug = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "plug")
    model.body_pos[plug] = TCP_IN_FLANGE + np.array([grasp.offset_y, grasp.offset_x, 0.0])
    model.body_quat[plug] = PLUG_QUAT if grasp.yaw == 0 else _quat_times_rz(PLUG_QUAT, grasp.yaw)  # z_p: world up
    for name, knuckle in (("pad_finger", PAD_KNUCKLE), ("plain_finger", PLAIN_KNUCKLE)):
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        model.body_pos[body] = knuckle
        model.body_quat[body] = _quat_rx(grasp.tilt)


def _wave_sum(rng: np.random.Generator, axis: np.ndarray, waves: int, scale: float) -> np.ndarray:
    """Smooth non-periodic noise on the grid axis x axis: random-direction sinusoids, incommensurate frequencies.

    sin(a + b) = sin a cos b + cos a sin b makes each wave an outer product of two 1-D arrays.
    """
    out = np.zeros((axis.size, axis.size), dtype=np.float32)
    for _ in range(waves):
        angle, phase = (float(a) for a in rng.uniform(0, 2 * np.pi, size=2))
        freq = 2 * np.pi * scale * float(rng.uniform(0.5, 2.0))
        along_u = freq * math.cos(angle) * axis  # columns
        along_v = freq * math.sin(angle) * axis + phase  # rows
        out += np.outer(np.cos(along_v), np.sin(along_u)) + np.outer(np.sin(along_v), np.cos(along_u))
    return out / np.sqrt(waves)


@lru_cache(maxsize=2)
def wood_texture(size: int = 1024, seed: int = TEXTURE_SEED) -> np.ndarray:
    """(size, size, 3) uint8 wood grain: warped growth rings, knots and fibre noise, never repeating.

    1024 texels over the 0.4 m board: 0.4 mm a texel, finer than a 224x224 camera pixel. The rings
    run at 40 deg to the board's edges and dark knots are scattered over it, because the hub's
    long axis is along X: sliding along itself the hub looks the same, so X must be read from
    the board (a CNN localised X about twice as badly as Y over faint, X-aligned grain).
    """
    rng = np.random.default_rng(seed)
    axis = np.linspace(0, 1, size, dtype=np.float32)
    v, u = np.meshgrid(axis, axis, indexing="ij")
    warp = 0.04 * _wave_sum(rng, axis, 8, 3.0) + 0.01 * _wave_sum(rng, axis, 8, 12.0)
    along, across = 0.766 * u - 0.643 * v, 0.766 * v + 0.643 * u
    knots = np.zeros_like(u)
    for cu, cv, radius in zip(*rng.uniform(0, 1, (2, 40)), rng.uniform(0.006, 0.02, 40), strict=True):  # 2.4 to 8 mm
        reach = int(16 * radius * size)  # the window where the knot's influence is not negligible
        rows = slice(max(0, int(cv * size) - reach), int(cv * size) + reach)
        cols = slice(max(0, int(cu * size) - 2 * reach), int(cu * size) + 2 * reach)
        d2 = ((u[rows, cols] - float(cu)) ** 2 * 0.4 + (v[rows, cols] - float(cv)) ** 2) / float(radius) ** 2
        knots[rows, cols] += np.exp(-d2)  # elongated along the grain
        warp[rows, cols] += 0.3 * float(radius) * np.exp(-d2 / 9)  # the rings bend round each knot
    rings = 0.5 + 0.5 * np.sin(2 * np.pi * 55 * (across + warp + 0.15 * along ** 2))
    rings = rings ** 3  # thin dark latewood lines on light earlywood
    fibre = 0.06 * rng.standard_normal((size, size), dtype=np.float32)
    fibre = fibre + np.roll(fibre, 1, axis=1) + np.roll(fibre, 2, axis=1)  # streaks
    shade = np.clip(0.45 * rings + 0.8 * np.minimum(knots, 1) - fibre + 0.1 * _wave_sum(rng, axis, 4, 1.5), -0.5, 1.0)
    light, dark = np.array([0.82, 0.64, 0.43]), np.array([0.36, 0.22, 0.11])
    image = light + shade[..., None] * (dark - light)
    return (np.clip(image, 0, 1) * 255).astype(np.uint8)


def hub_label_texture(width: int = 512, height: int = 160, seed: int = TEXTURE_SEED + 1) -> np.ndarray:
    """(height, width, 3) uint8: black hub plastic with a printed label of random marks near one end."""
    rng = np.random.default_rng(seed)
    image = np.full((height, width, 3), 28, np.uint8)
    image += rng.integers(0, 6, size=(height, width, 1), dtype=np.uint8)  # moulding grain
    # Text-like marks in a strip along one long side, dense at the -X end, sparse at the +X end.
    x = 8
    while x < width - 12:
        w = int(rng.integers(3, 10))
        h = int(rng.integers(6, 14))
        y = int(height * 0.08) + int(rng.integers(0, 4))
        image[y:y + h, x:x + w] = 200 - int(rng.integers(0, 40))
        x += w + int(rng.integers(2, 6)) + int(14 * x / width * rng.integers(0, 3))
    image[int(height * 0.70):int(height * 0.90), 10:70] = (230, 230, 235)  # white logo plate at -X
    image[int(height * 0.74):int(height * 0.86), 18:40] = (40, 90, 200)
    return image


def _add_texture(spec, name: str, image: np.ndarray, repeat=(1.0, 1.0)) -> None:
    tex = spec.add_texture(name=name, type=mujoco.mjtTexture.mjTEXTURE_2D,
                           width=image.shape[1], height=image.shape[0], nchannel=3)
    tex.data = np.ascontiguousarray(image).tobytes()
    material = spec.add_material(name=name)
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = name
    material.texrepeat = list(repeat)


def fingerprint() -> str:
    """sha256 of what the cameras see: ``assets/cell.xml`` and the generated textures. Data files
    record it, so that a file collected in another version of the scene is not taken for this one's."""
    digest = hashlib.sha256(SCENE_XML.read_bytes())
    for image in (wood_texture(), hub_label_texture()):
        digest.update(np.ascontiguousarray(image).tobytes())
    return digest.hexdigest()


def build_model():
    """The compiled cell: ``assets/cell.xml`` with its generated textures. A few milliseconds."""
    spec = mujoco.MjSpec.from_file(str(SCENE_XML))
    _add_texture(spec, "wood", wood_texture())
    _add_texture(spec, "hub_label", hub_label_texture())
    led = spec.add_material(name="led")
    led.emission = 1.0
    return spec.compile()
