"""The cell's settings, with the paper's values as defaults ("Data collection", "Experiment 2")."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

from tsnvae_lite.limits import check_seed
from tsnvae_lite.sim.scene import MAX_OFFSET_Y, MAX_YAW

CAMERA_RESOLUTIONS = (64, 128, 224)  # px: 64 is the kit's default, 224 the paper's ResNet input
OFFSCREEN_PX = 480  # px: the height of the offscreen buffer assets/cell.xml gives (<global offheight>)


@dataclass(frozen=True)
class CellConfig:
    """Everything that fixes an episode of the data protocol and the arm's control loop.

    Lengths in metres, times in seconds, velocities in m/s. The collector records it in every
    data file's metadata, so a file says how it was made.
    """

    collect_period: float = 0.5  # Δt, s: actions at 2 Hz during data collection (paper: 20 steps in 10 s)
    control_period: float = 0.05  # Δt, s: 20 Hz proportional control, u_t = α (x_g - x_t) (Experiment 2)
    action_range: float = 0.01  # u_max, m/s: random actions uniform in ±u_max in X and Y
    steps: int = 20  # H, transitions an episode
    episodes: int = 30  # N, episodes in the paper's dataset
    grasp_offset: float = 0.003  # m: in-hand offset of the plug, uniform in ±3 mm along X and Y
    camera_resolution: int = 64  # px, square wrist-camera image (64, 128 or 224)
    camera_field: float = 56.0  # deg: the wrist camera's square field of view (docs/experiments.md#camera-field)
    camera_supersample: int = 1  # k: each wrist-camera pixel averages k x k rendered samples (1: one sample)
    mask_robot: bool = True  # blank the wrist camera's pixels that show the gripper, fingers and plug (sim/camera.py)
    seed: int = 0  # seeds every draw of a collection run: grasps and actions
    tactile_resolution: int = 64  # px, square gel-camera depth image
    hover_height: float = 0.005  # m: plug tip above the hub's top face at the insertion position
    workspace_half_width: float = 0.025  # m: the safety box, ± this around the target socket in X and Y
    max_speed: float = 0.1  # m/s: commands faster than this are refused (a UR speed limit, set low)
    ik_substep: float = 0.05  # s: the velocity controller's internal period (the UR's is 2 ms; 50 ms tracks
    #                           the straight line to 1e-6 m, see tests/test_sim_arm.py)
    grasp_yaw: float = 0.0  # θ_g, rad: in-hand yaw uniform in ±θ_g (0: the paper's cell, X and Y only)
    yaw_action_range: float = 0.0  # ω_max, rad/s: random yaw-rate actions uniform in ±ω_max (0: X and Y only)
    yaw_limit: float = math.radians(45)  # rad: the TCP's yaw from the socket's, ± this (the wrist's safety range)
    max_yaw_rate: float = 0.5  # rad/s: yaw-rate commands faster than this are refused

    @classmethod
    def full_pose(cls, **settings) -> "CellConfig":
        """The full-pose protocol in the plane: X, Y and yaw (docs/experiments.md#grasp-yaw)."""
        return replace(cls(**settings), **{k: v for k, v in FULL_POSE.items() if k not in settings})

    @property
    def is_full_pose(self) -> bool:
        """Whether the grasp, the actions and the positions have a yaw (the latent's D is 3, not 2)."""
        return self.grasp_yaw > 0

    def __post_init__(self) -> None:
        check_seed(self.seed)
        if self.camera_resolution not in CAMERA_RESOLUTIONS:
            raise ValueError(f"camera_resolution={self.camera_resolution!r}: use one of {CAMERA_RESOLUTIONS} px.")
        for name in ("collect_period", "control_period", "action_range", "ik_substep", "max_speed",
                     "workspace_half_width", "hover_height"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}={getattr(self, name)!r}: it must be positive.")
        if not 0 <= self.grasp_offset <= MAX_OFFSET_Y:
            raise ValueError(f"grasp_offset={self.grasp_offset!r} m: use 0 to {MAX_OFFSET_Y} m (the paper: 0.003), "
                             f"so the plug stays on the gel.")
        if self.steps < 1 or self.episodes < 1:
            raise ValueError(f"episodes={self.episodes!r}, steps={self.steps!r}: both must be at least 1.")
        if not 20 <= self.camera_field <= 120:  # also NaN
            raise ValueError(f"camera_field={self.camera_field!r} deg: use 20 to 120 deg (the kit's 56), so the "
                             f"camera sees the hub and not its own gripper alone.")
        if not (isinstance(self.camera_supersample, int) and 1 <= self.camera_supersample
                and self.camera_resolution * self.camera_supersample <= OFFSCREEN_PX):
            raise ValueError(f"camera_supersample={self.camera_supersample!r}: use a whole number from 1 (one sample) "
                             f"to {OFFSCREEN_PX // self.camera_resolution} at {self.camera_resolution} px, so the "
                             f"rendered image fits the scene's {OFFSCREEN_PX} px offscreen buffer.")
        if self.tactile_resolution < 8:
            raise ValueError(f"tactile_resolution={self.tactile_resolution!r} px: use at least 8 (64 is the default).")
        if self.collect_period * self.action_range > self.workspace_half_width:  # else most draws leave the box
            raise ValueError(f"collect_period={self.collect_period!r} s: a random action then moves up to "
                             f"{self.collect_period * self.action_range * 1000:.0f} mm a step, more than the ±"
                             f"{self.workspace_half_width * 1000:.0f} mm workspace; use at most "
                             f"{self.workspace_half_width / self.action_range:g} s.")
        if self.action_range > self.max_speed:
            raise ValueError(f"action_range={self.action_range} m/s exceeds max_speed={self.max_speed} m/s; "
                             f"raise max_speed or lower action_range.")
        self._check_yaw()

    def _check_yaw(self) -> None:
        for name in ("grasp_yaw", "yaw_action_range", "yaw_limit", "max_yaw_rate"):
            if not getattr(self, name) >= 0:  # also NaN
                raise ValueError(f"{name}={getattr(self, name)!r}: it must be 0 or positive (radians, rad/s).")
        if (self.grasp_yaw > 0) != (self.yaw_action_range > 0):
            raise ValueError(f"grasp_yaw={self.grasp_yaw!r} rad, yaw_action_range={self.yaw_action_range!r} rad/s: "
                             f"give both (the full-pose cell, CellConfig.full_pose()) or neither (the paper's cell).")
        if not self.grasp_yaw <= min(MAX_YAW, self.yaw_limit):
            raise ValueError(f"grasp_yaw={self.grasp_yaw!r} rad: at most {min(MAX_YAW, self.yaw_limit):.3f} rad "
                             f"({math.degrees(min(MAX_YAW, self.yaw_limit)):.0f} deg), "
                             "the gel's and the wrist's limit.")
        if self.yaw_action_range > self.max_yaw_rate:
            raise ValueError(f"yaw_action_range={self.yaw_action_range} rad/s exceeds max_yaw_rate={self.max_yaw_rate} "
                             f"rad/s; raise max_yaw_rate or lower yaw_action_range.")

    def to_dict(self) -> dict:
        return asdict(self)


# Beyond the paper, the full-pose protocol's yaw; the rest are the paper's (docs/experiments.md#grasp-yaw).
# θ_g = 20 deg: the receptacle's chamfer turns smaller yaws in, so only there does an uncompensated grasp
# mostly fail (it is also the gel's limit, scene.MAX_YAW). ω_max: a walk's yaw spreads as far as the grasps'.
FULL_POSE = {"grasp_yaw": math.radians(20), "yaw_action_range": 0.3}
