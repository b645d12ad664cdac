"""The GelSight-type sensor model: geometry, the seven steps, shapes, errors, seeding."""

import functools

import numpy as np
import pytest

from tsnvae_lite.sim import gelsight
from tsnvae_lite.sim.gelsight import SensorConfig, TactileSensor, plug_depth

CONFIG = SensorConfig()
QUIET = {"noise": False}


@pytest.fixture(scope="module")
def sensor() -> TactileSensor:
    return TactileSensor(CONFIG)


def far(config: SensorConfig = CONFIG, batch: int | None = None) -> np.ndarray:
    shape = config.resolution if batch is None else (batch, *config.resolution)
    return np.full(shape, config.camera_distance_mm / 1000 + 0.005)


def centroid_px(weight: np.ndarray) -> np.ndarray:
    """(column, row) of a non-negative (H, W) weight map."""
    rows, cols = np.indices(weight.shape)
    return np.array([(cols * weight).sum(), (rows * weight).sum()]) / weight.sum()


def imprint(image: np.ndarray, background: np.ndarray) -> np.ndarray:
    return np.abs(image.astype(float) - background).sum(axis=-1)


# ---------------------------------------------------------------- no contact

def test_no_contact_gives_the_background(sensor):
    background = sensor.background()
    assert np.array_equal(sensor.render(far(), **QUIET), background)
    at_surface = np.full(CONFIG.resolution, CONFIG.camera_distance_mm / 1000)  # touching, not pressing
    assert np.array_equal(sensor.render(at_surface, **QUIET), background)
    shaded = sensor.stages(far())["shaded"]
    assert np.allclose(shaded, shaded[0, 0]), "a flat gel shades the same everywhere before the falloff"


def test_noise_is_zero_mean_at_its_level(sensor):
    diff = sensor.render(far(batch=8)).astype(float) - sensor.background()
    assert abs(diff.mean()) < 0.1
    assert diff.std() == pytest.approx(CONFIG.noise_std, rel=0.1)


def test_corners_are_darker_and_coloured_differently(sensor):
    background = sensor.background().astype(float)
    rows, cols = CONFIG.resolution
    centre = background[rows // 2 - 1: rows // 2 + 1, cols // 2 - 1: cols // 2 + 1].mean()
    corners = background[[0, 0, -1, -1], [0, -1, 0, -1]]
    assert 1 - corners.mean() / centre == pytest.approx(CONFIG.corner_darkening, abs=0.02)
    hue = corners / corners.sum(axis=-1, keepdims=True)
    assert np.ptp(hue, axis=0).max() > 0.2, "the LEDs' colours should mix differently in different corners"


# ---------------------------------------------------------------- geometry and the imprint

def test_the_shell_footprint_has_the_plug_area():
    indentation = gelsight.indentation_map(plug_depth(CONFIG, press_mm=1.0), CONFIG.camera_distance_mm / 1000,
                                           CONFIG.thickness_mm)
    dx, dy = CONFIG.mm_per_px
    assert indentation.sum() * dx * dy == pytest.approx(12.0 * 4.5 * 1.0, rel=1e-3)  # area x depth, mm^3
    assert indentation.max() == pytest.approx(1.0)


def test_indentation_is_clipped_to_the_gel_thickness():
    indentation = gelsight.indentation_map(plug_depth(CONFIG, press_mm=9.0), CONFIG.camera_distance_mm / 1000,
                                           CONFIG.thickness_mm)
    assert indentation.max() == pytest.approx(CONFIG.thickness_mm) and indentation.min() == 0


def test_a_tilt_presses_one_end_deeper():
    indentation = gelsight.indentation_map(plug_depth(CONFIG, tilt_deg=3.0), CONFIG.camera_distance_mm / 1000, 3.0)
    row = indentation[CONFIG.resolution[0] // 2]
    pressed = np.flatnonzero(row > 0)
    left, right = row[pressed[1]], row[pressed[-2]]
    assert right - left == pytest.approx(2 * 5.5 * np.tan(np.radians(3.0)), rel=0.15)  # +long end deeper


def flat_fielded_imprint(image: np.ndarray, background: np.ndarray) -> np.ndarray:
    """How much each pixel changed relative to the no-contact image, where it changed most (>25% of the peak)."""
    change = np.abs(image.astype(float) / background - 1).sum(axis=-1)
    return np.where(change > 0.25 * change.max(), change, 0)


# Up to 2.5 mm along ^mX: at 3 mm the 12 mm shell's end reaches the 18 mm field's edge and is cut off.
@pytest.mark.parametrize("axis, offset_mm", [(0, 0.1), (0, 1.0), (0, 2.5), (0, -2.5), (1, 0.1), (1, 2.0), (1, -3.0)])
def test_the_imprint_centroid_moves_with_the_grasp_offset(sensor, axis, offset_mm):
    pose = np.zeros(2)
    pose[axis] = offset_mm
    expected_px = offset_mm / CONFIG.mm_per_px[axis]  # ^mX -> columns, ^mY -> rows
    surface = CONFIG.camera_distance_mm / 1000

    def shift(image_of) -> float:
        return centroid_px(image_of(pose))[axis] - centroid_px(image_of(np.zeros(2)))[axis]

    # The geometry: exact to a hundredth of a pixel, sub-pixel offsets included.
    moved = shift(lambda p: gelsight.indentation_map(plug_depth(CONFIG, *p), surface, 3.0))
    assert moved == pytest.approx(expected_px, abs=0.01)
    # The shaded image before the position-dependent steps: the same scale, to the shading's sub-pixel bias.
    plain = {"falloff": False, "distortion": False, "noise": False}
    background = sensor.background(**plain)
    moved = shift(lambda p: flat_fielded_imprint(sensor.plug(*p, **plain), background))
    assert moved == pytest.approx(expected_px, abs=0.1 + 0.05 * abs(expected_px))
    # Every step on, noise included, over the background as a flat-field correction: the lens squeezes it a little.
    background = sensor.background()
    moved = shift(lambda p: flat_fielded_imprint(sensor.plug(*p), background))
    assert moved == pytest.approx(expected_px, abs=0.15 + 0.1 * abs(expected_px))


def test_the_smoothed_gel_stays_off_the_plug_and_raises_a_rim(sensor):
    stages = sensor.stages(plug_depth(CONFIG, press_mm=1.0))
    indentation, height = stages["indentation"], stages["height"]
    assert np.all(height[indentation > 0] <= indentation[indentation > 0] + 1e-6)
    assert height.min() < -0.01, "the displaced elastomer should bulge around the contact"
    assert np.ptp(np.diff(height, axis=1)) < np.ptp(np.diff(indentation, axis=1)), "the outline should be rounded"


# ---------------------------------------------------------------- steps

def test_normals_of_a_tilted_plane():
    dx, dy = 0.25, 0.2
    rows, cols = np.indices((6, 7))
    height = 0.1 * cols * dx - 0.3 * rows * dy  # slopes 0.1 along x, -0.3 along y
    normals = gelsight.surface_normals(height, (dx, dy))
    expected = np.array([-0.1, 0.3, 1.0]) / np.linalg.norm([-0.1, 0.3, 1.0])
    assert np.allclose(normals, expected)


def test_shading_a_flat_gel_is_ambient_plus_the_lambert_term():
    light = CONFIG.light_directions()
    shaded = gelsight.shade(np.array([0.0, 0.0, 1.0]), light, np.eye(3), np.full(3, 0.1), 0.8, 0.0, 10.0)
    assert np.allclose(shaded, 0.1 + 0.8 * np.sin(np.radians(CONFIG.led_elevation_deg)))
    assert np.allclose(np.linalg.norm(light, axis=-1), 1) and np.allclose(light[:, 2], light[0, 2])


def test_a_slope_facing_an_led_brightens_its_colour():
    light = CONFIG.light_directions()
    toward_red = np.append(0.3 * light[0, :2] / np.linalg.norm(light[0, :2]), 1.0)
    toward_red /= np.linalg.norm(toward_red)
    flat = gelsight.shade_config(np.array([0.0, 0.0, 1.0]), CONFIG)
    tilted = gelsight.shade_config(toward_red, CONFIG)
    assert tilted[0] > flat[0] and tilted[1] < flat[1] and tilted[2] < flat[2]


def test_distortion_is_the_identity_at_the_centre_and_grows_outward():
    odd = SensorConfig(resolution=(65, 65))  # a pixel sits exactly on the optical axis
    rows, cols = gelsight.distortion_map(odd)
    grid_rows, grid_cols = np.indices(odd.resolution)
    shift = np.hypot(rows - grid_rows, cols - grid_cols)
    assert shift[32, 32] == pytest.approx(0, abs=1e-9)
    for ray in (shift[32, 32:], shift[32:, 32], np.diagonal(shift)[32:]):
        assert np.all(np.diff(ray) > 0), "the displacement should grow with the radius"
    assert shift.max() > 0.5, "at the corners the lens moves the image by a visible fraction of a pixel"
    outward = (rows - 32) * (grid_rows - 32) + (cols - 32) * (grid_cols - 32)
    assert np.all(outward >= 0), "barrel: each pixel looks farther out than its place"


def test_distortion_switched_off_or_zero_changes_nothing(sensor):
    depth = plug_depth(CONFIG, 2.0, 1.0, 2.0)
    straight = TactileSensor(SensorConfig(k=(0.0, 0.0, 0.0)))
    assert np.array_equal(straight.render(depth, **QUIET), sensor.render(depth, distortion=False, **QUIET))
    change = np.abs(sensor.render(depth, **QUIET).astype(int) - sensor.render(depth, distortion=False, **QUIET))
    rows, cols = CONFIG.resolution
    assert change[rows // 2 - 2: rows // 2 + 2, cols // 2 - 2: cols // 2 + 2].max() <= 1, "the centre does not move"
    assert change.max() > 5


@pytest.mark.parametrize("step", gelsight.SWITCHES)
def test_each_step_switches_off(sensor, step):
    depth = plug_depth(CONFIG, 1.0, 0.5, 2.0)
    on = sensor.render(depth, rng=np.random.default_rng(1))
    off = sensor.render(depth, rng=np.random.default_rng(1), **{step: False})
    assert not np.array_equal(on, off)


# ---------------------------------------------------------------- shapes, errors, seeding

@pytest.mark.parametrize("batch", [None, 3, 70])  # one image, a batch, a batch split into chunks
@pytest.mark.parametrize("resolution", [(64, 64), (48, 80)])
def test_shapes_and_dtypes(batch, resolution):
    config = SensorConfig(resolution=resolution)
    sensor = TactileSensor(config)
    poses = (0.0, 0.0) if batch is None else np.linspace(-3, 3, 2 * batch).reshape(2, batch)
    depth = plug_depth(config, *poses)
    lead = () if batch is None else (batch,)
    assert depth.shape == lead + resolution and depth.dtype == np.float64
    image = sensor.render(depth)
    assert image.shape == lead + resolution + (3,) and image.dtype == np.uint8
    stages = sensor.stages(depth[:2] if batch else depth)
    assert list(stages) == list(gelsight.STAGES)
    assert stages["normals"].shape[-1] == 3 and stages["image"].dtype == np.uint8


def test_a_supersampled_or_square_pixel_depth_is_averaged_onto_the_image(sensor):
    pose = (1.3, -0.7, 2.0)
    direct = sensor.stages(plug_depth(CONFIG, *pose))["indentation"]
    for shape in ((256, 256), (64, 82)):  # 4x supersampled; square pixels over 18 x 14 mm
        fine = plug_depth(SensorConfig(resolution=shape), *pose)
        averaged = sensor.stages(fine)["indentation"]
        assert averaged.sum() == pytest.approx(direct.sum(), rel=1e-3), "the same displaced volume"
        assert centroid_px(averaged) == pytest.approx(centroid_px(direct), abs=0.01)
        assert np.abs(averaged - direct).max() < (0.01 if shape == (256, 256) else 0.15)  # edges of coarse cells
        assert sensor.render(fine).shape == (*CONFIG.resolution, 3)


def test_a_chunked_batch_renders_like_single_images(sensor):
    x = np.linspace(-3, 3, 70)
    batch = sensor.plug(x, -x / 2, x, **QUIET)
    assert all(np.array_equal(batch[i], sensor.plug(x[i], -x[i] / 2, x[i], **QUIET)) for i in (0, 31, 32, 69))


def test_renders_are_deterministic_under_a_seed():
    depth = plug_depth(CONFIG, np.zeros(40), np.zeros(40))
    first = TactileSensor(SensorConfig(seed=3)).render(depth)
    assert np.array_equal(first, TactileSensor(SensorConfig(seed=3)).render(depth))
    assert not np.array_equal(first, TactileSensor(SensorConfig(seed=4)).render(depth))
    sensor = TactileSensor(CONFIG)
    assert np.array_equal(sensor.render(depth, rng=np.random.default_rng(9)),
                          sensor.render(depth, rng=np.random.default_rng(9)))
    assert not np.array_equal(sensor.render(depth), sensor.render(depth)), "the sensor's own generator moves on"


@pytest.mark.parametrize("changes, message", [
    ({"thickness_mm": -1.0}, r"thickness_mm = -1.0: it must be a positive number"),
    ({"resolution": (0, 64)}, r"resolution = \(0, 64\): .*at least 8"),
    ({"resolution": (64.0, 64)}, r"resolution = \(64.0, 64\)"),
    ({"field_mm": (18.0, 0.0)}, r"field_mm = \(18.0, 0.0\)"),
    ({"noise_std": float("nan")}, r"noise_std = nan: it must be zero or more"),
    ({"led_elevation_deg": 95.0}, r"led_elevation_deg = 95.0: .*0 < elevation < 90"),
    ({"led_rgb": ((1.0, 0.0, 0.0),)}, r"led_rgb = .*one \(r, g, b\) colour for each of the 3 LEDs"),
    ({"corner_darkening": 1.2}, r"corner_darkening = 1.2: .*0.2 to 0.5"),
    ({"k": (0.1, 0.2)}, r"k = \(0.1, 0.2\): give three"),
    ({"seed": -1}, r"seed = -1"),
])
def test_a_bad_config_fails_clearly(changes, message):
    with pytest.raises(ValueError, match=message):
        SensorConfig(**changes)


def test_unreachable_corner_darkening_names_the_range():
    with pytest.raises(ValueError, match=r"corner_darkening = 0.99: .*can be made 0.00 to 0.9\d darker.*led_radius_mm"):
        SensorConfig(corner_darkening=0.99)


def test_bad_depth_and_switches_fail_clearly(sensor):
    with pytest.raises(ValueError, match=r"depth has shape \(2, 3, 64, 64\).*covering the gel field"):
        sensor.render(np.zeros((2, 3, 64, 64)))
    with pytest.raises(ValueError, match="NaN"):
        sensor.render(np.full(CONFIG.resolution, np.nan))
    with pytest.raises(TypeError, match="unknown step switch.*smoothing, shading"):
        sensor.render(far(), blur=False)
    with pytest.raises(ValueError, match="1-D arrays"):
        plug_depth(CONFIG, np.zeros((2, 2)))


def test_the_exercises_are_registered_with_the_models_functions():
    from tsnvae_lite.teaching import exercises

    for name in ("surface_normals", "shade"):
        exercise = exercises.get(name)
        assert exercise.reference_function() is getattr(gelsight, name)
        reference = getattr(gelsight, name)
        assert exercises.evaluate(functools.partial(reference), name).passed  # the reference itself is "not yours"
