"""The simulated cell: one object that the data protocol, the controllers and the viewers use.

    cell = Cell(CellConfig())
    cell.reset(GraspPose(0.001, -0.002))        # arm at the insertion position for this grasp
    image = cell.camera_image()                  # (64, 64, 3) uint8, the wrist camera
    depth = cell.gel_depth()                     # (64, 64) float32 m, the camera behind the gel
    tactile = cell.tactile_image()               # (64, 64, 3) uint8, the GelSight model of that depth
    cell.step([0.01, -0.005], cell.config.collect_period)   # m/s for 0.5 s
    result = cell.insert()                       # physics decides; result.error_mm

``cell.model`` and ``cell.data`` are the MuJoCo model and data, for viewers that mirror the geoms.
Positions are world-frame metres; the controller only ever sees images. In the full-pose cell
(``CellConfig.full_pose()``) poses and actions carry a yaw too: (x m, y m, yaw rad), (m/s, m/s, rad/s).
"""

from __future__ import annotations

import numpy as np

from tsnvae_lite.control import wrapped
from tsnvae_lite.gl import mujoco
from tsnvae_lite.sim import gelsight, scene
from tsnvae_lite.sim.arm import VelocityController, WorkspaceError, rotation_z
from tsnvae_lite.sim.camera import WRIST_CAMERA, GelCamera, WristCamera, plane_motion, robot_mask, snapshot
from tsnvae_lite.sim.config import CellConfig
from tsnvae_lite.sim.insertion import InsertionConfig, InsertionResult, InsertionSim
from tsnvae_lite.sim.scene import GraspPose

# The held tool orientation: the plug's frame with z up and its 12 mm side along world Y.
TOOL_ROTATION = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
# m below the port's top: the plane whose homography best predicts a rendered move (docs/experiments.md#camera-warp)
MOTION_PLANE_DEPTH = 0.01


def tool_yaw(rotation: np.ndarray) -> float:
    """rad: a TCP orientation's (3x3, or the rotation of a 4x4 pose) turn about the vertical from TOOL_ROTATION."""
    turn = np.asarray(rotation, float)[:3, :3] @ TOOL_ROTATION.T
    return float(np.arctan2(turn[1, 0], turn[0, 0]))


def insertion_position(socket_xy: np.ndarray, tcp_xy: np.ndarray, tip_xy: np.ndarray) -> np.ndarray:
    """The TCP XY (m) that puts the plug's tip on the socket's axis: x_g = tcp + (socket - tip).

    ``tcp_xy`` and ``tip_xy`` are measured together at any one pose; with the orientation held
    the tip's offset from the TCP, tip - tcp, is the grasp's and does not change as the arm moves.
    Arrays broadcast, shape (..., 2).
    """
    return tcp_xy + (socket_xy - tip_xy)


def sensor_config(config: CellConfig) -> gelsight.SensorConfig:
    """The GelSight model of this cell's finger: its gel field, thickness and camera distance.

    The finger's square 24 mm field is larger than the sensor lesson's default 18 x 14 mm, so that
    the whole face of the plug body stays in view over the ±3 mm grasp offsets.
    """
    return gelsight.SensorConfig(field_mm=(scene.GEL_FIELD * 1000,) * 2, thickness_mm=scene.GEL_THICKNESS * 1000,
                                 camera_distance_mm=scene.GEL_SURFACE_DISTANCE * 1000,
                                 resolution=(config.tactile_resolution,) * 2, seed=config.seed)


class Cell:
    """The UR5e, gripper, GelSight finger, plug and hub, with velocity control and insertion."""

    def __init__(self, config: CellConfig = CellConfig(), insertion: InsertionConfig | None = None):
        self.config = config
        self.model = scene.build_model()
        camera = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, WRIST_CAMERA)
        self.model.cam_fovy[camera] = config.camera_field
        self._controller = VelocityController(self.model, "tcp", config.ik_substep)
        self.data = self._controller.data
        self._ids = {name: mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, name)
                     for name in ("tcp", "plug_tip", "socket", "gel_centre")}
        mujoco.mj_forward(self.model, self.data)
        # m, world: the target port's axis at its top
        self.socket_position = self.data.site_xpos[self._ids["socket"]].copy()
        self._insertion = InsertionSim(insertion or InsertionConfig(start_height=config.hover_height,
                                                                     yaw=config.is_full_pose))
        self._wrist: WristCamera | None = None
        self._gel: GelCamera | None = None
        self.sensor = gelsight.TactileSensor(sensor_config(config))
        self.grasp = GraspPose()
        self.reset(self.grasp)

    # --- state --------------------------------------------------------------------------------
    @property
    def workspace(self) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) XY corners of the safety box, m."""
        half = self.config.workspace_half_width
        centre = self.socket_position[:2]
        return centre - half, centre + half

    def tcp_position(self) -> np.ndarray:
        """True end-effector (tool centre point) position, (3,) m. For evaluation, not for control."""
        return self.data.site_xpos[self._ids["tcp"]].copy()

    def tcp_rotation(self) -> np.ndarray:
        """(3, 3) orientation of the tool frame in the world; held constant by :meth:`step` but for its yaw."""
        return self.data.site_xmat[self._ids["tcp"]].reshape(3, 3).copy()

    def tcp_yaw(self) -> float:
        """rad: the tool's turn about the vertical from the socket's orientation (0 in the paper's cell)."""
        return tool_yaw(self.tcp_rotation())

    def tcp_pose(self) -> np.ndarray:
        """The TCP's (x m, y m) in the paper's cell, (x m, y m, yaw rad) in the full-pose one."""
        xy = self.tcp_position()[:2]
        return np.append(xy, self.tcp_yaw()) if self.config.is_full_pose else xy

    def plug_yaw_error(self) -> float:
        """rad: the plug's turn about its axis against the socket's, the tool's yaw plus the grasp's."""
        return float(wrapped(self.tcp_yaw() + self.grasp.yaw))

    def plug_tip_position(self) -> np.ndarray:
        """(3,) m, the plug's tip on its axis."""
        return self.data.site_xpos[self._ids["plug_tip"]].copy()

    def insertion_position(self, grasp: GraspPose | None = None) -> np.ndarray:
        """TCP XY (m) that puts the plug's axis on the socket's axis (and, in the full-pose cell, the yaw
        (rad) that squares the plug to it: (x, y, yaw)). For evaluation, not for control.

        For the current grasp it is computed from the simulator's state (the TCP and the plug's tip
        where they are now); for another ``grasp``, from its in-hand offsets. Orientation is held, so
        the tip's offset from the TCP is the same everywhere (see :func:`insertion_position`).
        """
        socket = self.socket_position[:2]
        if self.config.is_full_pose:  # the tool turned by -yaw carries the tip's offset round with it
            grasp = grasp or self.grasp
            offset = rotation_z(-grasp.yaw)[:2, :2] @ np.array([grasp.offset_x, grasp.offset_y])
            return np.append(socket - offset, -grasp.yaw)
        if grasp is None:
            return insertion_position(socket, self.tcp_position()[:2], self.plug_tip_position()[:2])
        return insertion_position(socket, np.zeros(2), np.array([grasp.offset_x, grasp.offset_y]))

    def positioning_error(self) -> np.ndarray:
        """Plug axis minus socket axis, (2,) m, from the simulator's state."""
        return self.plug_tip_position()[:2] - self.socket_position[:2]

    # --- motion -------------------------------------------------------------------------------
    def reset(self, grasp: GraspPose, start_xy: np.ndarray | None = None,
              noise_seed: int | tuple[int, ...] | None = None) -> None:
        """Grasp the plug with ``grasp`` and put the arm at ``start_xy`` (TCP, m) at the hover height.

        The default start is the insertion position for this grasp: the paper's episodes start
        with the plug just pulled out of the socket. The MuJoCo data start afresh (time, velocities,
        the solver's warm start) and the arm reaches from its home seed, so the pose depends on
        nothing simulated before. ``noise_seed`` reseeds the tactile sensor's noise, so that what
        follows does not depend on the images taken before either (an evaluation trial); without it
        the noise runs on (a data collection's later episodes).
        """
        if noise_seed is not None:
            self.sensor.rng = np.random.default_rng(noise_seed)
        if grasp.yaw and not self.config.is_full_pose:
            raise ValueError(f"grasp yaw {grasp.yaw!r} rad: this cell holds the plug square (the paper's X and Y); "
                             f"build it with CellConfig.full_pose() for a yawed grasp.")
        self.grasp = grasp
        scene.apply_grasp(self.model, grasp)
        start = self.insertion_position(grasp) if start_xy is None else np.asarray(start_xy, float).reshape(-1)
        if start.shape != (len(self.tcp_pose()),):
            raise ValueError(f"start {start.tolist()}: give the TCP's {self._pose_names()}.")
        self._check_inside(start[:2], "the start position")
        rotation = TOOL_ROTATION
        if self.config.is_full_pose:
            self._check_yaw(float(start[2]), "the start yaw")
            rotation = rotation_z(float(start[2])) @ TOOL_ROTATION
        target = np.array([start[0], start[1], self.socket_position[2] + self.config.hover_height])
        mujoco.mj_resetData(self.model, self.data)  # no time, velocity or warm start left by a student's mj_step
        error = self._controller.reach(target, rotation)
        if error > 1e-5:
            raise RuntimeError(f"the arm could not reach {target} m (residual {error:.2e}); "
                               "keep the start inside the workspace.")
        mujoco.mj_forward(self.model, self.data)

    def _pose_names(self) -> str:
        return "(x m, y m, yaw rad)" if self.config.is_full_pose else "(x m, y m)"

    def _check_yaw(self, yaw: float, what: str) -> None:
        limit = self.config.yaw_limit
        if not abs(yaw) <= limit + 1e-9:
            raise WorkspaceError(f"{what} {np.degrees(yaw):+.2f} deg is outside the wrist's yaw range ±"
                                 f"{np.degrees(limit):.0f} deg (CellConfig.yaw_limit); the command was refused and "
                                 f"the arm did not move.")

    def _check_inside(self, xy: np.ndarray, what: str) -> None:
        low, high = self.workspace
        if np.any(xy < low - 1e-9) or np.any(xy > high + 1e-9):
            raise WorkspaceError(
                f"{what} ({xy[0]:+.4f}, {xy[1]:+.4f}) m is outside the workspace box "
                f"X [{low[0]:+.4f}, {high[0]:+.4f}], Y [{low[1]:+.4f}, {high[1]:+.4f}] m "
                f"(±{self.config.workspace_half_width * 1000:.0f} mm around the target socket); "
                f"the command was refused and the arm did not move. Command a velocity that stays inside.")

    def step(self, velocity_xy, period: float | None = None) -> np.ndarray:
        """Follow the reference velocity ``velocity_xy`` (m/s, X and Y; and rad/s, yaw, in the full-pose cell) for
        ``period`` s; returns the new TCP pose (:meth:`tcp_pose`).

        ``period`` defaults to the collection period (0.5 s). A command that would leave the
        workspace box (or the yaw range) or exceed ``max_speed`` (or ``max_yaw_rate``) raises
        :class:`WorkspaceError` before moving.
        """
        period = self.config.collect_period if period is None else float(period)
        if not period > 0:
            raise ValueError(f"period={period!r} s: it must be positive (0.5 s to collect, 0.05 s to control).")
        command = np.asarray(velocity_xy, dtype=float).reshape(-1)
        if command.shape != (len(self.tcp_pose()),):
            units = "(m/s, m/s, rad/s)" if self.config.is_full_pose else "(m/s, m/s)"
            raise ValueError(f"velocity {command.tolist()}: give {units} for this cell's {self._pose_names()}.")
        if not np.all(np.isfinite(command)):
            raise WorkspaceError(f"velocity {command} is not finite; the command was refused.")
        velocity, yaw_rate = command[:2], float(command[2]) if self.config.is_full_pose else 0.0
        speed = float(np.hypot(*velocity))
        if speed > self.config.max_speed:
            raise WorkspaceError(f"speed {speed:.4f} m/s exceeds the limit {self.config.max_speed} m/s; "
                                 f"the command was refused. Scale the command down (e.g. clip it).")
        if abs(yaw_rate) > self.config.max_yaw_rate:
            raise WorkspaceError(f"yaw rate {yaw_rate:.4f} rad/s exceeds the limit {self.config.max_yaw_rate} rad/s; "
                                 f"the command was refused. Scale the command down (e.g. clip it).")
        here = self.tcp_position()[:2]
        self._check_inside(here + velocity * period,
                           f"the commanded end point (from {here.round(4)} m at {velocity} m/s for {period} s)")
        if yaw_rate:
            self._check_yaw(self.tcp_yaw() + yaw_rate * period, "the commanded end yaw")
        self._controller.move(velocity, period, yaw_rate)
        mujoco.mj_forward(self.model, self.data)
        return self.tcp_pose()

    def would_stay_inside(self, velocity_xy, period: float | None = None) -> bool:
        """True when :meth:`step` would accept this command's end point (and end yaw)."""
        period = self.config.collect_period if period is None else period
        low, high = self.workspace
        command = np.asarray(velocity_xy, float).reshape(-1)
        end = self.tcp_position()[:2] + command[:2] * period
        inside = bool(np.all(end >= low) and np.all(end <= high))
        if self.config.is_full_pose:
            inside = inside and abs(self.tcp_yaw() + float(command[2]) * period) <= self.config.yaw_limit
        return inside

    # --- sensing ------------------------------------------------------------------------------
    def camera_image(self) -> np.ndarray:
        """The wrist camera's frame, (R, R, 3) uint8 with R = config.camera_resolution.

        With ``config.mask_robot`` the pixels that can show the robot itself are black: the mask is the
        union over the grasps at the corners, edges and centre of ±``config.grasp_offset``.
        """
        if self._wrist is None:
            self._wrist = WristCamera(self.model, self.config.camera_resolution, self.robot_mask(),
                                      self.config.camera_supersample)
        return self._wrist.render(self.data)

    def camera_motion(self) -> np.ndarray:
        """(2, 3, 3): the wrist camera's view after a TCP move in X and Y, orientation held, as the homography
        of the plane ``MOTION_PLANE_DEPTH`` under the port's top (:func:`tsnvae_lite.sim.camera.plane_motion`),
        for the tool at yaw 0. Turned by θ, the tool sees a move t through the same matrices applied to
        R_z(θ)ᵀ t: a turn about the vertical changes neither the camera's height nor the plane's normal."""
        motion = plane_motion(self.model, self.data, self.config.camera_resolution,
                              self.socket_position[2] - MOTION_PLANE_DEPTH)
        if not self.config.is_full_pose:
            return motion
        turn = rotation_z(self.tcp_yaw())[:2, :2]  # back to yaw 0: G_j(0) = Σ_k R_kj G_k(θ)
        return np.einsum("kj,kab->jab", turn, motion)

    def robot_mask(self) -> np.ndarray | None:
        """(R, R) bool, the wrist camera's pixels blanked (see :func:`tsnvae_lite.sim.camera.robot_mask`), or None."""
        if not self.config.mask_robot:
            return None
        # A 5 x 5 grid over the grasp range: between the corners of a 3 x 3 one, a grasp could still
        # show a finger's edge 1 px outside it (with the 56 deg wrist camera).
        offsets = np.linspace(-self.config.grasp_offset, self.config.grasp_offset, 5)
        yaws = np.linspace(-self.config.grasp_yaw, self.config.grasp_yaw, 5) if self.config.is_full_pose else [0.0]
        grasps = [GraspPose(float(x), float(y), float(yaw)) for x in offsets for y in offsets for yaw in yaws]
        try:
            return robot_mask(self.model, self.data, grasps, self.config.camera_resolution)
        finally:  # put the plug and fingers back for the grasp in use
            scene.apply_grasp(self.model, self.grasp)
            mujoco.mj_forward(self.model, self.data)

    def gel_depth(self) -> np.ndarray:
        """Depth seen by the camera inside the GelSight finger, (T, T) float32 m, T = config.tactile_resolution.

        The gel and the housing are hidden from it, so where the plug presses into the gel the
        depth is less than :attr:`gel_surface_distance`; elsewhere it sees nothing near.
        """
        if self._gel is None:
            self._gel = GelCamera(self.model, self.config.tactile_resolution)
        return self._gel.render(self.data)

    def view(self, camera: str = "overview", width: int = 480, height: int = 360) -> np.ndarray:
        """An RGB picture of the cell from a fixed camera: "overview", "closeup" (or "wrist", "gel")."""
        return snapshot(self.model, self.data, camera, width, height)

    def tactile_image(self) -> np.ndarray:
        """The GelSight finger's image of the plug, (T, T, 3) uint8: :attr:`sensor` applied to :meth:`gel_depth`.

        Its noise comes from the sensor's own generator, seeded by ``config.seed``.
        """
        return self.sensor.render(self.gel_depth(), self.gel_surface_distance)

    gel_surface_distance = GelCamera.surface_distance  # m, gel camera to the gel's free surface
    gel_thickness = GelCamera.thickness  # m; indentation = clip(surface_distance - depth, 0, thickness)
    gel_field = scene.GEL_FIELD  # m, side of the square the gel camera sees on the gel surface (24 mm)

    # --- insertion ----------------------------------------------------------------------------
    def insert(self) -> InsertionResult:
        """Descend from the current pose and let contact physics decide; the arm's pose is unchanged.

        The result carries success, the positioning error (plug axis to socket axis, mm) and the
        depth reached.
        """
        if self.config.is_full_pose:
            return self._insertion.trial(self.positioning_error(), self.plug_yaw_error())
        return self._insertion.trial(self.positioning_error())

    def close(self) -> None:
        """Free the renderers' GL contexts (MuJoCo also frees them when the cell is garbage-collected)."""
        for camera in (self._wrist, self._gel):
            if camera is not None:
                camera.close()
        self._wrist = self._gel = None

    def __enter__(self) -> "Cell":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
