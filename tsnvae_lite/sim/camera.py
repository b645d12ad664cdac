"""The two cameras: the wrist RGB camera and the depth camera inside the GelSight finger.

Wrist camera: on the tool mount beside the gripper, it looks diagonally past the fingers at the
point under the plug, so the hub and the wood grain stay in view over the whole workspace (see
assets/cell.xml for the numbers). Its square image spans 56 deg, wider than a square crop of the
RealSense D435i's 42 deg, so the board stays in view at the workspace's edge
(docs/experiments.md#camera-field). Its frames are blanked (black) wherever the robot itself can
appear: the gripper, the fingers and the held plug (:func:`robot_mask`). Those pixels say nothing
about where the arm is, but they turn with the grasp, and left in, the latent read them
(docs/experiments.md#robot-mask).

Gel camera: inside the pad finger, ``GEL_SURFACE_DISTANCE`` behind the gel's free surface. It is
rendered with only the plug's geom group, so the gel pad and the finger housing are invisible to
it and it sees the plug's face where the plug presses into the gel. The indentation is
``clip(surface_distance - depth, 0, thickness)``; the GelSight sensor model turns it into an image.
"""

from __future__ import annotations

import numpy as np

from tsnvae_lite import gl
from tsnvae_lite.gl import mujoco
from tsnvae_lite.sim import scene
from tsnvae_lite.sim.scene import GEL_SURFACE_DISTANCE, GEL_THICKNESS, GROUP_PLUG

WRIST_CAMERA, GEL_CAMERA = "wrist", "gel"


def _scene_option(groups: tuple[int, ...]):
    option = mujoco.MjvOption()
    option.geomgroup[:] = 0
    for group in groups:
        option.geomgroup[group] = 1
    option.sitegroup[:] = 0
    return option


def robot_mask(model, data, grasps, resolution: int = 64) -> np.ndarray:
    """(R, R) bool: the wrist camera's pixels that show the robot itself for any of ``grasps``, grown by 1 px.

    The robot is every geom that is not welded to the world (the arm, gripper, fingers, gel and
    plug); a segmentation render finds its pixels. The camera rides on the tool, so they stay put
    as the arm moves, and only the grasp moves them. Edits ``model`` and ``data`` (apply the grasp
    in use again afterwards).
    """
    moving = model.body_weldid[model.geom_bodyid] != 0
    renderer = gl.renderer(model, resolution, resolution)
    renderer.enable_segmentation_rendering()
    mask = np.zeros((resolution, resolution), dtype=bool)
    try:
        for grasp in grasps:
            scene.apply_grasp(model, grasp)
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, WRIST_CAMERA, scene_option=_scene_option((0, 1, 2, 3)))
            ids, kinds = np.moveaxis(renderer.render(), -1, 0)
            mask |= (kinds == int(mujoco.mjtObj.mjOBJ_GEOM)) & (ids >= 0) & moving[np.clip(ids, 0, None)]
    finally:
        renderer.close()
    grown = np.pad(mask, 1)  # each masked pixel's four neighbours too, so anti-aliased edges go as well
    return np.logical_or.reduce([grown[1 + i:1 + i + resolution, 1 + j:1 + j + resolution]
                                 for i, j in ((0, 0), (-1, 0), (1, 0), (0, -1), (0, 1))])


def plane_motion(model, data, resolution: int, plane_height: float) -> np.ndarray:
    """(2, 3, 3) G_x, G_y: how a TCP move t = (t_x, t_y) m, orientation held, moves the wrist camera's view
    of the horizontal plane z = ``plane_height`` (m): a pixel p of it goes to H p, H = I − t_x G_x − t_y G_y.

    Pixel coordinates (u right, v down, pixel centres at i + 0.5) of an R x R frame. The plane's
    homography is I − K Rᵀ t nᵀ (K Rᵀ)⁻¹ / (h − n·c), K the pinhole of the square field, R the camera's
    orientation, c its centre, n = +z; linear in t, hence the two matrices.
    """
    camera = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, WRIST_CAMERA)
    mujoco.mj_forward(model, data)
    focal = (resolution / 2) / np.tan(np.radians(model.cam_fovy[camera]) / 2)
    pinhole = np.array([[focal, 0, resolution / 2], [0, -focal, resolution / 2], [0, 0, 1.0]]) @ np.diag([1, 1, -1])
    world_to_pixels = pinhole @ data.cam_xmat[camera].reshape(3, 3).T  # the camera looks along its −z
    normal = np.array([0, 0, 1.0])
    height = plane_height - normal @ data.cam_xpos[camera]
    return np.stack([np.outer(world_to_pixels @ axis, np.linalg.inv(world_to_pixels).T @ normal) / height
                     for axis in np.eye(3)[:2]])


class WristCamera:
    """RGB frames (H, W, 3) uint8 from the tool-mounted camera, black where ``mask`` is True.

    With ``supersample`` k > 1 each pixel is the mean of k x k rendered samples, as a real sensor's
    pixel integrates the light over its area: an edge then moves through the pixel's value smoothly.
    """

    def __init__(self, model, resolution: int = 64, mask: np.ndarray | None = None, supersample: int = 1):
        self.resolution, self.supersample = resolution, supersample
        self._renderer = gl.renderer(model, resolution * supersample, resolution * supersample)
        self._option = _scene_option((0, 1, 2, 3))
        if mask is not None and mask.shape != (resolution, resolution):
            raise ValueError(f"mask has shape {mask.shape}; expected ({resolution}, {resolution}) for this camera.")
        self._keep = None if mask is None else (~mask)[..., None].astype(np.uint8)

    def render(self, data) -> np.ndarray:
        self._renderer.update_scene(data, WRIST_CAMERA, scene_option=self._option)
        image = self._renderer.render()
        if self.supersample > 1:
            r, k = self.resolution, self.supersample
            image = np.rint(image.reshape(r, k, r, k, 3).mean((1, 3))).astype(np.uint8)
        return image if self._keep is None else image * self._keep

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
