"""The UR5e model: DH kinematics, velocity tracking, held orientation, the workspace box."""

import tsnvae_lite  # noqa: F401  (first: it selects headless EGL before mujoco is imported)

# isort: split

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from tsnvae_lite.sim import Cell, CellConfig, GraspPose, WorkspaceError, arm, dh_forward, scene
from tsnvae_lite.sim.cell import TOOL_ROTATION

# The published UR5e DH table, written out again here so the test does not trust arm.py's copy.
PUBLISHED = {"d": (0.1625, 0, 0, 0.1333, 0.0997, 0.0996), "a": (0, -0.425, -0.3922, 0, 0, 0)}


@pytest.fixture(scope="module")
def cell():
    return Cell(CellConfig())


def test_dh_table_is_the_published_one():
    assert arm.DH_D == pytest.approx(PUBLISHED["d"])
    assert arm.DH_A == pytest.approx(PUBLISHED["a"])
    assert arm.DH_ALPHA == pytest.approx((np.pi / 2, 0, 0, np.pi / 2, -np.pi / 2, 0))


def test_mujoco_forward_kinematics_matches_dh():
    model = scene.build_model()
    data = mujoco.MjData(model)
    flange = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "flange")
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = rng.uniform(arm.JOINT_LIMITS[:, 0], arm.JOINT_LIMITS[:, 1])
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        pose = dh_forward(q)
        np.testing.assert_allclose(data.site_xpos[flange], pose[:3, 3], atol=1e-9)
        np.testing.assert_allclose(data.site_xmat[flange].reshape(3, 3), pose[:3, :3], atol=1e-9)


def test_joint_limits_are_the_ur5e_ones():
    model = scene.build_model()
    for name, (low, high) in zip(arm.JOINTS, arm.JOINT_LIMITS, strict=True):
        joint = model.joint(name)
        assert joint.range == pytest.approx([low, high], abs=1e-3), name


@pytest.mark.parametrize("period", [0.5, 0.05])
def test_velocity_tracking_within_two_percent(cell, period):
    rng = np.random.default_rng(1)
    cell.reset(GraspPose(0.001, -0.002))
    rotation0 = cell.tcp_rotation()
    height0 = cell.tcp_position()[2]
    for _ in range(10):
        u = rng.uniform(-0.01, 0.01, size=2)
        if not cell.would_stay_inside(u, period):
            u = -u
        before = cell.tcp_position()[:2]
        after = cell.step(u, period)
        commanded = u * period
        assert np.linalg.norm(after - before - commanded) <= 0.02 * np.linalg.norm(commanded)
    # Orientation and height are held.
    np.testing.assert_allclose(cell.tcp_rotation(), rotation0, atol=1e-6)
    np.testing.assert_allclose(rotation0, TOOL_ROTATION, atol=1e-6)
    assert cell.tcp_position()[2] == pytest.approx(height0, abs=1e-6)


def test_workspace_box_refuses_and_does_not_move(cell):
    cell.reset(GraspPose())
    low, high = cell.workspace
    start = cell.tcp_position()
    # 0.01 m/s for 5 s would carry it 50 mm: beyond the 25 mm box.
    with pytest.raises(WorkspaceError, match="outside the workspace box"):
        cell.step([0.01, 0.0], 5.0)
    np.testing.assert_allclose(cell.tcp_position(), start, atol=1e-12)
    with pytest.raises(WorkspaceError, match="exceeds the limit"):
        cell.step([1.0, 0.0], 0.001)
    with pytest.raises(WorkspaceError, match="outside the workspace box"):
        cell.reset(GraspPose(), start_xy=high + 0.001)
    assert cell.would_stay_inside([0.01, 0.0], 0.5)
    assert not cell.would_stay_inside([0.01, 0.0], 5.0)


def test_a_reset_starts_afresh_whatever_was_simulated_before(cell):
    grasp, start = GraspPose(0.001, -0.002), cell.insertion_position(GraspPose(0.001, -0.002)) + 0.003
    cell.reset(grasp, start)
    pose = cell.data.qpos.copy()
    cell.data.qvel[:] = 0.1  # a student's push and physics steps: velocities, time, another pose
    mujoco.mj_step(cell.model, cell.data, nstep=20)
    assert cell.data.time > 0 and not np.array_equal(cell.data.qpos, pose)
    cell.reset(grasp, start)
    assert cell.data.time == 0 and not cell.data.qvel.any()
    assert np.array_equal(cell.data.qpos, pose)


def test_insertion_position_puts_the_tip_over_the_socket(cell):
    grasp = GraspPose(0.0025, -0.0015)
    cell.reset(grasp)
    np.testing.assert_allclose(cell.tcp_position()[:2], cell.insertion_position(), atol=1e-7)
    np.testing.assert_allclose(cell.positioning_error(), 0.0, atol=1e-7)
    # The plug tip sits at the TCP plus the grasp offset, and the fingers turn by the grasp's tilt.
    np.testing.assert_allclose(cell.plug_tip_position()[:2] - cell.tcp_position()[:2],
                               [grasp.offset_x, grasp.offset_y], atol=1e-9)
    assert grasp.tilt == pytest.approx(-np.arcsin(0.0025 / scene.FINGER_LENGTH))


def test_config_rejects_bad_values():
    with pytest.raises(ValueError, match="camera_resolution"):
        CellConfig(camera_resolution=100)
    with pytest.raises(ValueError, match="collect_period"):
        CellConfig(collect_period=0)


@pytest.fixture(scope="module")
def pose_cell():
    return Cell(CellConfig.full_pose())


def test_a_yaw_rate_turns_the_tool_about_the_vertical_through_the_tcp(pose_cell):
    pose_cell.reset(GraspPose(0.001, 0.002, np.radians(5)))
    before = pose_cell.tcp_pose()
    after = pose_cell.step([0.004, -0.002, 0.1], 0.5)
    np.testing.assert_allclose(after - before, [0.002, -0.001, 0.05], atol=2e-5)
    np.testing.assert_allclose(pose_cell.tcp_rotation()[:, 2], [0, 0, 1], atol=1e-6)  # still pointing down
    assert pose_cell.tcp_position()[2] == pytest.approx(pose_cell.socket_position[2] + pose_cell.config.hover_height,
                                                        abs=1e-6)


def test_the_full_pose_insertion_position_squares_a_yawed_plug_over_the_socket(pose_cell):
    grasp = GraspPose(0.0025, -0.0015, np.radians(12))
    pose_cell.reset(grasp)
    np.testing.assert_allclose(pose_cell.tcp_pose(), pose_cell.insertion_position(), atol=1e-6)
    assert pose_cell.insertion_position()[2] == pytest.approx(-grasp.yaw)
    np.testing.assert_allclose(pose_cell.positioning_error(), 0.0, atol=5e-6)
    assert pose_cell.plug_yaw_error() == pytest.approx(0.0, abs=1e-6)
    assert pose_cell.insert().success
    # Put at the right X and Y for the turned tool but left square, the plug meets the socket 12 deg off.
    pose_cell.reset(grasp, np.append(pose_cell.socket_position[:2] - [grasp.offset_x, grasp.offset_y], 0.0))
    assert pose_cell.plug_yaw_error() == pytest.approx(grasp.yaw, abs=1e-6)
    result = pose_cell.insert()
    assert not result.success and result.yaw_error_deg == pytest.approx(12, abs=1e-3)


def test_the_gel_sees_a_yawed_plug_pressed_deeper_at_one_side(pose_cell):
    def indentation_by_side(yaw_deg):
        pose_cell.reset(GraspPose(0.0, 0.0, np.radians(yaw_deg)))
        pressed = np.clip(pose_cell.gel_surface_distance - pose_cell.gel_depth(), 0, None)
        half = pressed.shape[1] // 2
        return pressed[:, :half].max(), pressed[:, half:].max()
    square, left_turn, right_turn = indentation_by_side(0), indentation_by_side(10), indentation_by_side(-10)
    assert abs(square[0] - square[1]) < 0.1 * max(square)
    for sides in (left_turn, right_turn):
        assert max(sides) > 1.5 * min(sides)
    assert (left_turn[0] > left_turn[1]) != (right_turn[0] > right_turn[1])  # the deeper side follows the turn


def test_the_yaw_is_refused_outside_its_limits_and_the_arm_does_not_move(pose_cell, cell):
    pose_cell.reset(GraspPose())
    start = pose_cell.tcp_pose()
    with pytest.raises(WorkspaceError, match="yaw range ±45 deg"):
        pose_cell.step([0.0, 0.0, 0.5], 2.0)
    np.testing.assert_allclose(pose_cell.tcp_pose(), start, atol=1e-12)
    with pytest.raises(WorkspaceError, match="yaw rate 0.9000 rad/s exceeds"):
        pose_cell.step([0.0, 0.0, 0.9], 0.1)
    assert not pose_cell.would_stay_inside([0.0, 0.0, 0.5], 2.0) and pose_cell.would_stay_inside([0.0, 0.0, 0.2], 0.5)
    with pytest.raises(ValueError, match=r"give \(m/s, m/s, rad/s\)"):
        pose_cell.step([0.001, 0.0], 0.5)
    with pytest.raises(ValueError, match=r"give \(m/s, m/s\) for this cell"):
        cell.step([0.001, 0.0, 0.1], 0.5)
    with pytest.raises(ValueError, match="holds the plug square"):
        cell.reset(GraspPose(0.0, 0.0, 0.1))
    with pytest.raises(ValueError, match="within ±20 deg"):
        GraspPose(0.0, 0.0, np.radians(21))
    with pytest.raises(ValueError, match="give both"):
        CellConfig(grasp_yaw=0.1)
    with pytest.raises(ValueError, match="grasp_yaw=0.5 rad: at most"):
        CellConfig(grasp_yaw=0.5, yaw_action_range=0.1)


def test_stratified_grasps_draw_the_same_without_yaw_and_stratify_the_yaw_with_it():
    kit = GraspPose.stratified(np.random.default_rng(3), 0.003, 30)
    rng = np.random.default_rng(3)  # the 2-D draw as it always was: two permutations, then the points
    strata = np.stack([rng.permutation(30), rng.permutation(30)], axis=1)
    expected = 0.003 * (2.0 * ((strata + rng.uniform(size=(30, 2))) / 30) - 1.0)
    assert [(g.offset_x, g.offset_y, g.yaw) for g in kit] == [(float(x), float(y), 0.0) for x, y in expected]
    yawed = GraspPose.stratified(np.random.default_rng(3), 0.003, 30, yaw=0.2)
    cells = np.floor((np.array([g.yaw for g in yawed]) / 0.2 + 1) / 2 * 30)
    assert sorted(cells) == list(range(30))
