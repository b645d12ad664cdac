"""`reproduce`: Table I from nothing, on the fast sizes, and its resume."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import pytest

from tests.conftest import run_kit
from tsnvae_lite import methods
from tsnvae_lite.paths import ROOT


@pytest.mark.xdist_group("fast_results")
def test_reproduce_fast_writes_table1(fast_results):
    out = fast_results
    table = json.loads((out / "table1.json").read_text())
    assert set(table) == set(methods.NAMES)
    for summary in table.values():
        assert {"trials", "successes", "error_mm_mean", "error_mm_std"} <= set(summary)
    assert table["ts-nvae"]["trials"] == 2 and table["nvae"]["trials"] == 1  # ReproduceConfig.fast(): 2 main, 1 other
    markdown = (out / "table1.md").read_text()
    assert all(f"`{m}`" in markdown for m in methods.NAMES) and "100% (40/40)" in markdown  # the paper's column
    timing = json.loads((out / "reproduce.json").read_text())
    assert f"The whole pipeline took {timing['seconds'] / 60:.1f} min." in markdown and timing["earlier_seconds"] == []
    for figure in ("errors.png", "latent_maps.png", "alpha_sweep.png"):
        assert (out / figure).stat().st_size > 1000


@pytest.mark.xdist_group("fast_results")
def test_two_reproduces_into_one_folder_take_turns_and_each_reports_its_own_wall_time(fast_results):
    out = fast_results
    trials_before = (out / "trials" / "ts-nvae.json").stat().st_mtime_ns
    before = json.loads((out / "reproduce.json").read_text())
    command = [sys.executable, "-m", "tsnvae_lite", "reproduce", "--fast", "--out", str(out), "--threads", "1"]
    started = time.monotonic()
    both = [subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT, text=True)
            for _ in range(2)]
    said = [process.communicate(timeout=240)[0] for process in both]
    wall = time.monotonic() - started
    assert [process.returncode for process in both] == [0, 0], said
    waited = [i for i, text in enumerate(said) if "waiting for it to finish" in text]
    assert len(waited) == 1, said  # one held the folder, the other waited its turn
    holder = both[1 - waited[0]]
    assert f"{out}: process {holder.pid} (python -m tsnvae_lite reproduce " in said[waited[0]]
    assert all("already run" in text for text in said)  # each resumed a finished folder: no trial ran again
    assert (out / "trials" / "ts-nvae.json").stat().st_mtime_ns == trials_before
    record = json.loads((out / "reproduce.json").read_text())
    assert record["earlier_seconds"][:-1] == before["earlier_seconds"] + [before["seconds"]]
    # Each run's time is its own wall time: the two runs never overlap and no wait is in them, so together they fit
    # in the time both processes took (a sum over the runs, or a wait counted, would not).
    assert record["earlier_seconds"][-1] + record["seconds"] <= wall + 0.1
    table = (out / "table1.md").read_text()
    assert f"This run of the pipeline took {record['seconds'] / 60:.1f} min, its own wall time;" in table
    assert f"it resumed what {len(record['earlier_seconds'])} earlier runs into this folder had made" in table


@pytest.mark.xdist_group("fast_results")
def test_only_a_full_size_table_becomes_the_reference_and_the_readme_copy_is_spliced(fast_results, tmp_path):
    from tsnvae_lite.experiments import reproduce

    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{reproduce.BEGIN_TABLE}\nold\n{reproduce.END_TABLE}\nrest\n")
    with pytest.raises(ValueError, match="other sizes than the defaults"):
        reproduce.publish(fast_results, tmp_path / "table1.md", readme)
    reproduce.splice_readme(readme, "| Method | new |")
    assert readme.read_text() == f"intro\n{reproduce.BEGIN_TABLE}\n| Method | new |\n{reproduce.END_TABLE}\nrest\n"
    done = run_kit("reference", str(tmp_path / "nothing"))
    assert done.returncode == 2 and "reproduce.json" in done.stderr and "Traceback" not in done.stderr


def test_reproduce_pose_fast_writes_the_full_pose_table_and_resumes(tmp_path):
    from tsnvae_lite.experiments import pose

    first = run_kit("reproduce", "--pose", "--fast", "--out", str(tmp_path), "--threads", "1", "--quiet")
    assert first.returncode == 0, first.stderr
    out = tmp_path / "pose"
    table = json.loads((out / "pose_table.json").read_text())
    assert list(table) == list(pose.POSE_METHODS)
    for summary in table.values():  # every method ran in the full-pose cell: the yaw is measured
        assert summary["trials"] == 2 and {"yaw_error_deg_mean", "yaw_error_deg_std"} <= set(summary)
    assert all(f"| `{m}` |" in (out / "pose_table.md").read_text() for m in pose.POSE_METHODS)
    assert not (tmp_path / "table1.md").exists()  # the full pose only: Table I is not run
    again = run_kit("reproduce", "--pose", "--fast", "--out", str(tmp_path), "--threads", "1")
    assert again.returncode == 0 and "already run" in again.stdout
    assert len(json.loads((out / "pose.json").read_text())["earlier_seconds"]) == 1
    assert "This run of the pipeline took" in (out / "pose_table.md").read_text()
    with pytest.raises(ValueError, match="other sizes than the defaults"):
        pose.publish(tmp_path, tmp_path / "pose_table.md")
