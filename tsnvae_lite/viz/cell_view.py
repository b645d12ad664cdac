"""The cell in the browser: a meshcat view that is live, static or a replay of an episode.

``CellView(model, data)`` mirrors every visual geom, draws the wrist camera's and the gel camera's
viewing pyramids, and frames the robot, the hub and the plug. ``html()`` is a self-contained page
(no server: it works in exported notebooks, in CI and on remote kernels); ``live=True`` also starts
a meshcat server on 127.0.0.1 that answers only at the view's secret URL (``viz.server``), and
``show()`` embeds it (through the Jupyter server in JupyterLab, see ``viz.jupyter``). ``animate``
turns a sequence of states into a meshcat animation, with a translucent "ghost" plug where a model
believes the plug is.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from tsnvae_lite import files
from tsnvae_lite.gl import mujoco
from tsnvae_lite.viz import jupyter, mirror
from tsnvae_lite.viz.window import Recorder, start_server, stop_server

# isort: split
import meshcat  # noqa: E402  (tsnvae_lite.viz.window filters its import warning)
import meshcat.animation  # noqa: E402

GHOST_RGBA = np.array([0.2, 0.45, 1.0, 1.0])  # the paper's blue for estimated positions
GHOST_OPACITY = 0.45


@dataclass(frozen=True)
class ViewNames:
    """What the view looks for in the model (the names in assets/cell.xml)."""

    wrist_camera: str = "wrist"
    gel_camera: str = "gel"
    plug: str = "plug"
    focus: tuple[str, ...] = ("base", "hub")  # bodies (with everything below them) the default view frames
    groups: tuple[int, ...] = (0, 1, 2, 3)  # every geom group of the cell is visual


def _pose(position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = np.reshape(rotation, (3, 3)), position
    return pose


class CellView:
    """A meshcat picture of a MuJoCo cell, kept in step with its ``MjData``."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, live: bool = False,
                 names: ViewNames = ViewNames(), fov_deg: float = 40.0) -> None:
        self.model, self.names, self.fov_deg = model, names, fov_deg
        self.window = Recorder(start_server() if live else None)
        self.vis = meshcat.Visualizer(window=self.window)
        self.vis["/Grid"].set_property("visible", False)
        self.vis["/Axes"].set_property("visible", False)
        self.mirror = mirror.Mirror(self.vis, model, groups=names.groups)
        self._plug = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, names.plug)
        self._ghosts = self._make_ghost() if self._plug >= 0 else []
        self._cameras = self._make_frustums()
        self.update(data)
        self.target, self.eye = self.default_view(data)
        mirror.look_at(self.vis, self.target, self.eye, fov_deg)

    # -- building -------------------------------------------------------------------------------
    def _make_ghost(self) -> list[tuple[str, mirror.GeomView]]:
        ghosts = []
        for view in self.mirror.geoms_of_body(self._plug):
            shape, _ = mirror.geom_shape(self.model, view.geom)
            path = f"{self.mirror.root}/ghost/{view.path.rsplit('/', 1)[-1]}"
            self.vis[path].set_object(shape, mirror.material(GHOST_RGBA, GHOST_OPACITY))
            self.vis[path].set_property("visible", False)
            ghosts.append((path, view))
        return ghosts

    def _make_frustums(self) -> list[tuple[str, int]]:
        cameras = []
        for name, depth, color in ((self.names.wrist_camera, 0.08, 0xffcc00), (self.names.gel_camera, 0.02, 0xff00cc)):
            cam = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, name)
            if cam >= 0:
                path = f"{self.mirror.root}/frustum_{name}"
                mirror.frustum(self.vis, path, np.eye(4), float(self.model.cam_fovy[cam]), depth=depth, color=color)
                cameras.append((path, cam))
        return cameras

    def default_view(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Target and eye that frame the focus bodies: the robot, the hub and the plug fill the view."""
        views = [v for name in self.names.focus
                 if (body := mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name)) >= 0
                 for v in self.mirror.geoms_of_body(body)] or self.mirror.views
        centres = np.array([data.geom_xpos[v.geom] for v in views])
        radii = np.array([self.model.geom_rbound[v.geom] for v in views])[:, None]
        low, high = (centres - radii).min(axis=0), (centres + radii).max(axis=0)
        target = (low + high) / 2
        radius = np.linalg.norm(high - low) / 2
        direction = np.array([0.35, -1.0, 0.55]) / np.linalg.norm([0.35, -1.0, 0.55])
        return target, target + direction * radius / np.sin(np.radians(self.fov_deg) / 2) * 0.8

    # -- state ----------------------------------------------------------------------------------
    def poses(self, data: mujoco.MjData, ghost_offset: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Every meshcat path's pose for this state; the ghost plug sits ``ghost_offset`` (m) from the plug."""
        poses = self.mirror.poses(data)
        for path, cam in self._cameras:
            poses[path] = _pose(data.cam_xpos[cam], data.cam_xmat[cam])
        if ghost_offset is not None:
            shift = np.eye(4)
            shift[:3, 3] = ghost_offset
            for path, view in self._ghosts:
                poses[path] = shift @ poses[view.path]
        return poses

    def update(self, data: mujoco.MjData, ghost_offset: np.ndarray | None = None) -> None:
        """Move everything to ``data``'s state; show the ghost plug when an offset is given."""
        for path, pose in self.poses(data, ghost_offset).items():
            self.vis[path].set_transform(pose)
        for path, _ in self._ghosts:
            self.vis[path].set_property("visible", ghost_offset is not None)

    def animate(self, frames: int, state_at: Callable[[int], mujoco.MjData], fps: float = 2.0,
                ghost_offsets: Sequence[np.ndarray] | None = None) -> None:
        """Record ``frames`` states as a meshcat animation (the viewer's Animations panel plays it).

        ``state_at(i)`` returns the MjData of frame i; ``ghost_offsets[i]`` places the ghost plug.
        """
        animation = meshcat.animation.Animation(default_framerate=fps)
        for i in range(frames):
            offset = None if ghost_offsets is None else np.asarray(ghost_offsets[i], float)
            poses = self.poses(state_at(i), offset)
            with animation.at_frame(self.vis, i) as frame:
                for path, pose in poses.items():
                    frame[path].set_transform(pose)
        for path, _ in self._ghosts:
            self.vis[path].set_property("visible", ghost_offsets is not None)
        self.vis.set_animation(animation, play=True, repetitions=1)

    # -- output ---------------------------------------------------------------------------------
    def html(self) -> str:
        return self.window.html()

    def save(self, path: str | Path) -> Path:
        """Write the static page atomically (a temporary file, then a rename)."""
        return files.write_text(path, self.html())

    def show(self, height: int = 480):
        """An IPython display object: the live server's page if there is one, else the static page."""
        from IPython.display import HTML, IFrame

        if self.window.live:  # through the Jupyter server's proxy when a Jupyter server runs this kernel
            return IFrame(jupyter.browser_url(self.window.web_url), width="100%", height=height)
        srcdoc = self.html().replace("&", "&amp;").replace('"', "&quot;")
        return HTML(f'<div><iframe srcdoc="{srcdoc}" style="width: 100%; height: {height}px; border: none">'
                    '</iframe></div>')

    def close(self) -> None:
        """Stop the live server, if any (it also stops when Python exits)."""
        if self.window.live:
            stop_server(self.window.live)
            self.window.live = None
