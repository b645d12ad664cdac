"""The lessons' runs: each lesson trains what WORLD_MODELS lists, and `lessons prepare` trains them all once."""

from __future__ import annotations

import numpy as np
import pytest

from tsnvae_lite import models, runmode
from tsnvae_lite.sim import gelsight
from tsnvae_lite.teaching import lessons, mine

from .test_exercises import _solution_functions
from .test_insertion_trials import Oracle


def test_prepare_trains_every_lesson_run_and_the_cfil_baselines_on_the_lesson_budgets(monkeypatch):
    trained, cfil = [], []
    data_of = lambda lesson: ("pose train", "pose val") if lesson in lessons.FULL_POSE_LESSONS else ("train", "val")
    monkeypatch.setattr(lessons, "lesson_datasets", data_of)
    monkeypatch.setattr(lessons, "run",
                        lambda config, data, budget, progress, yours, report: trained.append((config, budget, data)))
    monkeypatch.setattr(lessons, "train_cfil", lambda data, progress: cfil.append(data) or {"cfil": None})
    prepared = lessons.prepare(progress=False)
    expected = [(models.variant(v, **settings), lessons.budget(lesson), data_of(lesson))
                for lesson, runs in lessons.WORLD_MODELS.items() for _, v, settings in runs]
    assert trained == expected
    assert ("pose train", "pose val") in {data for *_, data in trained}  # lesson 07 trains on the full pose
    assert cfil == [data_of(lesson) for lesson in lessons.TRIAL_LESSONS] == [("train", "val"),
                                                                             ("pose train", "pose val")]
    assert len(prepared) == len(expected) + len(lessons.TRIAL_LESSONS)


def test_every_solution_notebook_is_a_declared_lesson_and_every_lesson_has_one():
    from tsnvae_lite.paths import SOLUTIONS
    from tsnvae_lite.teaching.catalogue import EXERCISES

    assert [lesson.stem for lesson in lessons.LESSONS] == sorted(p.stem for p in SOLUTIONS.glob("*.ipynb"))
    assert {e.lesson for e in EXERCISES} <= {lesson.stem for lesson in lessons.LESSONS}
    for lesson in lessons.LESSONS:  # what a lesson trains, it declares whole
        assert bool(lesson.runs) == (lesson.budget is not None), lesson.stem
        assert not lesson.trials or lesson.trials in {label for label, _, _ in lesson.runs}, lesson.stem
        same_runs = all(run in lessons.WORLD_MODELS.get(lesson.earlier, ()) for run in lesson.runs)  # trained once
        assert not lesson.earlier or (lessons.BUDGETS[lesson.earlier] == lesson.budget and same_runs), lesson.stem


def test_every_lesson_trains_a_fixed_number_of_steps_in_either_mode(monkeypatch):
    assert set(lessons.BUDGETS) == set(lessons.WORLD_MODELS)
    for mode in ("0", "1"):
        monkeypatch.setenv(runmode.ENV_VAR, mode)
        for lesson in lessons.WORLD_MODELS:
            budget = lessons.budget(lesson)
            assert budget.steps > 0 and budget.tactile_phase_steps <= budget.steps * 3.5  # at most Table I's share
    with pytest.raises(KeyError, match="trains no world model"):
        lessons.budget("02_gelsight_sensor_model")


def test_table_one_never_starts_the_long_pipeline_unasked(monkeypatch, tmp_path, capsys):
    from tsnvae_lite.experiments import reproduce

    monkeypatch.setenv(runmode.ENV_VAR, "0")
    monkeypatch.setattr(reproduce, "run", lambda *a, **k: pytest.fail("reproduce ran without run=True"))
    assert lessons.table_one(tmp_path) is None
    assert "make reproduce" in capsys.readouterr().out
    (tmp_path / "table1.md").write_text("| a table |")
    (tmp_path / "reproduce.json").write_text("{}")
    assert lessons.table_one(tmp_path) == ("| a table |", tmp_path / "errors.png")


def test_lesson_04_sweeps_sigma_x_from_newtonian_vae_to_the_paper():
    sweep = [settings["sigma_x"] for _, _, settings in lessons.WORLD_MODELS["04_sigma_x_failure"]]
    assert sweep == list(lessons.SIGMA_SWEEP) and max(sweep) == 1.0 and min(sweep) == models.variant("ts-nvae").sigma_x


def test_a_lesson_run_folder_changes_with_the_training_settings(monkeypatch):
    from dataclasses import replace

    from tests.conftest import synthetic_dataset

    data, config, budget = synthetic_dataset(), models.variant("ts-nvae"), lessons.TEST_BUDGET
    kit = lessons.run_folder(config, data, budget)
    assert lessons.run_folder(config, data, budget) == kit  # the same settings, the same run
    original = lessons.train_config
    monkeypatch.setattr(lessons, "train_config", lambda b, s=0: replace(original(b, s), learning_rate=3e-4))
    assert lessons.run_folder(config, data, budget) != kit  # another optimiser never serves the kit's run


def test_the_lessons_train_the_papers_objective_without_the_kits_regularisers():
    for lesson, runs in lessons.WORLD_MODELS.items():
        for label, variant, settings in runs:
            assert models.variant(variant, **settings).camera_warp == 0.0, (lesson, label)  # Table I's ts-nvae: 0.006
        assert lessons.train_config(lessons.budget(lesson)).tactile_weight_decay == 0.0, lesson
    assert models.variant("ts-nvae").camera_warp > 0


def test_the_lessons_data_are_collected_once_and_again_when_the_collecting_code_changes(monkeypatch, tmp_path):
    import numpy as np

    from tsnvae_lite import data, paths

    monkeypatch.setattr(paths, "LESSON_RUNS", tmp_path)
    collected, collect = [], data.collect
    monkeypatch.setattr(data, "collect", lambda config, **kw: collected.append(config) or collect(config, **kw))
    first = lessons.datasets(2, 1)
    again = lessons.datasets(2, 1)
    assert [(c.episodes, c.seed) for c in collected] == [(2, 0), (1, 1)]  # the second call reads the files
    assert all(np.array_equal(a.camera, b.camera) and np.array_equal(a.action, b.action)
               for a, b in zip(first, again, strict=True))
    pose = lessons.datasets(2, 1, full_pose=True)
    assert len(collected) == 4 and pose[0].action.shape[-1] == 3  # the full pose keeps its own files
    monkeypatch.setattr(lessons, "source_digest", lambda *sources: "changed")  # as if the simulator were edited
    lessons.datasets(2, 1)
    assert len(collected) == 6


def test_a_source_digest_changes_with_any_file_but_bytecode(tmp_path):
    (tmp_path / "sim").mkdir()
    (tmp_path / "sim" / "gelsight.py").write_text("SHADING = 1\n")
    digest = lessons.source_digest(tmp_path)
    (tmp_path / "sim" / "gelsight.cpython-311.pyc").write_bytes(b"bytecode")
    assert lessons.source_digest(tmp_path) == digest
    (tmp_path / "sim" / "gelsight.py").write_text("SHADING = 2\n")
    assert lessons.source_digest(tmp_path) != digest


@pytest.mark.xdist_group("lesson_05")
def test_lesson_05_trains_the_students_lz_a_wrong_one_changes_the_outcome_a_right_one_does_not():
    """The trainings of lesson 05 run the student's passed L_z: a right one (other source, the same arithmetic)
    trains the reference's figures exactly, in a run of its own; a planted wrong one (no −log p(I_g|x_g), so
    nothing ties the tactile prediction to the goal image) trains another insertion position."""
    import numpy as np

    from tsnvae_lite.models import tactile
    from tsnvae_lite.teaching import mine

    data = lessons.lesson_datasets("05_ts_nvae")
    config = models.variant("ts-nvae", **lessons.PAPER_SETTINGS)
    budget = lessons.Budget(30, 30)  # a few steps tell a right L_z from a wrong one
    reference, (_, expected, _) = tactile.lz, lessons.run(config, data, budget, progress=False)

    def right(*args):
        return reference(*args)

    def planted(*args):
        terms = reference(*args)
        return {**terms, "g_nll": 0 * terms["g_nll"]}

    figures = {}
    for name, function in (("right", right), ("planted", planted)):
        mine.record("ts_nvae_lz", function, passed=True)
        with mine.installed(lessons.pipeline("05_ts_nvae", "training")):
            yours = mine.fingerprint(lessons.pipeline("05_ts_nvae", "training"))
            assert yours and lessons.run_folder(config, data[0], budget, yours=yours).name.count("yours")
            figures[name] = lessons.run(config, data, budget, progress=False, yours=yours)[1]
        assert tactile.lz is reference  # the library's own again after the block
    assert np.array_equal(figures["right"].insertion_latent, expected.insertion_latent)
    assert figures["right"].r == expected.r
    assert not np.allclose(figures["planted"].insertion_latent, expected.insertion_latent, atol=1e-4)


def test_lesson_06s_world_model_trials_run_the_students_controller_and_the_baselines_the_librarys(cell):
    names = lessons.pipeline("06_control_vs_cfil", "trials")
    estimators = {"ts-nvae": Oracle(cell), "cfil": Oracle(cell)}  # a world model's name and a CFIL baseline's
    library = lessons.trials(estimators, cell, progress=False, yours=names)  # nothing passed: the library's controller

    def p_control(x_goal, x_now, alpha):  # planted: steers away from the goal
        return alpha * (np.asarray(x_now, float) - np.asarray(x_goal, float))

    solutions = _solution_functions()
    try:
        for name in names:
            mine.record(name, solutions[name], True)
        right = lessons.trials(estimators, cell, progress=False, yours=names)
        mine.record("p_control", p_control, True)
        wrong = lessons.trials(estimators, cell, progress=False, yours=names)
        line = lessons.controller_line(wrong["ts-nvae"], "ts-nvae", names)
    finally:
        mine.forget()
    assert right == library  # a right controller gives the library's trials exactly
    assert wrong["ts-nvae"]["summary"]["successes"] == 0 < library["ts-nvae"]["summary"]["successes"]
    assert wrong["cfil"] == library["cfil"]  # the baselines keep the library's controller
    assert line.startswith("your controller (your p_control, your limit_speed and your control_loop) inserted 0/")


def test_lesson_02_renders_with_the_students_shading_and_says_how_far_from_the_librarys():
    sensor = gelsight.TactileSensor()
    depths = [gelsight.plug_depth(sensor.config, 1.0, -0.5, 3.0), gelsight.plug_depth(sensor.config, -2.0, 1.5, 4.0)]
    library = sensor.render(depths[0], rng=np.random.default_rng(0))
    assert lessons.rendering_line(sensor, depths).startswith("the library's surface_normals and shade rendered")

    def shade(normals, light_dirs, light_rgb, ambient_rgb, diffuse, specular, shininess):  # planted: no gloss
        return ambient_rgb + diffuse * np.maximum(normals @ light_dirs.T, 0) @ light_rgb

    solutions = _solution_functions()
    try:
        for name in lessons.pipeline("02_gelsight_sensor_model", "rendering"):
            mine.record(name, solutions[name], True)
        right, line = lessons.rendering_difference(sensor, depths), lessons.rendering_line(sensor, depths)
        mine.record("shade", shade, True)
        with mine.installed(lessons.pipeline("02_gelsight_sensor_model", "rendering")):
            planted = sensor.render(depths[0], rng=np.random.default_rng(0))
        wrong = lessons.rendering_difference(sensor, depths)
    finally:
        mine.forget()
    assert right == 0 and line.startswith("your surface_normals and your shade rendered these 2 tactile images")
    assert wrong >= 10 and wrong >= np.abs(planted.astype(int) - library).max() > 0
    assert np.array_equal(sensor.render(depths[0], rng=np.random.default_rng(0)), library)  # the library's again


def test_lesson_06_goes_on_with_the_students_lesson_05_run_and_the_key_with_the_librarys(monkeypatch, tmp_path):
    import json
    import os

    from tests.conftest import synthetic_dataset
    from tsnvae_lite import paths, train

    monkeypatch.setattr(paths, "LESSON_RUNS", tmp_path)
    data, lesson = (synthetic_dataset(), synthetic_dataset(seed=1)), "06_control_vs_cfil"
    (label, variant, settings), = lessons.WORLD_MODELS[lesson]
    config, budget = models.variant(variant, **settings), lessons.budget(lesson)
    used = []

    def run(config, data, budget, progress, yours, report):
        lessons.run_folder(config, data[0], budget, yours=yours).mkdir(exist_ok=True)
        used.append(yours)

    monkeypatch.setattr(lessons, "run", run)
    lessons.train_lesson(lesson, data, live=False)
    assert used == [""] and "the library's run of lesson 05" in lessons.earlier_line(lesson, data)
    mine.forget()
    mine.record("ts_nvae_lz", _solution_functions()["ts_nvae_lz"], passed=True)
    try:
        lessons.train_lesson("05_ts_nvae", data, live=False)  # the student's L_z trains lesson 05's runs
    finally:
        mine.forget()
    first = lessons.run_folder(config, data[0], budget, yours=used[1])
    assert used[1] and json.loads((first / lessons.YOURS_FILE).read_text()) == {"lesson": "05_ts_nvae",
                                                                                "functions": ["ts_nvae_lz"]}
    (first / train.METRICS).write_text("{}")
    newer = lessons.run_folder(config, data[0], budget, yours="bbbb2222")
    newer.mkdir()
    (newer / lessons.YOURS_FILE).write_text(json.dumps({"lesson": "05_ts_nvae",
                                                         "functions": ["ts_nvae_lz", "ts_nvae_objective"]}))
    (newer / train.METRICS).write_text("{}")
    os.utime(first / train.METRICS, (1, 1))
    other = lessons.run_folder(config, data[0], budget, yours="dddd4444")  # newest, but lesson 04's sweep trained it
    other.mkdir()
    (other / lessons.YOURS_FILE).write_text(json.dumps({"lesson": "04_sigma_x_failure", "functions": ["ts_nvae_lx"]}))
    (other / train.METRICS).write_text("{}")
    lessons.run_folder(config, data[0], budget, yours="cccc3333").mkdir()  # still training: no metrics yet
    del used[:]
    lessons.train_lesson(lesson, data, live=False)
    lessons.train_lesson(lesson, data, live=False, earlier=False)  # the answer key's and `lessons prepare`'s
    assert used == ["bbbb2222", ""]
    assert lessons.earlier_line(lesson, data) == \
        f"{label}: your run of lesson 05, trained with your ts_nvae_lz, ts_nvae_objective"
    with pytest.raises(KeyError, match="trains its own runs"):
        lessons.earlier_line("05_ts_nvae", data)
