import numpy as np
import pytest

from tsnvae_lite.control import ControlConfig, limit_speed, p_control, run


class PointMass:
    """A plant whose 'image' is its position: x_{t+1} = x_t + Δt u_t (eq:transition_prior's mean)."""

    def __init__(self, start):
        self.x = np.asarray(start, float)

    def camera_image(self):
        return self.x.copy()

    def step(self, velocity_xy, period):
        self.x = self.x + period * np.asarray(velocity_xy)
        return self.x


class AxisAlignedLatent:
    """A synthetic latent: the true position, shifted (the latent's origin need not be the robot's)."""

    shift = np.array([0.004, -0.007])

    def position(self, image):
        return image + self.shift

    def goal(self, tactile):
        return tactile + self.shift


def test_p_control_is_alpha_times_the_error():
    assert np.allclose(p_control([0.01, 0.0], [0.0, 0.02], alpha=2.0), [0.02, -0.04])


def test_speed_limit_keeps_the_direction():
    u = limit_speed(np.array([0.3, 0.4]), 0.05)
    assert np.isclose(np.linalg.norm(u), 0.05) and np.allclose(u / np.linalg.norm(u), [0.6, 0.8])


def test_controller_converges_on_a_synthetic_latent():
    plant, goal = PointMass([0.02, -0.015]), np.array([-0.001, 0.002])
    trajectory = run(plant, AxisAlignedLatent(), goal)
    assert trajectory.converged
    assert np.linalg.norm(plant.x - goal) < ControlConfig().tolerance
    # α = 1 at 20 Hz shrinks the error by 0.95 a step: about 123 steps from 27 mm to the 0.05 mm tolerance
    assert 115 <= len(trajectory.commands) <= 130
    assert np.isclose(trajectory.seconds, len(trajectory.commands) * 0.05)


def test_step_limit_stops_a_controller_that_cannot_converge():
    trajectory = run(PointMass([0.02, 0.0]), AxisAlignedLatent(), np.zeros(2), ControlConfig(max_steps=5))
    assert not trajectory.converged and len(trajectory.commands) == 5


def test_bad_settings_name_the_field():
    with pytest.raises(ValueError, match="alpha=-1"):
        ControlConfig(alpha=-1)


def test_in_full_pose_the_yaw_error_is_wrapped_and_the_yaw_rate_clipped():
    from tsnvae_lite.control import pose_error, wrapped

    assert wrapped(np.radians(190)) == pytest.approx(np.radians(-170))
    np.testing.assert_allclose(pose_error([0.0, 0.0, np.radians(170)], [0.001, 0.0, np.radians(-170)]),
                               [-0.001, 0.0, np.radians(-20)])
    plant, goal = PointMass([0.01, -0.005, np.radians(12)]), np.array([0.0, 0.002, np.radians(-8)])
    trajectory = run(plant, AxisAlignedLatent3(), goal)
    assert trajectory.converged and abs(plant.x[2] - goal[2]) < ControlConfig().yaw_tolerance
    assert np.linalg.norm(plant.x[:2] - goal[:2]) < ControlConfig().tolerance
    assert max(abs(u[2]) for u in trajectory.commands) == pytest.approx(ControlConfig().max_yaw_rate)


class AxisAlignedLatent3(AxisAlignedLatent):
    shift = np.array([0.004, -0.007, 0.1])
