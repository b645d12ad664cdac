"""Insertion trials (Experiment 2): every method runs a trial end to end; the harness and `evaluate`."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tsnvae_lite import data, evaluation, models, train
from tsnvae_lite.baselines import cfil
from tsnvae_lite.control import ControlConfig
from tsnvae_lite.sim import Cell, CellConfig, GraspPose

from .conftest import run_kit

QUICK1, QUICK2 = (train.TrainConfig(steps=n, batch_size=2, threads=1, device="cpu", tactile_phase_steps=2) for n in (1, 2))

SHORT = ControlConfig(max_steps=4)


@pytest.fixture(scope="module")
def cell():
    with Cell() as c:
        yield c


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A real (tiny) dataset from the cell, and a folder for runs."""
    folder = tmp_path_factory.mktemp("runs")
    dataset = data.collect(CellConfig(episodes=2, steps=3, seed=5), progress=False)
    data.save(dataset, folder / "train.npz")
    return dataset, folder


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
    report = evaluation.run_trials(Oracle(cell), evaluation.TrialConfig(trials=3, seed=1), cell, progress=False)
    summary = report["summary"]
    assert summary["trials"] == 3 and summary["successes"] == 3
    assert summary["error_mm_mean"] < 0.1  # the stopping tolerance is 0.05 mm
    assert summary["converged"] == 3 and 0 < summary["seconds_mean"] < 10
    assert [t["stopped"] for t in report["trials"]] == ["converged"] * 3


def test_trials_are_seeded(cell):
    one = evaluation.run_trials(Oracle(cell), evaluation.TrialConfig(trials=2, seed=4), cell, progress=False)
    two = evaluation.run_trials(Oracle(cell), evaluation.TrialConfig(trials=2, seed=4), cell, progress=False)
    other = evaluation.run_trials(Oracle(cell), evaluation.TrialConfig(trials=2, seed=5), cell, progress=False)
    assert one["trials"] == two["trials"]
    assert one["trials"][0]["grasp_mm"] != other["trials"][0]["grasp_mm"]


def test_a_trial_does_not_depend_on_what_the_cell_did_before(cell):
    class Recording(Oracle):  # keeps the tactile image it was shown
        def goal(self, tactile_image):
            self.seen = tactile_image.copy()
            return super().goal(tactile_image)

    grasp, start = GraspPose(0.001, -0.002), cell.insertion_position(GraspPose(0.001, -0.002)) + 0.003
    first, second = Recording(cell), Recording(cell)
    evaluation.trial(cell, first, grasp, start, SHORT, noise_seed=(0, 1))
    for _ in range(3):
        cell.tactile_image()  # advances the sensor's noise generator
    evaluation.trial(cell, second, grasp, start, SHORT, noise_seed=(0, 1))
    assert np.array_equal(first.seen, second.seen)


def test_a_blind_estimator_fails_by_the_grasp_offset(cell):
    class Blind(Oracle):  # goes to the insertion position of a perfect grasp, whatever the real one
        def goal(self, tactile_image):
            return self.cell.insertion_position(GraspPose(0.0, 0.0))

    cell.reset(GraspPose(0.0025, -0.0025))
    record = evaluation.trial(cell, Blind(cell), GraspPose(0.0025, -0.0025), cell.insertion_position() + 0.004)
    assert not record["success"]
    assert record["error_mm"] == pytest.approx(np.hypot(2.5, 2.5), abs=0.15)


def test_summary_keys():
    summary = evaluation.summarise([{"success": True, "error_mm": 0.2, "seconds": 1.0},
                                    {"success": False, "error_mm": 1.4, "seconds": None}])
    assert summary["trials"] == 2 and summary["successes"] == 1
    assert summary["error_mm_mean"] == pytest.approx(0.8) and summary["error_mm_std"] == pytest.approx(0.6)
    assert summary["converged"] == 1 and summary["seconds_mean"] == 1.0


@pytest.mark.parametrize("method", ["ts-nvae", "nvae"])
def test_each_world_model_runs_a_trial(method, tiny, cell):
    dataset, folder = tiny
    train.train(models.variant(method), QUICK2, dataset, folder / method, progress=False)
    estimator = evaluation.load_method(method, folder / method, folder / "train.npz")
    record = evaluation.trial(cell, estimator, GraspPose(0.001, 0.0), cell.insertion_position(GraspPose()) + 0.002, SHORT)
    assert record["stopped"] in ("converged", "step limit", "left the workspace")
    assert isinstance(record["success"], bool) and record["error_mm"] >= 0


@pytest.mark.parametrize("method", cfil.VARIANTS)
def test_each_cfil_variant_runs_a_trial(method, tiny, cell):
    dataset, folder = tiny
    config = cfil.CFILConfig(coarse_steps=3, tactile_steps=2)
    cfil.train(method, dataset, folder / method, seed=0, progress=False, config=config, cell=cell)
    estimator = evaluation.load_method(method, folder / method)
    record = evaluation.trial(cell, estimator, GraspPose(0.0, 0.001), cell.insertion_position(GraspPose()) + 0.002, SHORT)
    assert record["steps"] >= 1 and len(record["goal_m"]) == 2


def test_load_method_refuses_a_mismatch_and_names_the_choices(tiny):
    _, folder = tiny
    train.train(models.variant("ts-nvae"), QUICK1, tiny[0], folder / "mismatch", progress=False)
    with pytest.raises(ValueError, match="holds a 'ts-nvae' model"):
        evaluation.load_method("ts-nvae-noaddkl", folder / "mismatch")
    with pytest.raises(ValueError, match="use one of ts-nvae"):
        evaluation.load_method("resnet", folder / "mismatch")
    with pytest.raises(ValueError, match="goal image"):
        train.train(models.variant("nvae"), QUICK1, tiny[0], folder / "nvae-goal", progress=False)
        evaluation.load_method("nvae", folder / "nvae-goal")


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


def test_reproduce_fast_writes_table1_resumes_and_feeds_the_study(tmp_path):
    out = tmp_path / "results"
    done = run_kit("reproduce", "--fast", "--out", str(out), "--threads", "1", "--quiet")
    assert done.returncode == 0, done.stderr[-2000:]
    table = json.loads((out / "table1.json").read_text())
    assert set(table) == set(evaluation.METHODS)
    for summary in table.values():
        assert {"trials", "successes", "error_mm_mean", "error_mm_std"} <= set(summary)
    assert table["ts-nvae"]["trials"] == 2 and table["nvae"]["trials"] == 1  # fast_config: 2 main, 1 other
    markdown = (out / "table1.md").read_text()
    assert all(f"`{m}`" in markdown for m in evaluation.METHODS) and "100% (40/40)" in markdown  # the paper's column
    for figure in ("errors.png", "latent_maps.png", "alpha_sweep.png"):
        assert (out / figure).stat().st_size > 1000
    trials_before = (out / "trials" / "ts-nvae.json").stat().st_mtime_ns
    again = run_kit("reproduce", "--fast", "--out", str(out), "--threads", "1")
    assert again.returncode == 0 and "already run" in again.stdout
    assert (out / "trials" / "ts-nvae.json").stat().st_mtime_ns == trials_before
    timing = json.loads((out / "reproduce.json").read_text())
    assert timing["runs"] == 2 and timing["seconds"] > timing["last_run_seconds"]  # the resumed run adds its time
    assert "summed over the 2 runs" in (out / "table1.md").read_text()

    # The study (sample efficiency, seeds) on the same folder; one test, so the reproduce run is made once.
    done = run_kit("study", "--fast", "--out", str(out), "--threads", "1", "--quiet")
    assert done.returncode == 0, done.stderr[-2000:]
    efficiency = json.loads((out / "study" / "sample_efficiency.json").read_text())
    table_steps = json.loads((out / "runs" / "ts-nvae" / "metrics.json").read_text())["steps"]
    assert [row["episodes"] for row in efficiency] == [2, 4] and all(row["steps"] == table_steps for row in efficiency)
    assert efficiency[-1]["run"] == str(out / "runs" / "ts-nvae")  # all episodes, seed 0: Table I's own run
    seeds = json.loads((out / "study" / "seeds.json").read_text())
    assert set(seeds) == {"ts-nvae", *evaluation.CFIL_METHODS}
    for summary in seeds.values():
        assert summary["seeds"] == [0, 1] and len(summary["runs"]) == 2
        errors = [run["error_mm_mean"] for run in summary["runs"]]
        assert summary["error_mm_mean"] == pytest.approx(np.mean(errors))
        assert summary["error_mm_std"] == pytest.approx(np.std(errors))
    assert (out / "trials" / "ts-nvae.json").stat().st_mtime_ns == trials_before  # Table I's trials reused
    assert (out / "study" / "sample_efficiency.png").stat().st_size > 1000
    assert "| `cfil-template` | 0, 1 |" in (out / "study" / "study.md").read_text()


def test_error_against_grasp_recovers_a_known_dependence():
    rng = np.random.default_rng(3)
    grasp = rng.uniform(-3, 3, size=(12, 2))
    error = np.c_[0.6 * grasp[:, 0] - 0.8, 0.1 * grasp[:, 1]]  # X: 60 % of the grasp left, 0.8 mm bias
    trials = [{"grasp_mm": g.tolist(), "error_xy_mm": e.tolist()} for g, e in zip(grasp, error)]
    fit = evaluation.error_against_grasp(trials)
    assert fit["X"]["per_mm_grasp_x"] == pytest.approx(0.6) and fit["X"]["bias_mm"] == pytest.approx(-0.8)
    assert fit["X"]["per_mm_grasp_y"] == pytest.approx(0.0, abs=1e-9) and fit["X"]["residual_mm"] < 1e-9
    assert fit["Y"]["per_mm_grasp_y"] == pytest.approx(0.1)
    with pytest.raises(ValueError, match="at least 4"):
        evaluation.error_against_grasp(trials[:3])


def test_study_needs_a_reproduce_folder(tmp_path):
    done = run_kit("study", "--out", str(tmp_path), "--quiet")
    assert done.returncode == 2 and "run `python -m tsnvae_lite reproduce" in done.stderr


def test_dataset_head_keeps_the_first_episodes(tiny):
    dataset, _ = tiny
    first = dataset.head(1)
    assert first.episodes == 1 and np.array_equal(first.camera[0], dataset.camera[0])
    with pytest.raises(ValueError, match="holds 2"):
        dataset.head(3)
