"""The wrist camera and the camera behind the gel."""

import numpy as np
import pytest

import tsnvae_lite  # noqa: F401
from tsnvae_lite import gl
from tsnvae_lite.sim import Cell, CellConfig, GraspPose, indentation
from tsnvae_lite.sim.camera import WristCamera


@pytest.fixture(scope="module")
def cell():
    return Cell(CellConfig())


def test_wrist_camera_frame(cell):
    cell.reset(GraspPose())
    image = cell.camera_image()
    assert image.shape == (64, 64, 3) and image.dtype == np.uint8
    assert image.std() > 20  # hub, board and fingers: not a blank frame


def test_wrist_camera_sees_motion(cell):
    cell.reset(GraspPose())
    before = cell.camera_image().astype(float)
    cell.step([0.002, 0.0], 0.5)  # 1 mm
    assert np.abs(cell.camera_image() - before).mean() > 0.5


def test_gel_depth_shows_the_pressed_plug(cell):
    cell.reset(GraspPose())
    depth = cell.gel_depth()
    assert depth.shape == (64, 64) and depth.dtype == np.float32
    press = indentation(depth, cell.gel_surface_distance, cell.gel_thickness)
    assert 0.0005 < press.max() <= cell.gel_thickness
    assert 0.2 < (press > 0).mean() < 0.95  # the plug's face, not the whole field


def test_gel_sees_the_grasp(cell):
    """offset_y shifts the contact across the image; offset_x tilts it (depth gradient)."""
    cell.reset(GraspPose(0.0, 0.0))
    centre = indentation(cell.gel_depth())
    cell.reset(GraspPose(0.0, 0.002))
    shifted = indentation(cell.gel_depth())
    cols = np.arange(64)
    mean_col = lambda p: (p > 0).sum(0) @ cols / (p > 0).sum()  # noqa: E731
    assert abs(mean_col(shifted) - mean_col(centre)) > 3  # 2 mm is 5.3 px of the 24 mm field
    cell.reset(GraspPose(0.002, 0.0))
    tilted = indentation(cell.gel_depth())
    rows_profile = lambda p: p[:, 20:44].mean(1)  # noqa: E731
    slope = np.polyfit(np.arange(10, 54), rows_profile(tilted)[10:54], 1)[0]
    flat = np.polyfit(np.arange(10, 54), rows_profile(centre)[10:54], 1)[0]
    assert abs(slope) > 5 * abs(flat) + 1e-6


@pytest.mark.parametrize("resolution", [128, 224])
def test_other_resolutions(resolution):
    cell = Cell(CellConfig(camera_resolution=resolution))
    assert cell.camera_image().shape == (resolution, resolution, 3)
    cell.close()


def test_gel_geometry_is_consistent(cell):
    """The constants the sensor model uses match the scene: field of view, gel thickness."""
    fovy = np.radians(cell.model.camera("gel").fovy[0])
    assert 2 * cell.gel_surface_distance * np.tan(fovy / 2) == pytest.approx(cell.gel_field, rel=1e-3)
    assert 2 * cell.model.geom("gel").size[1] == pytest.approx(cell.gel_thickness)


def test_wrist_camera_sees_the_board_at_the_workspace_edge():
    """At the +Y edge (+25 mm) the hub's alike ports must not fill the frame: the board's grain,
    which does not repeat, covers at least 45% of the unmasked pixels (a 42 deg field: 35%)."""
    cell = Cell(CellConfig())
    mask = cell.robot_mask()
    for _ in range(5):
        cell.step([0.0, 0.0099], 0.5)  # 5 x 4.95 mm, just inside the 25 mm box
    renderer = gl.renderer(cell.model, 64, 64)
    renderer.enable_segmentation_rendering()
    renderer.update_scene(cell.data, "wrist")
    seen = renderer.render()[..., 0][~mask]
    renderer.close()
    cell.close()
    assert (seen == cell.model.geom("board").id).mean() >= 0.45


def test_camera_field_sets_the_wrist_camera(cell):
    """``CellConfig.camera_field`` is the field the wrist camera renders with: wider, the hub shrinks."""
    def hub_pixels(c: Cell) -> int:
        renderer = gl.renderer(c.model, 64, 64)
        renderer.enable_segmentation_rendering()
        renderer.update_scene(c.data, "wrist")
        seen = renderer.render()[..., 0]
        renderer.close()
        return int((seen == c.model.geom("hub_body").id).sum())

    wide = Cell(CellConfig(camera_field=66.0))
    assert wide.model.camera("wrist").fovy[0] == 66.0 and cell.model.camera("wrist").fovy[0] == 56.0
    cell.reset(GraspPose())
    assert hub_pixels(wide) < hub_pixels(cell)
    wide.close()
    with pytest.raises(ValueError, match="camera_field=150 deg: use 20 to 120"):
        CellConfig(camera_field=150)


def test_supersampling_averages_the_samples_of_each_pixel(cell):
    """``camera_supersample`` k: each pixel the mean of a k x k render, masked as the one-sample frame."""
    fine = Cell(CellConfig(camera_supersample=2, mask_robot=False))
    fine.reset(GraspPose())
    sharp = WristCamera(fine.model, 128)
    samples = sharp.render(fine.data).astype(float)
    sharp.close()
    np.testing.assert_array_equal(fine.camera_image(), np.rint(samples.reshape(64, 2, 64, 2, 3).mean((1, 3))))
    fine.close()
    masked = Cell(CellConfig(camera_supersample=2))
    assert (masked.camera_image()[cell.robot_mask()] == 0).all()
    masked.close()
    with pytest.raises(ValueError, match="camera_supersample=3: use a whole number from 1 .* to 2 at 224 px"):
        CellConfig(camera_resolution=224, camera_supersample=3)


def test_tactile_image_is_the_gelsight_model_of_the_gel_depth(cell):
    cell.reset(GraspPose(0.0, 0.0))
    image = cell.tactile_image()
    assert image.shape == (64, 64, 3) and image.dtype == np.uint8
    background = cell.sensor.background().astype(float)
    assert np.abs(image - background).mean() > 3  # the plug's imprint shows
    cell.reset(GraspPose(0.0, 0.003))  # across the finger: the imprint moves along the image's columns
    moved = cell.tactile_image()
    assert np.abs(moved.astype(float) - image).mean() > 3


def test_the_wrist_camera_blanks_the_robot_for_any_grasp_and_only_the_robot():
    from tsnvae_lite.sim.camera import robot_mask

    masked = Cell()
    mask = masked.robot_mask()
    assert 0.2 < mask.mean() < 0.5  # the fingers fill the top of the view; the hub and bench stay in it
    plain = Cell(CellConfig(mask_robot=False))
    assert plain.robot_mask() is None
    rng = np.random.default_rng(3)
    for grasp in (GraspPose.sample(rng, 0.003) for _ in range(3)):
        start = masked.insertion_position(grasp) + rng.uniform(-0.02, 0.02, 2)
        for cell in (masked, plain):
            cell.reset(grasp, start)
        seen = robot_mask(plain.model, plain.data, [grasp])  # this grasp's own robot pixels
        assert not np.any(seen & ~mask), "a robot pixel outside the mask"
        image, raw = masked.camera_image(), plain.camera_image()
        assert np.all(image[mask] == 0)
        np.testing.assert_array_equal(image[~mask], raw[~mask])  # the scene is untouched
    fresh = Cell()
    fresh.reset(grasp, start)
    tip, depth = fresh.plug_tip_position(), fresh.gel_depth()
    np.testing.assert_array_equal(fresh.camera_image(), image)  # the first frame computes the mask, moving the plug
    np.testing.assert_array_equal(fresh.plug_tip_position(), tip)  # ... and puts it back for the grasp in use
    np.testing.assert_array_equal(fresh.gel_depth(), depth)


def _wrist_pixels(cell, points):
    """The wrist camera's pixel coordinates (u right, v down) of world points (N, 3), a pinhole of its field."""
    import mujoco

    camera = mujoco.mj_name2id(cell.model, mujoco.mjtObj.mjOBJ_CAMERA, "wrist")
    local = (points - cell.data.cam_xpos[camera]) @ cell.data.cam_xmat[camera].reshape(3, 3)
    focal = 32 / np.tan(np.radians(cell.model.cam_fovy[camera]) / 2)
    return np.stack([32 + focal * local[:, 0] / -local[:, 2], 32 - focal * local[:, 1] / -local[:, 2]], 1)


def test_the_plane_homography_is_how_a_move_carries_the_plane_and_beats_any_translation(cell):
    import torch

    from tsnvae_lite.models.base import through_homographies
    from tsnvae_lite.sim.cell import MOTION_PLANE_DEPTH

    cell.reset(GraspPose())
    start = cell.insertion_position()
    motion = cell.camera_motion()
    move = np.array([0.006, -0.006])
    homography = np.eye(3) - move[0] * motion[0] - move[1] * motion[1]
    grid = np.linspace(-0.04, 0.04, 9)
    plane = np.array([[cell.socket_position[0] + a, cell.socket_position[1] + b,
                       cell.socket_position[2] - MOTION_PLANE_DEPTH] for a in grid for b in grid])
    seen, before = _wrist_pixels(cell, plane), cell.camera_image().astype(np.float32)
    cell.reset(GraspPose(), start + move)
    after = cell.camera_image().astype(np.float32)
    inside = ((seen > 0) & (seen < 64)).all(1)
    predicted = homography @ np.vstack([seen.T, np.ones(len(seen))])
    flow = _wrist_pixels(cell, plane)[inside] - seen[inside]
    assert inside.sum() > 20
    assert np.abs(predicted[:2].T / predicted[2:].T - _wrist_pixels(cell, plane))[inside].max() < 1e-6
    assert np.abs(flow - flow.mean(0)).max() > 1.0  # a translation misses the plane's own points by over 1 px

    def warped(homographies):  # the frame before the move, through each of (N, 3, 3)
        image = torch.as_tensor(before).permute(2, 0, 1)[None].expand(len(homographies), -1, -1, -1)
        return through_homographies(image, torch.as_tensor(homographies)).permute(0, 2, 3, 1).numpy()

    robot = torch.as_tensor((before == 0).all(-1), dtype=torch.float32)[None, None]
    keep = torch.nn.functional.max_pool2d(robot, 9, stride=1, padding=4)[0, 0].numpy() == 0  # 4 px off the robot
    keep[:6], keep[-6:], keep[:, :6], keep[:, -6:] = False, False, False, False  # and off the repeated edges
    rms = lambda images: np.sqrt(((images - after) ** 2)[:, keep].mean((1, 2)))
    shifts = np.array([[[1, 0, du / 2], [0, 1, dv / 2], [0, 0, 1.0]] for du in range(-12, 13) for dv in range(-12, 13)])
    plane_error, unmoved_error = rms(warped(np.stack([homography, np.eye(3)])))
    assert plane_error < min(rms(warped(shifts)).min(), 0.5 * unmoved_error)  # the rendered frame, hub and board
    # camera_warp's lattice (models.base.warp_reach) needs every pixel to move under 2 px over 2 mm
    pixels = np.stack([*np.meshgrid(np.arange(64) + 0.5, np.arange(64) + 0.5), np.ones((64, 64))]).reshape(3, -1)
    for step in np.eye(2) * 0.002:
        moved = (np.eye(3) - step[0] * motion[0] - step[1] * motion[1]) @ pixels
        assert np.abs(moved[:2] / moved[2] - pixels[:2]).max() < 2.0


def test_a_turned_tool_sees_a_move_through_the_yaw_zero_homography_of_the_move_turned_back():
    from tsnvae_lite.sim.arm import rotation_z
    from tsnvae_lite.sim.cell import MOTION_PLANE_DEPTH

    with Cell(CellConfig.full_pose()) as cell:
        motion = cell.camera_motion()  # at yaw 0
        yaw, move = 0.3, np.array([0.005, -0.004])
        socket = cell.socket_position
        start = np.array([socket[0] + 0.002, socket[1] - 0.003, yaw])
        grid = np.linspace(-0.04, 0.04, 9)
        plane = np.array([[socket[0] + a, socket[1] + b, socket[2] - MOTION_PLANE_DEPTH] for a in grid for b in grid])
        cell.reset(GraspPose(), start)
        seen = _wrist_pixels(cell, plane)
        np.testing.assert_allclose(cell.camera_motion(), motion, atol=1e-9)  # turned back to yaw 0 wherever asked
        cell.reset(GraspPose(), start + [*move, 0.0])
        turned = rotation_z(yaw)[:2, :2].T @ move
        for used, close in ((turned, True), (move, False)):
            homography = np.eye(3) - used[0] * motion[0] - used[1] * motion[1]
            predicted = homography @ np.vstack([seen.T, np.ones(len(seen))])
            inside = ((seen > 0) & (seen < 64)).all(1)
            error = np.abs(predicted[:2].T / predicted[2:].T - _wrist_pixels(cell, plane))[inside].max()
            assert inside.sum() > 20 and (error < 1e-6 if close else error > 0.5), (used, error)
