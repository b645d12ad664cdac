"""The grasp compensation of CFIL (eq:calc_bTo, eq:coordinate_transformation) on hand-worked cases."""

import numpy as np

from tsnvae_lite.baselines.compensation import compensated_goal, invert, plug_in_base, pose


def test_invert_is_the_inverse():
    T = pose(0.1, -0.2, 0.3, yaw=0.7)
    assert np.allclose(T @ invert(T), np.eye(4)) and np.allclose(invert(T) @ T, np.eye(4))


def test_same_grasp_as_the_expert_keeps_cfils_goal():
    bTg_cf, gTm, mTo = pose(0.4, 0.1, 0.2, 0.3), pose(0.0, 0.03, 0.1, 1.0), pose(0.001, -0.002)
    assert np.allclose(compensated_goal(bTg_cf, gTm, mTo, mTo), bTg_cf)


def test_plug_shifted_in_the_sensor_moves_the_goal_back_by_the_shift():
    # Sensor frame aligned with the gripper: the plug 2 mm further along x_m than for the expert
    # puts it 2 mm further along the base's x, so the gripper must stop 2 mm short.
    bTg_cf = pose(0.5, 0.0, 0.1)
    goal = compensated_goal(bTg_cf, np.eye(4), pose(0.001, 0.0), pose(0.003, 0.0))
    assert np.allclose(goal[:3, 3], [0.498, 0.0, 0.1])


def test_a_rotated_sensor_maps_its_shift_into_the_base_frame():
    # The sensor is turned 90 deg about z in the gripper: a shift along x_m is a shift along y_g.
    bTg_cf, gTm = pose(0.5, 0.2, 0.1), pose(0.0, 0.0, 0.05, yaw=np.pi / 2)
    goal = compensated_goal(bTg_cf, gTm, pose(0.0, 0.0), pose(0.002, 0.0))
    assert np.allclose(goal[:3, 3], [0.5, 0.198, 0.1])
    assert np.allclose(goal[:3, :3], np.eye(3))
    # and the plug lands where the expert's did
    assert np.allclose(goal @ gTm @ pose(0.002, 0.0), plug_in_base(bTg_cf, gTm, pose(0.0, 0.0)))
