"""The CFIL baselines (paper, Table I): training, checkpoints, and the grasp compensation's pieces."""

from dataclasses import replace

import numpy as np
import pytest
import torch

from tsnvae_lite import data
from tsnvae_lite.baselines import cfil
from tsnvae_lite.baselines import tactile_pose as tp
from tsnvae_lite.sim import Cell, CellConfig, GraspPose

torch.set_num_threads(1)
TINY = cfil.CFILConfig(coarse_steps=3, coarse_batch=4, tactile_steps=3)


TINY_DATA = CellConfig(episodes=3, steps=4, seed=5)


@pytest.fixture(scope="module")
def cell():
    with Cell(TINY_DATA) as c:
        yield c


@pytest.fixture(scope="module")
def tiny(cell):
    return data.collect(TINY_DATA, progress=False, cell=cell)


@pytest.fixture(scope="module")
def trained(tiny, cell, tmp_path_factory):
    """One tiny run of each variant: {variant: (folder, result)}."""
    runs = {}
    for variant in cfil.VARIANTS:
        folder = tmp_path_factory.mktemp(variant)
        runs[variant] = folder, cfil.train(variant, tiny, folder, seconds=60, seed=0, progress=False,
                                           config=TINY, cell=cell)
    return runs


def shifted_columns(image: np.ndarray, k: int) -> np.ndarray:
    """``image`` moved ``k`` px to the right (larger column), the left edge replicated."""
    out = np.empty_like(image)
    out[:, k:] = image[:, :-k]
    out[:, :k] = image[:, :1]
    return out


@pytest.mark.parametrize("variant", cfil.VARIANTS)
def test_train_load_round_trip(variant, trained, tiny, cell, tmp_path):
    folder, result = trained[variant]
    assert result["variant"] == variant and result["coarse_steps"] == TINY.coarse_steps
    assert result["tactile_steps"] == (TINY.tactile_steps if variant == "cfil-tactilecnn" else 0)
    state = torch.load(folder / cfil.CHECKPOINT, weights_only=True)  # no pickle needed
    assert state["format"] == cfil.FORMAT and state["variant"] == variant
    estimator = cfil.load(folder)
    assert estimator.variant == variant
    position, goal = estimator.position(tiny.camera[0, 0]), estimator.goal(tiny.tactile[0])
    assert position.shape == (2,) and goal.shape == (2,) and np.all(np.isfinite(position)) and np.all(np.isfinite(goal))
    # The goal is the bottleneck, or a compensation of it by at most a few millimetres.
    assert np.allclose(estimator.bottleneck[:2, 3], cell.insertion_position(GraspPose(0.0, 0.0)), atol=1e-5)
    assert np.linalg.norm(goal - estimator.bottleneck[:2, 3]) < 0.006
    # Seeded: the same seed gives the same weights, another seed others.
    again = cfil.train(variant, tiny, tmp_path / "again", seconds=60, seed=0, progress=False, config=TINY, cell=cell)
    other = cfil.train(variant, tiny, tmp_path / "other", seconds=60, seed=1, progress=False, config=TINY, cell=cell)
    assert again["coarse_steps"] == other["coarse_steps"] == TINY.coarse_steps
    first, second = state["coarse"], torch.load(tmp_path / "again" / cfil.CHECKPOINT, weights_only=True)["coarse"]
    assert all(torch.equal(first[k], second[k]) for k in first)
    third = torch.load(tmp_path / "other" / cfil.CHECKPOINT, weights_only=True)["coarse"]
    assert not all(torch.equal(first[k], third[k]) for k in first)


def test_validation_writes_metrics(tiny, cell, tmp_path):
    result = cfil.train("cfil-template", tiny, tmp_path, seconds=60, progress=False, validation=tiny, config=TINY,
                        cell=cell)
    assert (tmp_path / cfil.METRICS).is_file()
    for key in ("coarse_rmse_mm", "sensor_pose_rmse_mm", "goal_rmse_mm", "goal_rmse_exact_gTm_mm"):
        assert len(result[key]) == 2 and all(v >= 0 for v in result[key])


def test_naive_cfil_ignores_the_tactile_image(trained, tiny):
    estimator = cfil.load(trained["cfil"][0])
    goals = [estimator.goal(image) for image in tiny.tactile]
    goals.append(estimator.goal(np.zeros(tp.TACTILE_SHAPE, np.uint8)))
    assert all(np.array_equal(g, estimator.bottleneck[:2, 3]) for g in goals)
    assert np.abs(tiny.tactile[0].astype(int) - tiny.tactile[1].astype(int)).max() > 20  # the images did differ


def test_cfil_position_is_bottleneck_minus_the_regressed_move(trained, tiny):
    estimator = cfil.load(trained["cfil"][0])
    image = tiny.camera[1, 2]
    assert np.allclose(estimator.position(image), estimator.bottleneck[:2, 3] - estimator.relative(image))


def test_template_shift_moves_the_goal_by_the_cad_scale_against_world_y(trained):
    estimator = cfil.load(trained["cfil-template"][0])
    exact = cfil.CFILEstimator("cfil-template", replace(estimator.config, mounting_error=False), estimator.coarse,
                               estimator.demonstration)
    expert = estimator.demonstration.tactile
    assert np.allclose(exact.goal(expert), exact.bottleneck[:2, 3], atol=1e-9)  # the expert's grasp: CFIL's goal
    # The print 4 px to the right = the plug 4 x 0.375 = 1.5 mm further along world +Y in the hand,
    # so the gripper must stop 1.5 mm short along +Y; X is untouched.
    moved = exact.goal(shifted_columns(expert, 4)) - exact.bottleneck[:2, 3]
    assert moved[1] == pytest.approx(-0.0015, abs=0.0001)
    assert abs(moved[0]) < 1e-9


def test_template_compensation_matches_the_simulator(trained, cell):
    # Checked against physics: a real 1.5 mm offset across the finger, rendered by the cell.
    estimator = cfil.load(trained["cfil-template"][0])
    exact = cfil.CFILEstimator("cfil-template", replace(estimator.config, mounting_error=False), estimator.coarse,
                               estimator.demonstration)
    grasp = GraspPose(0.0, 0.0015)
    cell.reset(grasp)
    goal = exact.goal(cell.tactile_image())
    assert np.allclose(goal, cell.insertion_position(grasp), atol=0.0002)
    assert abs(goal[1] - exact.bottleneck[1, 3]) > 0.0012  # it did compensate


def test_a_demonstration_does_not_depend_on_what_the_cell_sensed_before(cell):
    cell.tactile_image()  # the sensor's noise runs on from here
    used, new = cfil.demonstrate(cell), cfil.demonstrate(cell_config=TINY_DATA)
    assert np.array_equal(used.tactile, new.tactile) and np.array_equal(used.bottleneck, new.bottleneck)


def test_sensor_axis_is_world_y():
    # x_m (image columns) is world +Y in the hand: the true in-plane pose follows offset_y one to one.
    poses = tp.plug_in_sensor([[0.0, 0.0], [0.0, 0.002], [0.002, 0.0]])
    assert poses[1, 0] - poses[0, 0] == pytest.approx(2.0, abs=1e-6)
    assert abs(poses[2, 0] - poses[0, 0]) < 1e-6  # the closing-axis offset is not in the plane (reason 3)
    gTm = tp.sensor_in_gripper()
    assert gTm.shape == (4, 4) and np.allclose(gTm[:3, :3] @ gTm[:3, :3].T, np.eye(3))


def test_annotation_noise_is_seeded_with_the_set_sigma():
    true = np.zeros((20000, 2))
    labels = tp.annotate(true, 0.375, seed=3)
    assert np.std(labels, axis=0) == pytest.approx([0.375, 0.375], rel=0.03)
    assert abs(np.mean(labels)) < 0.01
    assert np.array_equal(labels, tp.annotate(true, 0.375, seed=3))
    assert not np.array_equal(labels, tp.annotate(true, 0.375, seed=4))
    assert np.array_equal(tp.annotate(true + 1.0, 0.0, seed=3), true + 1.0)
    assert cfil.CFILConfig().annotation_sigma_mm == pytest.approx(24 / 64)  # one pixel
    with pytest.raises(ValueError, match="standard deviation"):
        tp.annotate(true, -1.0)


def test_tactile_cnn_trains_on_the_annotated_labels(tiny):
    true, labels = cfil.tactile_labels(tiny, TINY, seed=0)
    assert np.array_equal(true, tp.plug_in_sensor(tiny.eval_grasp))
    assert not np.allclose(true, labels) and np.abs(labels - true).max() < 5 * TINY.annotation_sigma_mm
    assert np.array_equal(labels, cfil.tactile_labels(tiny, TINY, seed=0)[1])


def test_mounting_error_changes_the_compensated_goal(trained):
    estimator = cfil.load(trained["cfil-template"][0])
    assert estimator.config.mounting_error
    config = estimator.config

    def with_(**changes):
        return cfil.CFILEstimator("cfil-template", replace(config, **changes), estimator.coarse,
                                  estimator.demonstration)

    image = shifted_columns(estimator.demonstration.tactile, 8)  # a 3 mm correction
    exact, mounted = with_(mounting_error=False).goal(image), estimator.goal(image)
    assert 1e-6 < np.linalg.norm(mounted - exact) < 0.0005  # the rotation turns the correction
    # A pure translation error cancels between gT_m and its inverse; the rotation is what does not.
    shifted_only = with_(mounting=cfil.MountingError(rotation_sigma_deg=0.0, translation_sigma_mm=5.0))
    assert np.allclose(shifted_only.goal(image), exact, atol=1e-12)
    turned = with_(mounting=cfil.MountingError(rotation_sigma_deg=5.0, translation_sigma_mm=0.0))
    assert np.linalg.norm(turned.goal(image) - exact) > 1e-5
    # No correction, nothing to turn: the expert's own grasp keeps CFIL's goal whatever the mounting.
    assert np.allclose(estimator.goal(estimator.demonstration.tactile), estimator.bottleneck[:2, 3], atol=1e-9)


def test_match_template_is_the_argmax_of_ncc_map(trained):
    expert = cfil.load(trained["cfil-template"][0]).demonstration.tactile
    template = expert[10:40, 12:44]
    image = shifted_columns(expert, 3)
    row, col, score = tp.match_template(template, image)
    scores = tp.ncc_map(template, image)
    assert np.unravel_index(np.argmax(scores), scores.shape) == (row, col) == (10, 15)
    assert scores[row, col] == pytest.approx(score)
    sub_row, sub_col, _ = tp.subpixel_peak(scores)
    assert abs(sub_row - 10) <= 0.5 and abs(sub_col - 15) <= 0.5


def test_unknown_variant_names_the_valid_ones(tiny, tmp_path):
    with pytest.raises(ValueError, match="cfil, cfil-template, cfil-tactilecnn"):
        cfil.train("cfil-magic", tiny, tmp_path, progress=False)


def test_foreign_checkpoint_says_what_it_is(tmp_path):
    path = tmp_path / "checkpoint.pt"
    torch.save({"format": "tsnvae-lite/checkpoint", "format_version": 1}, path)
    with pytest.raises(ValueError, match="a 'tsnvae-lite/checkpoint' file, not a 'tsnvae-lite/cfil-checkpoint'"):
        cfil.load(tmp_path)
    with pytest.raises(FileNotFoundError, match="train one with `python -m tsnvae_lite train --variant"):
        cfil.load(tmp_path / "missing")


def test_wrong_image_shape_names_the_shape_and_the_fix(trained):
    estimator = cfil.load(trained["cfil-tactilecnn"][0])
    with pytest.raises(ValueError, match=r"\(32, 32, 3\).*\(64, 64, 3\).*camera_image\(\)"):
        estimator.position(np.zeros((32, 32, 3), np.uint8))
    with pytest.raises(ValueError, match=r"\(4, 64, 64, 3\).*tactile_image\(\)"):
        estimator.goal(np.zeros((4, 64, 64, 3), np.uint8))
    with pytest.raises(ValueError, match="uint8"):
        estimator.goal(np.zeros((64, 64, 3), np.float32))


# ---------------------------------------------------------------- full pose (x, y, yaw)

POSE_DATA = replace(CellConfig.full_pose(), episodes=3, steps=4, seed=6)


@pytest.fixture(scope="module")
def pose_cell():
    with Cell(POSE_DATA) as c:
        yield c


@pytest.fixture(scope="module")
def pose_runs(pose_cell, tmp_path_factory):
    """Tiny full-pose data and a tiny run of each variant on it: (data, {variant: folder})."""
    dataset = data.collect(POSE_DATA, progress=False, cell=pose_cell)
    folders = {}
    for variant in cfil.VARIANTS:
        folders[variant] = tmp_path_factory.mktemp(f"pose-{variant}")
        cfil.train(variant, dataset, folders[variant], seconds=60, progress=False, config=TINY, cell=pose_cell)
    return dataset, folders


@pytest.mark.parametrize("variant", cfil.VARIANTS)
def test_full_pose_checkpoint_estimates_the_yaw_too(variant, pose_runs):
    dataset, folders = pose_runs
    estimator = cfil.load(folders[variant])
    assert estimator.dimensions == 3
    assert estimator.position(dataset.camera[0, 0]).shape == (3,) and estimator.goal(dataset.tactile[0]).shape == (3,)
    if variant != "cfil":
        assert estimator.sensor_pose(dataset.tactile[0]).shape == (3,)
    metrics = cfil.evaluate(estimator, dataset)
    assert "coarse_yaw_rmse_deg" in metrics and "goal_yaw_rmse_deg" in metrics


def test_compensation_with_the_true_yaw_puts_the_tcp_where_the_simulator_does(pose_runs, pose_cell):
    """With offset_x = 0 nothing is left uncompensated: the true (x_m, y_m, yaw) gives the insertion pose."""
    _, folders = pose_runs
    estimator = cfil.load(folders["cfil-template"])
    expert = np.append(tp.plug_in_sensor([[0.0, 0.0]])[0], 0.0)
    estimator.expert_pose = expert
    for grasp in (GraspPose(0.0, 0.002, 0.3), GraspPose(0.0, -0.0025, -0.2)):
        seen = np.append(tp.plug_in_sensor([[grasp.offset_x, grasp.offset_y]])[0], grasp.yaw)
        goal = estimator.goal_from_sensor_pose(seen, estimator.gTm_true)
        assert np.allclose(goal, pose_cell.insertion_position(grasp), atol=1e-9)


def test_template_bank_reads_the_sign_and_size_of_the_yaw(pose_runs, pose_cell):
    _, folders = pose_runs
    estimator = cfil.load(folders["cfil-template"])
    yaws = []
    for yaw in (-0.2, 0.0, 0.2):
        grasp = GraspPose(0.0, 0.0, yaw)
        pose_cell.reset(grasp, pose_cell.insertion_position(grasp), noise_seed=7)
        yaws.append(estimator.sensor_pose(pose_cell.tactile_image())[2])
    assert yaws[0] < -0.1 and abs(yaws[1]) < 0.05 and yaws[2] > 0.1


def test_yaw_labels_are_seeded_and_drawn_apart_from_the_positions():
    true = np.zeros(500)
    labels = tp.annotate_yaw(true, 2.0, seed=3)
    assert np.array_equal(labels, tp.annotate_yaw(true, 2.0, seed=3))
    assert abs(np.degrees(labels.std()) - 2.0) < 0.2
    assert not np.allclose(labels, np.radians(2.0) / tp.ANNOTATION_SIGMA_MM
                           * tp.annotate(true, tp.ANNOTATION_SIGMA_MM, seed=3))
    with pytest.raises(ValueError, match="sigma_deg"):
        tp.annotate_yaw(true, -1.0)


def test_a_full_pose_cfil_is_refused_by_the_paper_cell(pose_runs, cell):
    from tsnvae_lite import insertion_trials

    _, folders = pose_runs
    with pytest.raises(ValueError, match="3-D poses"):
        insertion_trials.run_trials(cfil.load(folders["cfil"]), insertion_trials.TrialConfig(trials=1), cell,
                                    progress=False)


def test_full_pose_cfil_is_refused_on_paper_data(pose_runs, tiny):
    _, folders = pose_runs
    with pytest.raises(ValueError, match="3-D poses"):
        cfil.evaluate(cfil.load(folders["cfil"]), tiny)


def test_ncc_maps_scores_each_template_as_ncc_map_does():
    rng = np.random.default_rng(4)
    image = rng.integers(0, 256, (24, 24, 3)).astype(np.uint8)
    templates = [rng.integers(0, 256, (8, 8, 3)).astype(np.uint8) for _ in range(3)] + [image[5:13, 7:15]]
    maps = tp.ncc_maps(templates, image)
    assert maps.shape == (4, 17, 17)
    for template, scores in zip(templates, maps, strict=True):
        assert np.allclose(scores, tp.ncc_map(template, image), atol=1e-12)
    assert np.unravel_index(np.argmax(maps[3]), maps[3].shape) == (5, 7) and maps[3].max() > 1 - 1e-9
