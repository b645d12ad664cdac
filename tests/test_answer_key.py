"""The lessons' answer key: a lesson's figures beside the key's, and a failure in test mode when they differ."""

from __future__ import annotations

from dataclasses import asdict
from types import SimpleNamespace

import pytest

from tsnvae_lite import runmode
from tsnvae_lite.teaching import answer_key, lessons

KEY = {"test": {"lessons": {"05_ts_nvae": {"ts-nvae: r X": 0.95, "ts-nvae: slope X": 1.0,
                                           "ts-nvae: xg_error_mm": 0.3}}}}


def test_figures_within_the_tolerance_pass_and_are_printed_beside_the_key(monkeypatch, capsys):
    monkeypatch.setenv(runmode.ENV_VAR, "1")
    off = answer_key.show("05_ts_nvae", {"ts-nvae: r X": 0.951, "ts-nvae: slope X": 1.04, "ts-nvae: xg_error_mm": 0.35},
                          KEY)
    out = capsys.readouterr().out
    assert off == [] and "0.9510" in out and "0.9500" in out and "test mode" in out


@pytest.mark.parametrize("figure, value", [("ts-nvae: r X", 0.93), ("ts-nvae: slope X", 1.2),
                                           ("ts-nvae: xg_error_mm", 0.45)])
def test_a_figure_outside_the_tolerance_fails_in_test_mode(monkeypatch, figure, value):
    monkeypatch.setenv(runmode.ENV_VAR, "1")
    figures = {**KEY["test"]["lessons"]["05_ts_nvae"], figure: value}
    with pytest.raises(answer_key.AnswerKeyMismatch, match=figure):
        answer_key.show("05_ts_nvae", figures, KEY)


def test_in_the_full_setting_a_difference_is_reported_not_raised(monkeypatch, capsys):
    monkeypatch.setenv(runmode.ENV_VAR, "0")
    key = {"full": KEY["test"]}
    assert answer_key.show("05_ts_nvae", {"ts-nvae: r X": 0.5}, key) == ["ts-nvae: r X"]
    assert "outside the key's tolerance" in capsys.readouterr().out


def test_a_figure_the_key_lacks_fails_in_test_mode(monkeypatch):
    monkeypatch.setenv(runmode.ENV_VAR, "1")
    with pytest.raises(answer_key.AnswerKeyMismatch, match="nvae: r Y"):
        answer_key.show("05_ts_nvae", {"nvae: r Y": 0.5}, KEY)


def test_a_run_within_the_key_of_another_machine_passes_and_says_so(monkeypatch, capsys):
    monkeypatch.setenv(runmode.ENV_VAR, "1")
    other = {"machine": "AMD EPYC, 2 cores", "lessons": {"05_ts_nvae": {"ts-nvae: r X": 0.90}}}
    key = {**KEY, "test on other machines": [other]}
    assert answer_key.show("05_ts_nvae", {"ts-nvae: r X": 0.905}, key) == []
    assert "measured on AMD EPYC" in capsys.readouterr().out
    with pytest.raises(answer_key.AnswerKeyMismatch, match="r X"):  # within neither key
        answer_key.show("05_ts_nvae", {"ts-nvae: r X": 0.925}, key)


def test_another_machines_figures_are_kept_beside_the_key_not_in_its_place(monkeypatch, tmp_path):
    monkeypatch.setenv(runmode.ENV_VAR, "1")
    monkeypatch.setattr(answer_key, "KEY", tmp_path / "key.json")
    answer_key.record({"05_ts_nvae": {"ts-nvae: r X": 0.95}}, {"05_ts_nvae": {"steps": 5}}, "intel")
    for value in (0.90, 0.91):  # measured twice on the same machine: the later replaces the earlier
        key = answer_key.record({"05_ts_nvae": {"ts-nvae: r X": value}}, {"05_ts_nvae": {"steps": 5}}, "amd",
                                another_machine=True)
    assert key["test"]["machine"] == "intel" and key["test"]["lessons"]["05_ts_nvae"]["ts-nvae: r X"] == 0.95
    assert key["test on other machines"] == [{"machine": "amd", "lessons": {"05_ts_nvae": {"ts-nvae: r X": 0.91}}}]
    with pytest.raises(ValueError, match="other budgets"):
        answer_key.record({}, {"05_ts_nvae": {"steps": 6}}, "amd", another_machine=True)


def test_figures_are_named_by_run_and_kind():
    evaluation = SimpleNamespace(r=[0.9, 0.8], slope=[1.0, 1.1])
    figures = answer_key.world_model_figures({"ts-nvae": (None, evaluation, {"xg_error_mm": 0.2}),
                                              "nvae": (None, evaluation, {"xg_error_mm": None})})
    assert figures == {"ts-nvae: r X": 0.9, "ts-nvae: slope X": 1.0, "ts-nvae: r Y": 0.8, "ts-nvae: slope Y": 1.1,
                       "ts-nvae: xg_error_mm": 0.2, "nvae: r X": 0.9, "nvae: slope X": 1.0, "nvae: r Y": 0.8,
                       "nvae: slope Y": 1.1}
    report = {"summary": {"successes": 3, "error_mm_mean": 0.4}}
    assert answer_key.trial_figures({"cfil": report}) == {"cfil: successes": 3.0, "cfil: error_mm_mean": 0.4}


@pytest.mark.parametrize("mode", ["test", "full"])
def test_the_committed_key_covers_every_lesson_on_the_budgets_it_was_measured_on(monkeypatch, mode):
    key = answer_key.load()
    assert mode in key, f"no {mode}-mode answer key: run `python -m tsnvae_lite lessons key` in that mode"
    monkeypatch.setenv(runmode.ENV_VAR, "1" if mode == "test" else "0")
    assert key[mode]["budgets"] == {lesson: asdict(lessons.budget(lesson)) for lesson in lessons.BUDGETS}, \
        "the budgets changed since the key was measured: run `python -m tsnvae_lite lessons key` again"
    assert set(key[mode]["lessons"]) == {"01_the_cell", "02_gelsight_sensor_model", *lessons.WORLD_MODELS}
    assert any(name.endswith(": successes") for name in key[mode]["lessons"]["06_control_vs_cfil"])
