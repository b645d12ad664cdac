"""Insertion trials (Experiment 2): every method runs a trial end to end; the harness and `evaluate`."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tsnvae_lite import insertion_trials, methods, models, train
from tsnvae_lite.baselines import cfil
from tsnvae_lite.control import ControlConfig
from tsnvae_lite.sim import GraspPose

from .conftest import run_kit

QUICK1, QUICK2 = (train.TrainConfig(steps=n, batch_size=2, threads=1, device="cpu", tactile_phase_steps=2)
                  for n in (1, 2))

SHORT = ControlConfig(max_steps=4)


class Oracle:
    """Reads the simulator instead of images: what a perfect estimator would say (tests the harness)."""

    variant = "oracle"

    def __init__(self, cell):
        self.cell = cell

    def position(self, camera_image):
        return self.cell.tcp_position()[:2]

    def goal(self, tactile_image):
        return self.cell.insertion_position()


def test_a_perfect_estimator_inserts_every_time(cell):
    report = insertion_trials.run_trials(Oracle(cell), insertion_trials.TrialConfig(trials=3, seed=1), cell,
                                         progress=False)
    summary = report["summary"]
    assert summary["trials"] == 3 and summary["successes"] == 3
    assert summary["error_mm_mean"] < 0.1  # the stopping tolerance is 0.05 mm
    assert summary["converged"] == 3 and 0 < summary["seconds_mean"] < 10
    assert [t["stopped"] for t in report["trials"]] == ["converged"] * 3


def test_trials_are_seeded(cell):
    one = insertion_trials.run_trials(Oracle(cell), insertion_trials.TrialConfig(trials=2, seed=4), cell,
                                      progress=False)
    two = insertion_trials.run_trials(Oracle(cell), insertion_trials.TrialConfig(trials=2, seed=4), cell,
                                      progress=False)
    other = insertion_trials.run_trials(Oracle(cell), insertion_trials.TrialConfig(trials=2, seed=5), cell,
                                        progress=False)
    assert one["trials"] == two["trials"]
    assert one["trials"][0]["grasp_mm"] != other["trials"][0]["grasp_mm"]


def test_a_trial_does_not_depend_on_what_the_cell_did_before(cell):
    class Recording(Oracle):  # keeps the tactile image it was shown
        def goal(self, tactile_image):
            self.seen = tactile_image.copy()
            return super().goal(tactile_image)

    grasp, start = GraspPose(0.001, -0.002), cell.insertion_position(GraspPose(0.001, -0.002)) + 0.003
    first, second = Recording(cell), Recording(cell)
    insertion_trials.trial(cell, first, grasp, start, SHORT, noise_seed=(0, 1))
    for _ in range(3):
        cell.tactile_image()  # advances the sensor's noise generator
    insertion_trials.trial(cell, second, grasp, start, SHORT, noise_seed=(0, 1))
    assert np.array_equal(first.seen, second.seen)


def test_a_method_tried_after_others_on_the_same_cell_does_as_on_a_new_cell(tiny):
    """Lesson 06's order on one cell: ts-nvae's trials, a CFIL baseline recorded and tried, then ts-nvae again."""
    from tsnvae_lite.sim import Cell

    dataset, folder = tiny
    train.train(models.variant("ts-nvae"), QUICK1, dataset, folder / "ts-nvae-first", progress=False)
    world_model = methods.load("ts-nvae", folder / "ts-nvae-first")
    trials = insertion_trials.TrialConfig(trials=2, seed=3, control=SHORT)

    def cfil_trials(cell, name):  # cfil-template: its goal reads the expert's print, recorded on this cell
        cfil.train("cfil-template", dataset, folder / name, seed=0, progress=False,
                   config=cfil.CFILConfig(coarse_steps=3), cell=cell)
        return insertion_trials.run_trials(cfil.load(folder / name), trials, cell, progress=False, keep_paths=True)

    with Cell() as cell:
        cfil_alone = cfil_trials(cell, "cfil-alone")
    with Cell() as cell:
        world_model_alone = insertion_trials.run_trials(world_model, trials, cell, progress=False, keep_paths=True)
        cfil_after = cfil_trials(cell, "cfil-after")
        world_model_after = insertion_trials.run_trials(world_model, trials, cell, progress=False, keep_paths=True)
    for alone, after in ((cfil_alone, cfil_after), (world_model_alone, world_model_after)):
        for one, other in zip(alone["trials"], after["trials"], strict=True):
            assert np.array_equal(one["error_xy_mm"], other["error_xy_mm"]) and one["error_mm"] == other["error_mm"]
            assert np.array_equal(one["tcp_m"], other["tcp_m"]) and one["goal_m"] == other["goal_m"]


def test_a_blind_estimator_fails_by_the_grasp_offset(cell):
    class Blind(Oracle):  # goes to the insertion position of a perfect grasp, whatever the real one
        def goal(self, tactile_image):
            return self.cell.insertion_position(GraspPose(0.0, 0.0))

    cell.reset(GraspPose(0.0025, -0.0025))
    record = insertion_trials.trial(cell, Blind(cell), GraspPose(0.0025, -0.0025), cell.insertion_position() + 0.004)
    assert not record["success"]
    assert record["error_mm"] == pytest.approx(np.hypot(2.5, 2.5), abs=0.15)


class PoseOracle(Oracle):
    def position(self, camera_image):
        return self.cell.tcp_pose()

    def goal(self, tactile_image):
        return self.cell.insertion_position()


def test_in_the_full_pose_cell_a_perfect_estimator_squares_every_yawed_grasp():
    from tsnvae_lite.sim import Cell, CellConfig

    with Cell(CellConfig.full_pose()) as cell:
        oracle = PoseOracle(cell)
        oracle.dimensions = 3
        report = insertion_trials.run_trials(oracle, insertion_trials.TrialConfig(trials=3, seed=1), cell,
                                             progress=False)
        yaws = [t["grasp_yaw_deg"] for t in report["trials"]]
        assert report["summary"]["successes"] == 3 and max(abs(y) for y in yaws) > 2  # the grasps were turned
        assert report["summary"]["yaw_error_deg_mean"] < 0.1
        with pytest.raises(ValueError, match="oracle estimates 2-D poses, and the trials run in the full-pose cell"):
            insertion_trials.run_trials(Oracle(cell), insertion_trials.TrialConfig(trials=1), cell, progress=False)


def test_summary_keys():
    summary = insertion_trials.summarise([{"success": True, "error_mm": 0.2, "seconds": 1.0},
                                    {"success": False, "error_mm": 1.4, "seconds": None}])
    assert summary["trials"] == 2 and summary["successes"] == 1
    assert summary["error_mm_mean"] == pytest.approx(0.8) and summary["error_mm_std"] == pytest.approx(0.6)
    assert summary["converged"] == 1 and summary["seconds_mean"] == 1.0


@pytest.mark.parametrize("method", ["ts-nvae", "nvae"])
def test_each_world_model_runs_a_trial(method, tiny, cell):
    dataset, folder = tiny
    train.train(models.variant(method), QUICK2, dataset, folder / method, progress=False)
    estimator = methods.load(method, folder / method, folder / "train.npz")
    record = insertion_trials.trial(cell, estimator, GraspPose(0.001, 0.0),
                                    cell.insertion_position(GraspPose()) + 0.002, SHORT)
    assert record["stopped"] in ("converged", "step limit", "left the workspace")
    assert isinstance(record["success"], bool) and record["error_mm"] >= 0


@pytest.mark.parametrize("method", cfil.VARIANTS)
def test_each_cfil_variant_runs_a_trial(method, tiny, cell):
    dataset, folder = tiny
    config = cfil.CFILConfig(coarse_steps=3, tactile_steps=2)
    cfil.train(method, dataset, folder / method, seed=0, progress=False, config=config, cell=cell)
    estimator = methods.load(method, folder / method)
    record = insertion_trials.trial(cell, estimator, GraspPose(0.0, 0.001),
                                    cell.insertion_position(GraspPose()) + 0.002, SHORT)
    assert record["steps"] >= 1 and len(record["goal_m"]) == 2


def test_loading_a_method_refuses_a_mismatch_and_names_the_choices(tiny):
    _, folder = tiny
    train.train(models.variant("ts-nvae"), QUICK1, tiny[0], folder / "mismatch", progress=False)
    with pytest.raises(ValueError, match="holds a 'ts-nvae' model"):
        methods.load("ts-nvae-noaddkl", folder / "mismatch")
    with pytest.raises(ValueError, match="use one of ts-nvae"):
        methods.load("resnet", folder / "mismatch")
    with pytest.raises(ValueError, match="goal image"):
        train.train(models.variant("nvae"), QUICK1, tiny[0], folder / "nvae-goal", progress=False)
        methods.load("nvae", folder / "nvae-goal")


def test_evaluate_command_writes_trials_and_summary(tiny, tmp_path):
    dataset, folder = tiny
    train.train(models.variant("ts-nvae"), QUICK2, dataset, folder / "cli", progress=False)
    out = tmp_path / "eval.json"
    done = run_kit("evaluate", "--method", "ts-nvae", "--checkpoint", str(folder / "cli"), "--trials", "2",
                   "--seed", "3", "--json", str(out), "--quiet")
    assert done.returncode == 0, done.stderr
    report = json.loads(out.read_text())
    assert {"trials", "successes", "error_mm_mean", "error_mm_std"} <= set(report["summary"])
    assert len(report["trials"]) == 2 and report["summary"]["trials"] == 2
    assert {"success", "error_mm", "seconds"} <= set(report["trials"][0])


def test_evaluate_command_fails_clearly_on_a_missing_checkpoint(tmp_path):
    done = run_kit("evaluate", "--method", "ts-nvae", "--checkpoint", str(tmp_path / "nothing"), "--quiet")
    assert done.returncode == 2
    assert "no checkpoint" in done.stderr and "Traceback" not in done.stderr


def test_error_against_grasp_recovers_a_known_dependence():
    rng = np.random.default_rng(3)
    grasp = rng.uniform(-3, 3, size=(12, 2))
    error = np.c_[0.6 * grasp[:, 0] - 0.8, 0.1 * grasp[:, 1]]  # X: 60 % of the grasp left, 0.8 mm bias
    trials = [{"grasp_mm": g.tolist(), "error_xy_mm": e.tolist()} for g, e in zip(grasp, error, strict=True)]
    fit = insertion_trials.error_against_grasp(trials)
    assert fit["X"]["per_mm_grasp_x"] == pytest.approx(0.6) and fit["X"]["bias_mm"] == pytest.approx(-0.8)
    assert fit["X"]["per_mm_grasp_y"] == pytest.approx(0.0, abs=1e-9) and fit["X"]["residual_mm"] < 1e-9
    assert fit["Y"]["per_mm_grasp_y"] == pytest.approx(0.1)
    with pytest.raises(ValueError, match="at least 4"):
        insertion_trials.error_against_grasp(trials[:3])


def test_dataset_head_keeps_the_first_episodes(tiny):
    dataset, _ = tiny
    first = dataset.head(1)
    assert first.episodes == 1 and np.array_equal(first.camera[0], dataset.camera[0])
    with pytest.raises(ValueError, match="holds 2"):
        dataset.head(3)
