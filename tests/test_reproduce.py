"""`reproduce`: Table I from nothing, on the fast sizes, and its resume."""

from __future__ import annotations

import json

import pytest

from tests.conftest import run_kit
from tsnvae_lite import methods


@pytest.mark.xdist_group("fast_results")
def test_reproduce_fast_writes_table1_and_resumes(fast_results):
    out = fast_results
    table = json.loads((out / "table1.json").read_text())
    assert set(table) == set(methods.NAMES)
    for summary in table.values():
        assert {"trials", "successes", "error_mm_mean", "error_mm_std"} <= set(summary)
    assert table["ts-nvae"]["trials"] == 2 and table["nvae"]["trials"] == 1  # ReproduceConfig.fast(): 2 main, 1 other
    markdown = (out / "table1.md").read_text()
    assert all(f"`{m}`" in markdown for m in methods.NAMES) and "100% (40/40)" in markdown  # the paper's column
    for figure in ("errors.png", "latent_maps.png", "alpha_sweep.png"):
        assert (out / figure).stat().st_size > 1000
    trials_before = (out / "trials" / "ts-nvae.json").stat().st_mtime_ns
    again = run_kit("reproduce", "--fast", "--out", str(out), "--threads", "1")
    assert again.returncode == 0 and "already run" in again.stdout
    assert (out / "trials" / "ts-nvae.json").stat().st_mtime_ns == trials_before
    timing = json.loads((out / "reproduce.json").read_text())
    assert timing["runs"] == 2 and timing["seconds"] > timing["last_run_seconds"]  # the resumed run adds its time
    assert "summed over the 2 runs" in (out / "table1.md").read_text()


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
    assert json.loads((out / "pose.json").read_text())["runs"] == 2
    with pytest.raises(ValueError, match="other sizes than the defaults"):
        pose.publish(tmp_path, tmp_path / "pose_table.md")
