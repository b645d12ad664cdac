"""The wrist camera and the camera behind the gel."""

import numpy as np
import pytest

import tsnvae_lite  # noqa: F401
from tsnvae_lite.sim import Cell, CellConfig, GraspPose, indentation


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
    wrist = cell.model.camera("wrist").fovy[0]
    assert wrist == pytest.approx(42.0)  # the D435i colour camera's vertical field of view


def test_tactile_image_is_the_gelsight_model_of_the_gel_depth(cell):
    cell.reset(GraspPose(0.0, 0.0))
    image = cell.tactile_image()
    assert image.shape == (64, 64, 3) and image.dtype == np.uint8
    background = cell.sensor.background().astype(float)
    assert np.abs(image - background).mean() > 3  # the plug's imprint shows
    cell.reset(GraspPose(0.0, 0.003))  # across the finger: the imprint moves along the image's columns
    moved = cell.tactile_image()
    assert np.abs(moved.astype(float) - image).mean() > 3
