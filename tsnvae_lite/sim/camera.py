"""The two cameras: the wrist RGB camera and the depth camera inside the GelSight finger.

Wrist camera: the RealSense D435i's colour camera has a 69 x 42 deg field of view; a square image
keeps the vertical 42 deg. It sits on the tool mount beside the gripper and looks diagonally past
the fingers at the point under the plug, so the hub (often its LED end or label) and the wood
grain stay in view over the whole workspace (see assets/cell.xml for the numbers).

Gel camera: inside the pad finger, ``GEL_SURFACE_DISTANCE`` behind the gel's free surface. It is
rendered with only the plug's geom group, so the gel pad and the finger housing are invisible to
it and it sees the plug's face where the plug presses into the gel. The indentation is
``clip(surface_distance - depth, 0, thickness)``; the GelSight sensor model turns it into an image.
"""

from __future__ import annotations

import numpy as np

from tsnvae_lite import gl
from tsnvae_lite.gl import mujoco
from tsnvae_lite.sim.scene import GEL_SURFACE_DISTANCE, GEL_THICKNESS, GROUP_PLUG

WRIST_CAMERA, GEL_CAMERA = "wrist", "gel"


def _scene_option(groups: tuple[int, ...]):
    option = mujoco.MjvOption()
    option.geomgroup[:] = 0
    for group in groups:
        option.geomgroup[group] = 1
    option.sitegroup[:] = 0
    return option


class WristCamera:
    """RGB frames (H, W, 3) uint8 from the tool-mounted camera."""

    def __init__(self, model, resolution: int = 64):
        self.resolution = resolution
        self._renderer = gl.renderer(model, resolution, resolution)
        self._option = _scene_option((0, 1, 2, 3))

    def render(self, data) -> np.ndarray:
        self._renderer.update_scene(data, WRIST_CAMERA, scene_option=self._option)
        return self._renderer.render()

    def close(self) -> None:
        self._renderer.close()


class GelCamera:
    """Metric depth (H, W) float32, metres along the optical axis, seen from behind the gel."""

    surface_distance = GEL_SURFACE_DISTANCE  # m, camera to the gel's free surface
    thickness = GEL_THICKNESS  # m

    def __init__(self, model, resolution: int = 64):
        self.resolution = resolution
        self._renderer = gl.renderer(model, resolution, resolution)
        self._renderer.enable_depth_rendering()
        self._option = _scene_option((GROUP_PLUG,))

    def render(self, data) -> np.ndarray:
        self._renderer.update_scene(data, GEL_CAMERA, scene_option=self._option)
        return self._renderer.render().astype(np.float32, copy=False)

    def close(self) -> None:
        self._renderer.close()


def indentation(depth: np.ndarray, surface_distance: float = GEL_SURFACE_DISTANCE,
                thickness: float = GEL_THICKNESS) -> np.ndarray:
    """How far the plug presses into the gel at each pixel, m: clip(surface_distance - depth, 0, thickness)."""
    return np.clip(surface_distance - depth, 0.0, thickness)


def snapshot(model, data, camera: str, width: int = 480, height: int = 360) -> np.ndarray:
    """One RGB frame from any named camera (the notebooks' "overview" and "closeup"); up to 640x480."""
    renderer = gl.renderer(model, height, width)
    try:
        renderer.update_scene(data, camera, scene_option=_scene_option((0, 1, 2, 3)))
        return renderer.render()
    finally:
        renderer.close()
