"""The lessons' runs: each lesson trains what WORLD_MODELS lists, and `lessons prepare` trains them all once."""

from __future__ import annotations

from tsnvae_lite import models
from tsnvae_lite.teaching import lessons


def test_prepare_trains_every_lesson_run_and_the_cfil_baselines_on_the_lesson_budget(monkeypatch):
    trained, cfil = [], []
    monkeypatch.setattr(lessons, "datasets", lambda: ("train", "val"))
    monkeypatch.setattr(lessons, "run", lambda config, data, steps, minutes, progress: trained.append(
        (config, steps, minutes, data)))
    monkeypatch.setattr(lessons, "train_cfil", lambda data, progress: cfil.append(data) or {"cfil": None})
    prepared = lessons.prepare(progress=False)
    expected = [models.variant(v, **settings) for runs in lessons.WORLD_MODELS.values() for _, v, settings in runs]
    assert [config for config, *_ in trained] == expected
    assert {(steps, minutes) for _, steps, minutes, _ in trained} == {lessons.budget()}
    assert {data for *_, data in trained} == {("train", "val")} and cfil == [("train", "val")]
    assert len(prepared) == len(expected) + 1


def test_lesson_04_sweeps_sigma_x_from_newtonian_vae_to_the_paper():
    sweep = [settings["sigma_x"] for _, _, settings in lessons.WORLD_MODELS["04_sigma_x_failure"]]
    assert sweep == list(lessons.SIGMA_SWEEP) and max(sweep) == 1.0 and min(sweep) == models.variant("ts-nvae").sigma_x
