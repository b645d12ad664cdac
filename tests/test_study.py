"""`study`: beyond the paper, on a `reproduce --fast` folder."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.conftest import run_kit
from tsnvae_lite import data, methods


@pytest.mark.xdist_group("fast_results")
def test_study_fast_reuses_table1_and_summarises_the_seeds(fast_results):
    out = fast_results
    trials_before = (out / "trials" / "ts-nvae.json").stat().st_mtime_ns
    done = run_kit("study", "--fast", "--out", str(out), "--threads", "1", "--quiet")
    assert done.returncode == 0, done.stderr[-2000:]
    efficiency = json.loads((out / "study" / "sample_efficiency.json").read_text())
    table_steps = json.loads((out / "runs" / "ts-nvae" / "metrics.json").read_text())["steps"]
    assert [row["episodes"] for row in efficiency] == [2, 4] and all(row["steps"] == table_steps for row in efficiency)
    assert efficiency[-1]["run"] == str(out / "runs" / "ts-nvae")  # all episodes, seed 0: Table I's own run
    seeds = json.loads((out / "study" / "seeds.json").read_text())
    assert set(seeds) == {"ts-nvae", *methods.CFIL_METHODS}
    for summary in seeds.values():
        assert summary["seeds"] == [0, 1] and len(summary["runs"]) == 2
        errors = [run["error_mm_mean"] for run in summary["runs"]]
        assert summary["error_mm_mean"] == pytest.approx(np.mean(errors))
        assert summary["error_mm_std"] == pytest.approx(np.std(errors))
    assert (out / "trials" / "ts-nvae.json").stat().st_mtime_ns == trials_before  # Table I's trials reused
    assert (out / "study" / "sample_efficiency.png").stat().st_size > 1000
    text = (out / "study" / "study.md").read_text()
    assert "| `cfil-template` | 0, 1 |" in text and text.startswith("# The study, beyond the paper")
    by_data_seed = json.loads((out / "study" / "data_seeds.json").read_text())
    first, second = by_data_seed["runs"]
    # Table I's data and run
    assert by_data_seed["data_seeds"] == [0, 1] and first["run"] == str(out / "runs" / "ts-nvae")
    assert second["run"] == str(out / "study" / "runs" / "ts-nvae-data-seed-1") and second["steps"] == table_steps
    new_data = data.load(out / "study" / "data" / "data-seed-1" / "train.npz")
    assert new_data.meta["config"]["seed"] == 2 and new_data.episodes == data.load(out / "data" / "train.npz").episodes
    trials = json.loads((out / "study" / "trials" / "ts-nvae-data-seed-1.json").read_text())
    assert trials["config"]["seed"] == 1  # new trials too, not Table I's
    spread = by_data_seed["spread"]
    assert spread["r"]["mean"] == pytest.approx(np.mean([first["r"], second["r"]], axis=0))
    assert spread["error_mm_mean"]["std"] == pytest.approx(np.std([first["error_mm_mean"], second["error_mm_mean"]]))
    assert "## ts-nvae over data seeds" in text


def test_study_needs_a_reproduce_folder(tmp_path):
    done = run_kit("study", "--out", str(tmp_path), "--quiet")
    assert done.returncode == 2 and "run `python -m tsnvae_lite reproduce" in done.stderr
