"""The live training plot: it leaves the training's numbers as they were, redraws as a run trains, draws a
picked-up run from its checkpoint, and does nothing outside a notebook. On tiny synthetic episodes."""

from __future__ import annotations

import pytest
import torch

from tests.conftest import QUICK, synthetic_dataset
from tsnvae_lite import models, paths, train
from tsnvae_lite.teaching import lessons
from tsnvae_lite.viz import training_plot
from tsnvae_lite.viz.training_plot import TrainingPlot

SETTINGS = {**QUICK, "steps": 30, "tactile_phase_steps": 20}
TIMING = ("train_seconds", "tactile_phase_seconds", "cpu_threads")  # wall time: the only figures a run may change


class FakeDisplay:
    """IPython's display, counted: how many figures were shown and how often they were redrawn."""

    def __init__(self):
        self.shown, self.updates = 0, 0

    def __call__(self, image, display_id: bool = False):
        assert display_id and image.data.startswith(b"\x89PNG")
        self.shown += 1
        return self

    def update(self, image) -> None:
        assert image.data.startswith(b"\x89PNG")
        self.updates += 1


def _same(a, b) -> bool:
    """Equal, tensor by tensor and value by value, through dicts and lists (an optimiser's state)."""
    if isinstance(a, torch.Tensor):
        return isinstance(b, torch.Tensor) and torch.equal(a, b)
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(map(_same, a, b))
    return a == b


def _train(out, r_every: int = 0, report=None, variant: str = "ts-nvae") -> dict:
    return train.train(models.variant(variant), train.TrainConfig(**SETTINGS), synthetic_dataset(), out,
                       synthetic_dataset(seed=1), progress=False, r_every=r_every, report=report)


def test_the_live_plot_and_its_r_leave_the_trained_weights_and_metrics_bit_for_bit(tmp_path):
    plain = _train(tmp_path / "plain")
    display = FakeDisplay()
    plot = TrainingPlot("t", every_s=0, most_drawing=1, display=display)
    watched = _train(tmp_path / "watched", r_every=10, report=plot.reporter("a"))
    assert {k: v for k, v in plain.items() if k not in TIMING} == {k: v for k, v in watched.items() if k not in TIMING}
    before, after = (torch.load(tmp_path / name / train.CHECKPOINT, weights_only=True) for name in ("plain", "watched"))
    for part in ("model", "average", "optimizer", "history"):
        assert _same(before[part], after[part]), part
    for part in ("weights", "history"):
        assert _same(before["tactile_phase"][part], after["tactile_phase"][part]), part
    assert [row[0] for row in after["r_history"]] == [10, 20, 30] and "r_history" not in before
    assert after["r_history"][-1][1:] == watched["r"]  # the last row is the trained model's r on all of validation
    assert display.shown == 1 and display.updates >= 2


def test_the_plot_redraws_as_a_run_trains_and_once_more_at_the_end(tmp_path):
    often, seldom = FakeDisplay(), FakeDisplay()
    _train(tmp_path / "often", r_every=10,
           report=TrainingPlot("t", every_s=0, most_drawing=1, display=often).reporter("a"))
    _train(tmp_path / "seldom", r_every=10, report=TrainingPlot("t", every_s=3600, display=seldom).reporter("a"))
    rows = SETTINGS["steps"] // train.LOG_EVERY + SETTINGS["tactile_phase_steps"] // train.LOG_EVERY
    assert (often.shown, often.updates) == (1, rows)  # a redraw each row, and the final one
    assert (seldom.shown, seldom.updates) == (1, 1)  # the first row, then only the final redraw


def test_one_figure_for_a_lessons_runs_live_then_from_their_checkpoints(tmp_path, monkeypatch):
    monkeypatch.setattr(paths, "LESSON_RUNS", tmp_path)
    monkeypatch.setattr(lessons, "WORLD_MODELS", {"03_newtonian_vae": (("one", "nvae", {}), ("two", "ts-nvae", {}))})
    monkeypatch.setattr(lessons, "TEST_BUDGET", lessons.Budget(SETTINGS["steps"], SETTINGS["tactile_phase_steps"]))
    monkeypatch.setattr(lessons, "threads", lambda: 1)
    data = (synthetic_dataset(), synthetic_dataset(seed=1))
    live = FakeDisplay()
    monkeypatch.setattr(training_plot, "notebook_display", lambda: live)
    lessons.train_lesson("03_newtonian_vae", data)
    assert live.shown == 1 and live.updates >= 2
    picked_up = FakeDisplay()
    monkeypatch.setattr(training_plot, "notebook_display", lambda: picked_up)
    lessons.train_lesson("03_newtonian_vae", data)  # nothing left to train: drawn from the checkpoints' histories
    assert (picked_up.shown, picked_up.updates) == (1, 1)
    stored = lessons.history("03_newtonian_vae", "two", data)
    assert len(stored.r) == 3 and len(stored.tactile) == 2 and len(stored.loss) == 3
    assert lessons.history("03_newtonian_vae", "one", data).tactile_phase_steps == 0
    with pytest.raises(KeyError, match="its runs are 'one', 'two'"):
        lessons.history("03_newtonian_vae", "three", data)


def test_a_run_trained_without_r_is_drawn_with_what_it_has_and_says_r_was_not_recorded(tmp_path):
    _train(tmp_path)  # as runs prepared before r was kept
    display = FakeDisplay()
    plot = TrainingPlot("t", display=display)
    _train(tmp_path, r_every=10, report=plot.reporter("old"))  # picked up: it keeps no r rows half-way
    history = train.read_history(tmp_path)
    assert history.r is None and display.shown == 1 and len(history.loss) == 3
    titles = [ax.get_title() for ax in training_plot.figure("old", history).axes]
    assert any("r not recorded" in title for title in titles), titles
    with pytest.raises(ValueError, match="recorded no r.*train it again"):
        training_plot.first_r_above(history)


def test_outside_a_notebook_the_plot_does_nothing(tmp_path):
    assert training_plot.notebook_display() is None  # pytest: no Jupyter kernel
    plot = TrainingPlot("t", every_s=0)
    _train(tmp_path, r_every=10, report=plot.reporter("a"))
    assert plot.histories == {}  # nothing drawn, nothing kept


def test_the_history_readers_answer_the_lessons_questions():
    history = train.History("ts-nvae", 40, 0, ["step", "loss", "nll", "kl"],
                            [[10, 9.0, 8.0, 1.0], [20, 5.0, 6.0, 2.0], [30, 3.0, 2.0, 0.5], [40, 2.0, 1.5, 1.2]],
                            [[10, 0.2, -0.5], [20, 0.95, -0.93], [30, 0.97, 0.1]], ["step", "loss"], [])
    assert training_plot.first_r_above(history, 0.9) == [20, 20]  # |r|: a flipped axis counts
    assert training_plot.first_r_above(history, 0.96) == [30, None]
    assert training_plot.half_fall_steps(history) == {"loss": 20, "nll": 30, "kl": None}  # kl dipped, then rose
    with pytest.raises(ValueError, match="every_s=-1, most_drawing=0.03: give 0 or more"):
        TrainingPlot("t", every_s=-1)
