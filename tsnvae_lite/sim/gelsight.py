"""A GelSight-type tactile sensor, modelled from its physics: from a depth image to an RGB tactile image.

A camera behind a clear elastomer with an opaque coating, lit from the side by red, green and blue LEDs
(the paper's GelSight preliminaries): the coating's shading encodes the imprint's surface normals. The
model follows published depth-map simulators (Gomes et al., RA-L 2021; Taxim, Si & Yuan 2022):
1. :func:`indentation_map`   depth behind the gel -> how far the gel is pushed in, clipped to its thickness
2. :func:`smooth_elastomer`  difference of Gaussians: the coating rounds edges, displaced gel bulges as a rim
3. :func:`surface_normals`   normals of the height map by central differences
4. :func:`shade`             Lambert + Phong under three coloured LEDs; a flat gel gives the no-contact background
5. :func:`illumination_map`  LEDs close to the gel light it unevenly: colour and brightness vary with position
6. :func:`distortion_map`    radial (barrel) lens distortion, growing toward the periphery
7. :func:`to_uint8`          camera noise (:func:`gaussian_noise`), then 8-bit quantisation
Steps 5 and 6 made template matching fail in the paper's Experiment 2 (fig:tactile_images).
:class:`TactileSensor` composes the steps; :func:`plug_depth` is an analytic depth source.
"""

from __future__ import annotations

import math
import os
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import lru_cache
from statistics import NormalDist
from typing import Any

import numpy as np
from threadpoolctl import ThreadpoolController

USB_A_SHELL_MM = (12.0, 4.5)  # USB-A plug shell footprint pressed into the gel, long x short side, mm
SWITCHES = ("smoothing", "shading", "falloff", "distortion", "noise")  # steps that can be switched off


def _bad(field: str, value: Any, allowed: str) -> ValueError:
    return ValueError(f"SensorConfig.{field} = {value!r}: {allowed}.")


@dataclass(frozen=True)
class SensorConfig:
    """The sensor's physical parameters. Defaults: a GelSight-type finger seen at 64x64."""

    # Geometry
    field_mm: tuple[float, float] = (18.0, 14.0)  # gel area the camera sees, width (^mX) x height (^mY), mm
    resolution: tuple[int, int] = (64, 64)  # image rows x columns, px (pixels need not be square)
    thickness_mm: float = 3.0  # elastomer thickness = the deepest indentation, mm (real sensors: 2 to 4.5)
    camera_distance_mm: float = 18.0  # camera to the gel's outer surface, mm; the lens's focal scale
    # Step 2: elastomer smoothing (difference of Gaussians)
    smoothing: bool = True
    edge_sigma_mm: float = 0.3  # narrow Gaussian: how far the coating rounds a sharp edge, mm
    rim_sigma_mm: float = 1.2  # wide Gaussian: width of the rim the displaced elastomer raises, mm
    rim_gain: float = 0.15  # weight of the wide Gaussian, 1 (0: plain blur, no rim)
    # Step 4: shading under the LEDs (Lambert + Phong)
    shading: bool = True  # off: the image is the normal map coded as colour, (n + 1) / 2
    led_azimuth_deg: tuple[float, ...] = (90.0, 210.0, 330.0)  # where each LED sits around the field, deg from ^mX
    led_elevation_deg: float = 30.0  # each LED's elevation above the gel plane seen from the centre, deg
    # LED colours, relative radiance 0..1
    led_rgb: tuple[tuple[float, float, float], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    ambient_rgb: tuple[float, float, float] = (0.15, 0.15, 0.15)  # light scattered inside the gel, relative radiance
    diffuse: float = 0.75  # Lambert albedo of the coating, 1
    specular: float = 0.25  # Phong specular coefficient of the coating, 1
    shininess: float = 12.0  # Phong exponent, 1 (a matte coating: low)
    # Step 5: position-dependent illumination
    falloff: bool = True
    # distance of each LED from the field centre in the gel plane, mm (diffused: farther than the LED itself)
    led_radius_mm: float = 30.0
    corner_darkening: float = 0.3  # no-contact corners are this much darker than the centre, 1 (real: 0.2 to 0.5)
    # Step 6: radial lens distortion, r_source = r (1 + k1 r^2 + k2 r^4 + k3 r^6), r = radius / camera distance
    distortion: bool = True
    k: tuple[float, float, float] = (0.125, -0.172, 0.043)  # k1, k2, k3, 1 (one published checkerboard fit)
    # Step 7: camera noise
    noise: bool = True
    noise_std: float = 2.0  # standard deviation of the pixel noise, 8-bit grey levels
    seed: int = 0  # seed of the noise generator a sensor builds when none is passed

    def __post_init__(self) -> None:
        pos = "must be a positive number"
        if len(self.field_mm) != 2 or not all(_finite(v) and v > 0 for v in self.field_mm):
            raise _bad("field_mm", self.field_mm, f"it is (width, height) in mm and both {pos} (about (18.0, 14.0))")
        if len(self.resolution) != 2 or not all(isinstance(v, (int, np.integer)) and v >= 8 for v in self.resolution):
            raise _bad("resolution", self.resolution,
                       "it is (rows, columns) in pixels, two integers of at least 8 (default (64, 64))")
        for name, low, strict in (("thickness_mm", 0, True), ("camera_distance_mm", 0, True),
                                  ("edge_sigma_mm", 0, False), ("rim_sigma_mm", 0, True), ("rim_gain", 0, False),
                                  ("diffuse", 0, False), ("specular", 0, False), ("shininess", 0, True),
                                  ("led_radius_mm", 0, True), ("noise_std", 0, False)):
            value = getattr(self, name)
            if not _finite(value) or value < low or (strict and value == low):
                raise _bad(name, value, f"it {pos}" if strict else "it must be zero or more")
        if not 0 < self.led_elevation_deg < 90:
            raise _bad("led_elevation_deg", self.led_elevation_deg,
                       "the LEDs must sit above the gel plane: 0 < elevation < 90 deg")
        if len(self.led_rgb) != len(self.led_azimuth_deg) or not self.led_azimuth_deg:
            raise _bad("led_rgb", self.led_rgb,
                       f"give one (r, g, b) colour for each of the {len(self.led_azimuth_deg)} LEDs in led_azimuth_deg")
        for name in ("led_rgb", "ambient_rgb"):
            rgb = np.asarray(getattr(self, name), dtype=float)
            if rgb.shape[-1:] != (3,) or not np.all(np.isfinite(rgb)) or np.any(rgb < 0):
                raise _bad(name, getattr(self, name), "colours are (r, g, b) triples of non-negative relative radiance")
        if not 0 <= self.corner_darkening < 1:
            raise _bad("corner_darkening", self.corner_darkening,
                       "it is a fraction, 0 <= darkening < 1 (real sensors: 0.2 to 0.5)")
        if len(self.k) != 3 or not all(_finite(v) for v in self.k):
            raise _bad("k", self.k, "give three finite radial coefficients (k1, k2, k3), e.g. (0.125, -0.172, 0.043)")
        if not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise _bad("seed", self.seed, "it must be a non-negative integer")
        illumination_map(self)  # raises if the corner darkening cannot be reached with these LEDs

    @property
    def mm_per_px(self) -> tuple[float, float]:
        """Pixel size on the gel, (along ^mX, along ^mY), mm; derived so that it always matches the field."""
        return self.field_mm[0] / self.resolution[1], self.field_mm[1] / self.resolution[0]

    @property
    def extent_mm(self) -> tuple[float, float, float, float]:
        """(left, right, bottom, top) of the field in mm, for matplotlib's imshow (^mY points down)."""
        half_w, half_h = self.field_mm[0] / 2, self.field_mm[1] / 2
        return -half_w, half_w, half_h, -half_h

    def light_directions(self) -> np.ndarray:
        """Unit vectors from the field centre toward each LED, shape (LEDs, 3)."""
        az = np.radians(self.led_azimuth_deg)
        el = math.radians(self.led_elevation_deg)
        return np.stack([math.cos(el) * np.cos(az), math.cos(el) * np.sin(az), np.full_like(az, math.sin(el))], axis=-1)


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and math.isfinite(value)


def pixel_centres_mm(config: SensorConfig) -> tuple[np.ndarray, np.ndarray]:
    """Pixel centres on the gel, mm from the field centre: x of each column (W,), y of each row (H,)."""
    (rows, cols), (dx, dy) = config.resolution, config.mm_per_px
    return (np.arange(cols) + 0.5) * dx - config.field_mm[0] / 2, (np.arange(rows) + 0.5) * dy - config.field_mm[1] / 2


# ---------------------------------------------------------------- the geometry source (stands in for MuJoCo)

def plug_depth(config: SensorConfig, x_mm: Any = 0.0, y_mm: Any = 0.0, tilt_deg: Any = 0.0, press_mm: Any = 0.8,
               yaw_deg: Any = 0.0, size_mm: tuple[float, float] = USB_A_SHELL_MM) -> np.ndarray:
    """Metric depth (m) seen by the camera behind the gel while a rigid plug shell is pressed into it.

    The shell's flat face, ``size_mm`` (long x short side), is centred at the in-hand offset (``x_mm``,
    ``y_mm``) along ^mX, ^mY, turned by ``yaw_deg`` in the sensor plane, and pressed ``press_mm`` into the
    gel at its centre. ``tilt_deg`` turns it out of the sensor plane about its short axis: positive presses
    the end toward +long side deeper, so the imprint is deeper at one end. Pose arguments are scalars
    (one image, (H, W)) or 1-D arrays that broadcast together (a batch, (B, H, W)).

    The view is telecentric (each pixel looks straight along the optical axis), and a pixel on the face's
    outline carries the area average of the indentation, as a supersampled render would, so the imprint
    moves smoothly with sub-pixel offsets. Where nothing touches, the depth lies 10 mm beyond the gel.
    """
    poses = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x_mm, y_mm, tilt_deg, press_mm, yaw_deg)))
    if poses[0].ndim > 1:
        raise ValueError(f"plug_depth: pose arguments have shape {poses[0].shape}; give scalars or 1-D arrays "
                         "(one value an image).")
    x, y, tilt, press, yaw = (p.reshape(-1, 1, 1) for p in poses)
    xs, ys = pixel_centres_mm(config)
    dx, dy = config.mm_per_px
    cos, sin = np.cos(np.radians(yaw)), np.sin(np.radians(yaw))
    u = (xs - x) * cos + (ys[:, None] - y) * sin  # along the plug's long side, mm
    v = -(xs - x) * sin + (ys[:, None] - y) * cos  # along its short side, mm
    half_long = size_mm[0] / 2 * np.cos(np.radians(tilt))  # the tilted face's footprint
    # Fraction of each pixel the face covers, exact for yaw = 0 (pixel extent projected on u and v).
    cover_u = np.clip((half_long - np.abs(u)) / (np.abs(cos) * dx + np.abs(sin) * dy) + 0.5, 0, 1)
    cover_v = np.clip((size_mm[1] / 2 - np.abs(v)) / (np.abs(sin) * dx + np.abs(cos) * dy) + 0.5, 0, 1)
    pressed = np.clip(press + u * np.tan(np.radians(tilt)), 0, None) * cover_u * cover_v  # mm
    surface_m = config.camera_distance_mm / 1000
    depth = np.where(pressed > 0, surface_m - pressed / 1000, surface_m + 0.010)
    return depth[0] if poses[0].ndim == 0 else depth


# ---------------------------------------------------------------- step 1: indentation

def indentation_map(depth_m: np.ndarray, surface_distance_m: float, thickness_mm: float) -> np.ndarray:
    """How far the gel is pushed toward the camera, mm: clip(surface distance - depth, 0, thickness).

    ``depth_m`` is the metric depth behind the gel (m) with the gel pad hidden, ``surface_distance_m``
    the camera-to-gel-surface distance (m). Beyond the thickness the plug would hit the backing plate.
    """
    return np.clip((surface_distance_m - depth_m) * 1000.0, 0.0, thickness_mm)


@lru_cache(maxsize=16)
def area_matrix(n_out: int, n_in: int) -> np.ndarray:
    """(n_out, n_in) matrix averaging n_in equal cells onto n_out equal cells spanning the same length (read-only)."""
    edges_out, edges_in = np.linspace(0, 1, n_out + 1), np.linspace(0, 1, n_in + 1)
    overlap = np.minimum(edges_out[1:, None], edges_in[1:]) - np.maximum(edges_out[:-1, None], edges_in[:-1])
    matrix = np.clip(overlap, 0, None)
    matrix /= matrix.sum(axis=1, keepdims=True)
    matrix.flags.writeable = False
    return matrix


def resample_area(image: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """A (..., h, w) map averaged over the cells of a (..., H, W) grid covering the same field."""
    along_y = area_matrix(shape[0], image.shape[-2]).astype(image.dtype)
    along_x = area_matrix(shape[1], image.shape[-1]).astype(image.dtype)
    return along_y @ (image @ along_x.T)


# ---------------------------------------------------------------- step 2: elastomer smoothing

@lru_cache(maxsize=64)
def gaussian_matrix(size: int, sigma_px: float) -> np.ndarray:
    """(size, size) matrix whose product with a signal blurs it by a Gaussian, edges replicated (read-only)."""
    if sigma_px <= 0:
        return np.eye(size)
    radius = max(1, int(math.ceil(3 * sigma_px)))
    offsets = np.arange(-radius, radius + 1)
    weights = np.exp(-0.5 * (offsets / sigma_px) ** 2)
    weights /= weights.sum()
    matrix = np.zeros((size, size))
    rows = np.repeat(np.arange(size), offsets.size)
    cols = np.clip(rows + np.tile(offsets, size), 0, size - 1)
    np.add.at(matrix, (rows, cols), np.tile(weights, size))
    matrix.flags.writeable = False  # cached: shared by every caller
    return matrix


def gaussian_blur(height: np.ndarray, sigma_mm: float, mm_per_px: tuple[float, float]) -> np.ndarray:
    """Blur a (..., H, W) map by a Gaussian of ``sigma_mm`` (separable: one matrix product per axis)."""
    rows, cols = height.shape[-2:]
    along_y = gaussian_matrix(rows, sigma_mm / mm_per_px[1]).astype(height.dtype)
    along_x = gaussian_matrix(cols, sigma_mm / mm_per_px[0]).astype(height.dtype)
    return along_y @ (height @ along_x.T)


def smooth_elastomer(indentation_mm: np.ndarray, config: SensorConfig) -> np.ndarray:
    """The gel surface's height, mm: a difference of Gaussians of the indentation, held off the plug.

    (1 + g) G_edge * h - g G_rim * h: the narrow Gaussian rounds the outline (the coating cannot follow a
    sharp edge), the wide negative lobe raises a shallow rim around the contact, where the displaced,
    nearly incompressible elastomer bulges. Inside the contact the gel cannot pass the rigid plug, so the
    height there is at most the indentation.
    """
    g, step = config.rim_gain, config.mm_per_px
    dog = (1 + g) * gaussian_blur(indentation_mm, config.edge_sigma_mm, step)
    if g > 0:
        dog -= g * gaussian_blur(indentation_mm, config.rim_sigma_mm, step)
    return np.where(indentation_mm > 0, np.minimum(dog, indentation_mm), dog)


# ---------------------------------------------------------------- step 3: normals

def surface_normals(height_mm: np.ndarray, mm_per_px: tuple[float, float]) -> np.ndarray:
    """Unit normals (..., H, W, 3) of the surface z = height, facing the camera: (-dh/dx, -dh/dy, 1) / norm.

    ``height_mm`` is (..., H, W) in mm; ``mm_per_px`` the pixel size (along x = columns, along y = rows).
    Central differences inside, one-sided at the border (numpy.gradient).
    """
    dh_dy, dh_dx = np.gradient(height_mm, mm_per_px[1], mm_per_px[0], axis=(-2, -1))
    inv_norm = 1 / np.sqrt(dh_dx ** 2 + dh_dy ** 2 + 1)
    return np.stack([-dh_dx * inv_norm, -dh_dy * inv_norm, inv_norm], axis=-1)


# ---------------------------------------------------------------- step 4: shading

def shade(normals: np.ndarray, light_dirs: np.ndarray, light_rgb: np.ndarray, ambient_rgb: np.ndarray,
          diffuse: float, specular: float, shininess: float) -> np.ndarray:
    """Radiance (..., 3) of the coating under distant coloured lights, Lambert + Phong, seen from +z.

    ``normals`` (..., 3) are unit normals, ``light_dirs`` (L, 3) unit vectors toward the lights,
    ``light_rgb`` (L, 3) their colours and ``ambient_rgb`` (3,) the scattered light. Each light adds
    colour * (diffuse * max(n.l, 0) + specular * max(r.v, 0) ** shininess), with r = 2 (n.l) n - l the
    mirrored light and v = (0, 0, 1) the direction to the camera.
    """
    flat = normals.reshape(-1, 3)  # one (pixels, 3) matrix product is much faster than a stack of small ones
    n_dot_l = flat @ light_dirs.T  # (pixels, L)
    r_dot_v = 2 * n_dot_l * flat[:, 2:3] - light_dirs[:, 2]
    # Flooring the lobe keeps the power above 1e-30: nearer zero it would take the CPU's slow subnormal path.
    lobe = np.maximum(r_dot_v, 10 ** (-30 / shininess)) ** shininess
    per_light = diffuse * np.maximum(n_dot_l, 0) + specular * lobe
    return (ambient_rgb + per_light @ light_rgb).reshape(normals.shape[:-1] + (light_rgb.shape[-1],))


def shade_config(normals: np.ndarray, config: SensorConfig) -> np.ndarray:
    """:func:`shade` with the config's LEDs and coating."""
    dtype = normals.dtype
    return shade(normals, config.light_directions().astype(dtype), np.asarray(config.led_rgb, dtype),
                 np.asarray(config.ambient_rgb, dtype), config.diffuse, config.specular, config.shininess)


# ---------------------------------------------------------------- step 5: position-dependent illumination

def led_falloff(config: SensorConfig) -> np.ndarray:
    """Irradiance of each LED over the gel relative to the centre, (LEDs, H, W).

    An LED at distance d lights the gel plane with cos(incidence) / d^2 = height / d^3, so each pixel
    gets (d_centre / d_pixel)^3 of what the centre gets: more near its LED, much less across the field.
    """
    xs, ys = pixel_centres_mm(config)
    az = np.radians(config.led_azimuth_deg)[:, None, None]
    radius = config.led_radius_mm
    height = radius * math.tan(math.radians(config.led_elevation_deg))
    d_centre = math.hypot(radius, height)
    d_pixel = np.sqrt((xs - radius * np.cos(az)) ** 2 + (ys[:, None] - radius * np.sin(az)) ** 2 + height ** 2)
    return (d_centre / d_pixel) ** 3


def illumination_map(config: SensorConfig) -> np.ndarray:
    """Gain (H, W, 3) of each colour channel over the field; 1 at the centre.

    Each channel mixes the falloff of the LEDs that feed it (by their share of that colour; exact for
    pure red, green, blue LEDs), times a lens vignetting 1 - a (r / r_corner)^2 whose strength a is
    chosen so the corners come out ``corner_darkening`` darker than the centre, on average.
    """
    rgb = np.asarray(config.led_rgb, dtype=float)
    share = rgb / np.maximum(rgb.sum(axis=0), 1e-12)  # (LEDs, 3): how much of each channel each LED gives
    leds = np.einsum("lhw,lc->hwc", led_falloff(config), share)
    xs, ys = pixel_centres_mm(config)
    r2 = (xs ** 2 + ys[:, None] ** 2) / ((config.field_mm[0] / 2) ** 2 + (config.field_mm[1] / 2) ** 2)
    corners = (slice(None, None, r2.shape[0] - 1), slice(None, None, r2.shape[1] - 1))
    led_corner, r2_corner = leds[corners].mean(axis=-1), r2[corners]
    mean_led, weighted = led_corner.mean(), (r2_corner * led_corner).mean()
    strength = (mean_led - (1 - config.corner_darkening)) / weighted
    if not 0 <= strength < 1:  # no vignetting (0) can brighten, and beyond 1 the corners would turn negative
        low, high = max(0.0, 1 - mean_led), 1 - mean_led + weighted
        raise _bad("corner_darkening", config.corner_darkening,
                   f"with these LEDs the corners can be made {low:.2f} to {high:.2f} darker than the centre; "
                   f"choose a darkening in that range (real sensors: 0.2 to 0.5), or move the LEDs (led_radius_mm)")
    return leds * (1 - strength * r2)[..., None]


# ---------------------------------------------------------------- step 6: lens distortion

def distortion_map(config: SensorConfig) -> tuple[np.ndarray, np.ndarray]:
    """Where each output pixel samples the undistorted image: (rows (H, W), columns (H, W)), in pixels.

    A pixel at normalised radius r = radius / camera distance (pinhole coordinates) looks at the gel point
    at r (1 + k1 r^2 + k2 r^4 + k3 r^6). With k1 > 0 that point lies farther out, so the periphery is
    squeezed toward the centre: barrel distortion. At the centre it is the identity.
    """
    xs, ys = pixel_centres_mm(config)
    x, y = np.meshgrid(xs, ys)
    r2 = (x ** 2 + y ** 2) / config.camera_distance_mm ** 2
    k1, k2, k3 = config.k
    scale = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    (dx, dy), (wmm, hmm) = config.mm_per_px, config.field_mm
    return (y * scale + hmm / 2) / dy - 0.5, (x * scale + wmm / 2) / dx - 0.5


def bilinear_taps(rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Flat indices (4, N) and weights (4, N) that sample an (H, W) image at (rows, cols), edges replicated."""
    height, width = shape
    r = np.clip(rows.ravel(), 0, height - 1)
    c = np.clip(cols.ravel(), 0, width - 1)
    r0 = np.minimum(np.floor(r).astype(int), height - 2)
    c0 = np.minimum(np.floor(c).astype(int), width - 2)
    fr, fc = r - r0, c - c0
    index = np.stack([r0 * width + c0, r0 * width + c0 + 1, (r0 + 1) * width + c0, (r0 + 1) * width + c0 + 1])
    weight = np.stack([(1 - fr) * (1 - fc), (1 - fr) * fc, fr * (1 - fc), fr * fc])
    return index, weight


def remap(image: np.ndarray, taps: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """Resample a (..., H, W, C) image with :func:`bilinear_taps` taps (same output size)."""
    index, weight = taps
    channels = image.shape[-1]
    # Gather over the flat pixel-and-channel axis: contiguous, several times faster than by (pixel, channel).
    index = (index[..., None] * channels + np.arange(channels)).reshape(4, -1)
    weight = np.repeat(weight, channels, axis=1).astype(image.dtype)
    flat = image.reshape(*image.shape[:-3], -1)
    out = np.take(flat, index[0], axis=-1) * weight[0]
    for tap in range(1, 4):
        out += np.take(flat, index[tap], axis=-1) * weight[tap]
    return out.reshape(image.shape)


# ---------------------------------------------------------------- step 7: noise

@lru_cache(maxsize=1)
def _normal_quantiles() -> np.ndarray:
    # Inverse-CDF table: a uniform 16-bit draw looked up here is a standard normal sample (cut at 4.3 sigma),
    # about four times faster than numpy's normal sampler; an 8-bit image cannot tell the difference.
    inv_cdf = NormalDist().inv_cdf
    table = np.array([inv_cdf((i + 0.5) / 65536) for i in range(65536)], dtype=np.float32)
    table.flags.writeable = False
    return table


def gaussian_noise(shape: tuple[int, ...], rng: np.random.Generator) -> np.ndarray:
    """Standard normal float32 samples of ``shape`` drawn from ``rng`` (through an inverse-CDF table)."""
    return np.take(_normal_quantiles(), rng.integers(0, 65536, size=shape, dtype=np.uint16))


def to_uint8(radiance: np.ndarray, noise_std: float = 0.0, noise: np.ndarray | None = None) -> np.ndarray:
    """The camera's 8-bit image: radiance (0..1) x 255, plus ``noise_std`` grey levels x standard ``noise``."""
    levels = radiance * np.float32(255.0)
    if noise is not None and noise_std > 0:
        levels += np.float32(noise_std) * noise
    np.clip(levels, 0, 255, out=levels)
    return np.rint(levels, out=levels).astype(np.uint8)


# ---------------------------------------------------------------- the sensor

STAGES = ("indentation", "height", "normals", "shaded", "illuminated", "distorted", "image")
CHUNK = 32  # images one worker renders at a time: small enough for the intermediates to stay in cache
_POOL: ThreadPoolExecutor | None = None


def _pool() -> ThreadPoolExecutor:
    global _POOL
    if _POOL is None:  # numpy releases the GIL inside its loops, so threads use every core
        _POOL = ThreadPoolExecutor(max_workers=min(4, os.cpu_count() or 1), thread_name_prefix="gelsight")
    return _POOL


@lru_cache(maxsize=1)
def _blas() -> ThreadpoolController:
    return ThreadpoolController()


def _one_blas_thread():
    """The model's matrix products are small: threaded BLAS only fights the pool (and other processes)
    for the cores (`bench/bench_gelsight.py` prints the images a second)."""
    return _blas().limit(limits=1, user_api="blas")


class TactileSensor:
    """The seven steps composed: ``render(depth)`` -> uint8 RGB, (H, W, 3) or (B, H, W, 3).

    Vectorised over a batch; steps 2 and 4 to 7 can be switched off in :class:`SensorConfig` or per
    call. Image axes are the paper's ^mX (columns, to the right) and ^mY (rows, downward), in mm from
    the centre of the gel field; z points from the gel toward the camera, so a height (indentation) is
    positive when the gel is pushed in, and the LEDs, on the camera's side of the coating, have positive z.
    :func:`plug_depth` gives the depth image of a USB-A plug shell pressed into the gel with an in-hand
    offset and tilt; the simulated cell renders the same kind of depth image with MuJoCo.

    What depends only on the config (the falloff gains, the distortion taps, the flat-gel colour) is
    computed once here. The noise generator is ``rng`` or one built from ``config.seed``, so two sensors
    made alike draw the same images; batches are split into chunks rendered on all cores.
    """

    def __init__(self, config: SensorConfig | None = None, rng: np.random.Generator | None = None) -> None:
        self.config = config or SensorConfig()
        self.rng = rng if rng is not None else np.random.default_rng(self.config.seed)
        self._gain = illumination_map(self.config).astype(np.float32)
        self._taps = bilinear_taps(*distortion_map(self.config), self.config.resolution)

    def __repr__(self) -> str:
        on = [s for s in SWITCHES if getattr(self.config, s)]
        rows, cols = self.config.resolution
        return (f"TactileSensor({rows}x{cols} px, {self.config.mm_per_px[0]:.3f} x {self.config.mm_per_px[1]:.3f} "
                f"mm/px, on: {', '.join(on)})")

    def _switches(self, overrides: dict[str, bool]) -> dict[str, bool]:
        unknown = set(overrides) - set(SWITCHES)
        if unknown:
            raise TypeError(f"unknown step switch {sorted(unknown)}; the switches are {', '.join(SWITCHES)}.")
        return {s: bool(overrides.get(s, getattr(self.config, s))) for s in SWITCHES}

    def _check_depth(self, depth_m: Any) -> np.ndarray:
        depth = np.asarray(depth_m, dtype=np.float32)
        if depth.ndim not in (2, 3) or min(depth.shape[-2:]) < 2:
            raise ValueError(f"depth has shape {depth.shape}; expected (H, W) or (B, H, W), covering the gel field "
                             f"{self.config.field_mm} mm (any size; {tuple(self.config.resolution)} needs no "
                             "resampling).")
        if np.isnan(depth).any():
            raise ValueError("depth contains NaN; give the metric depth in metres (far where nothing touches the gel).")
        return depth

    def _steps(self, depth: np.ndarray, surface_m: float, on: dict[str, bool], noise: np.ndarray | None):
        """Yield (stage name, image) through the seven steps; a switched-off step passes its input on."""
        cfg = self.config
        image = indentation_map(depth, surface_m, cfg.thickness_mm)
        if image.shape[-2:] != tuple(cfg.resolution):  # e.g. a supersampled render: average the indentation
            image = resample_area(image, cfg.resolution)
        yield "indentation", image
        if on["smoothing"]:
            image = smooth_elastomer(image, cfg)
        yield "height", image
        normals = surface_normals(image, cfg.mm_per_px)
        yield "normals", normals
        image = shade_config(normals, cfg) if on["shading"] else (normals + 1) / 2
        yield "shaded", image
        if on["falloff"]:
            image = image * self._gain
        yield "illuminated", image
        if on["distortion"]:
            image = remap(image, self._taps)
        yield "distorted", image
        yield "image", to_uint8(image, cfg.noise_std, noise)

    def _prepare(self, depth_m, surface_distance_m, rng, switches):
        on = self._switches(switches)
        depth = self._check_depth(depth_m)
        surface = self.config.camera_distance_mm / 1000 if surface_distance_m is None else float(surface_distance_m)
        noisy = on["noise"] and self.config.noise_std > 0
        shape = depth.shape[:-2] + tuple(self.config.resolution) + (3,)
        noise = gaussian_noise(shape, rng if rng is not None else self.rng) if noisy else None
        return depth, surface, on, noise

    def stages(self, depth_m: Any, surface_distance_m: float | None = None, rng: np.random.Generator | None = None,
               **switches: bool) -> dict[str, np.ndarray]:
        """Every intermediate image, by name (``STAGES``): mm, mm, unit normals, radiance x3, uint8."""
        return dict(self._steps(*self._prepare(depth_m, surface_distance_m, rng, switches)))

    def render(self, depth_m: Any, surface_distance_m: float | None = None, rng: np.random.Generator | None = None,
               **switches: bool) -> np.ndarray:
        """The tactile image (uint8 RGB) of a depth image (m, (h, w) or (B, h, w)) from the camera behind the gel.

        The depth must cover the gel field (``config.field_mm``); at another size than the config's
        resolution its indentation is area-averaged onto it, so a MuJoCo render with square pixels, or a
        supersampled one (smooth sub-pixel motion), can be passed as it is.

        ``surface_distance_m`` defaults to the config's camera distance; ``rng`` to the sensor's own
        generator; ``switches`` (smoothing, shading, falloff, distortion, noise) override the config.
        """
        depth, surface, on, noise = self._prepare(depth_m, surface_distance_m, rng, switches)
        with _one_blas_thread():
            if depth.ndim == 2 or len(depth) <= CHUNK:
                return self._last(depth, surface, on, noise)
            out = np.empty(depth.shape[:1] + tuple(self.config.resolution) + (3,), np.uint8)

            def chunk(start: int) -> None:
                part = slice(start, start + CHUNK)
                out[part] = self._last(depth[part], surface, on, None if noise is None else noise[part])

            list(_pool().map(chunk, range(0, len(depth), CHUNK)))
            return out

    def _last(self, *args) -> np.ndarray:
        return deque(self._steps(*args), maxlen=1)[0][1]  # the last step's image; each earlier one is let go

    def background(self, **switches: bool) -> np.ndarray:
        """The no-contact image without noise: a flat gel under the LEDs, with falloff and distortion."""
        depth = np.full(self.config.resolution, self.config.camera_distance_mm / 1000 + 0.010)
        return self.render(depth, **{**switches, "noise": False})

    def corner_darkening(self) -> float:
        """How much darker the no-contact image's corners are than its centre (a fraction): the LEDs' falloff."""
        image = self.background().astype(float)
        rows, cols = self.config.resolution
        centre = image[rows // 2 - 1: rows // 2 + 1, cols // 2 - 1: cols // 2 + 1].mean()
        return float(1 - image[[0, 0, -1, -1], [0, -1, 0, -1]].mean() / centre)

    def plug(self, x_mm: Any = 0.0, y_mm: Any = 0.0, tilt_deg: Any = 0.0, press_mm: Any = 0.8, yaw_deg: Any = 0.0,
             rng: np.random.Generator | None = None, **switches: bool) -> np.ndarray:
        """The tactile image of the USB-A plug shell at an in-hand pose (arguments as :func:`plug_depth`)."""
        return self.render(plug_depth(self.config, x_mm, y_mm, tilt_deg, press_mm, yaw_deg), rng=rng, **switches)
