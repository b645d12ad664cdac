"""The UR5e: its published kinematics, and Cartesian velocity control in X and Y (and yaw).

Control follows the UR5e's built-in Cartesian velocity mode, which the paper used: the caller
gives a reference velocity (m/s) and the joints follow. Here the joints follow by differential
inverse kinematics with mink: each internal period it solves a small QP for the joint velocity
that moves the tool centre point along the commanded straight line while holding orientation (or
turning it about the vertical at the commanded yaw rate) and height, subject to the joint limits and the
joints' 180 deg/s speed limit (mink's ConfigurationLimit and VelocityLimit, solved by daqp). We chose mink
over a hand-written damped pseudo-inverse because it enforces both limits as hard constraints, not by
clipping afterwards, and it is a maintained library the students can read.

The arm is kinematic: the solved joint velocity is integrated straight into ``qpos``. That is a
faithful model of a position-controlled industrial arm tracking its own Cartesian reference (the
UR's controller does exactly this at 500 Hz) and is far faster than simulating motor dynamics.
"""

from __future__ import annotations

import math

import numpy as np

# Published standard DH table of the UR5e (Universal Robots), metres and radians.
DH_D = (0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996)
DH_A = (0.0, -0.425, -0.3922, 0.0, 0.0, 0.0)
DH_ALPHA = (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0)
JOINTS = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
JOINT_LIMITS = np.array([[-2 * math.pi, 2 * math.pi]] * 2 + [[-math.pi, math.pi]] + [[-2 * math.pi, 2 * math.pi]] * 3)
JOINT_SPEED_LIMIT = math.pi  # rad/s, 180 deg/s for every UR5e joint
# A tool-down, elbow-up seed near the hub (flange x_f = world Y, y_f = world X, z_f = -Z).
HOME_Q = np.array([0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0])


def rotation_z(angle: float) -> np.ndarray:
    """3x3 rotation by ``angle`` (rad) about the world's vertical."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class WorkspaceError(ValueError):
    """A command that would take the tool outside the safety box, or faster than allowed."""


def dh_forward(q: np.ndarray) -> np.ndarray:
    """4x4 pose of the flange (DH frame 6) in the base frame: prod_i Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)."""
    pose = np.eye(4)
    for qi, d, a, alpha in zip(q, DH_D, DH_A, DH_ALPHA, strict=True):
        c, s, ca, sa = math.cos(qi), math.sin(qi), math.cos(alpha), math.sin(alpha)
        pose = pose @ np.array([[c, -s * ca, s * sa, a * c],
                                [s, c * ca, -c * sa, a * s],
                                [0.0, sa, ca, d],
                                [0.0, 0.0, 0.0, 1.0]])
    return pose


class VelocityController:
    """Moves a site at a commanded XY velocity by differential IK (mink), holding its orientation and height.

    ``configuration`` owns the MjData the cell renders from, so after a move the joint angles are
    already in place; call ``mujoco.mj_forward`` before reading cameras.
    """

    def __init__(self, model, site: str = "tcp", substep: float = 0.05):
        import mink

        self.model = model
        self.site = site
        self.substep = substep
        self.configuration = mink.Configuration(model, HOME_Q.copy())
        self.task = mink.FrameTask(site, "site", position_cost=1.0, orientation_cost=1.0, lm_damping=1e-6)
        self.limits = [mink.ConfigurationLimit(model),
                       mink.VelocityLimit(model, {name: JOINT_SPEED_LIMIT for name in JOINTS})]
        self._rotation = np.eye(3)
        self._height = 0.0

    @property
    def data(self):
        return self.configuration.data

    def site_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(position (3,), rotation (3, 3)) of the controlled site in the world frame."""
        pose = self.configuration.get_transform_frame_to_world(self.site, "site")
        return pose.translation().copy(), pose.rotation().as_matrix().copy()

    def _solve_towards(self, position: np.ndarray, dt: float, yaw: float = 0.0) -> None:
        import mink

        rotation = self._rotation if yaw == 0 else rotation_z(yaw) @ self._rotation
        self.task.set_target(mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(rotation), position))
        velocity = mink.solve_ik(self.configuration, [self.task], dt, "daqp", limits=self.limits)
        self.configuration.integrate_inplace(velocity, dt)

    def reach(self, position: np.ndarray, rotation: np.ndarray, tolerance: float = 1e-7,
              iterations: int = 200) -> float:
        """Move (teleport, from the home seed) to ``position`` with ``rotation``; returns the remaining error, m.

        Always starting from the same seed makes resets deterministic. Orientation and height
        given here are the ones every later :meth:`move` holds.
        """
        self.configuration.update(HOME_Q.copy())
        self._rotation = np.asarray(rotation, float).copy()
        self._height = float(position[2])
        error = math.inf
        for _ in range(iterations):
            self._solve_towards(np.asarray(position, float), 0.1)
            here, rot = self.site_pose()
            error = float(np.linalg.norm(here - position) + 0.01 * np.linalg.norm(rot - self._rotation))
            if error < tolerance:
                break
        return error

    def move(self, velocity_xy: np.ndarray, duration: float, yaw_rate: float = 0.0) -> None:
        """Follow ``velocity_xy`` (m/s) for ``duration`` s along a straight line at the held height, turning
        the held orientation about the vertical through the site at ``yaw_rate`` (rad/s)."""
        start, _ = self.site_pose()
        start[2] = self._height
        velocity = np.array([velocity_xy[0], velocity_xy[1], 0.0])
        n = max(1, math.ceil(duration / self.substep - 1e-9))
        dt = duration / n
        for i in range(1, n + 1):
            self._solve_towards(start + velocity * dt * i, dt, yaw_rate * dt * i)
        if yaw_rate:
            self._rotation = rotation_z(yaw_rate * duration) @ self._rotation
