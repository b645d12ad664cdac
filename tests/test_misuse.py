"""The kit used as a careless or hostile user would: through the command line, one case a test.

Each bad case must end with exit status 2 (130 for Ctrl-C), print no traceback, name the
problem in its message, and leave every input file as it was (hashed before and after).
"""

from __future__ import annotations

import hashlib
import os
import re
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch

from tests.conftest import QUICK, run_kit, synthetic_dataset
from tsnvae_lite import data, files, models, train
from tsnvae_lite.paths import ROOT

pytestmark = pytest.mark.xdist_group("misuse")


def digest(path: Path) -> str:
    """A hash of a file, or of every file under a folder (names and bytes)."""
    h = hashlib.sha256()
    for p in sorted(path.rglob("*")) if path.is_dir() else [path]:
        if p.is_file():
            h.update(str(p.relative_to(path) if path.is_dir() else p.name).encode() + p.read_bytes())
    return h.hexdigest()


def refused(*args: str, names: tuple[str, ...], keep: tuple[Path, ...] = (), status: int = 2) -> str:
    """Run the kit with ``args``; assert a clean refusal naming every word of ``names``; return stderr."""
    before = {p: digest(p) for p in keep}
    done = run_kit(*args)
    said = done.stdout + done.stderr
    assert done.returncode == status, said
    assert "Traceback" not in said, said
    for word in names:
        assert word in done.stderr, (word, said)
    assert {p: digest(p) for p in keep} == before, said
    return done.stderr


@pytest.fixture(scope="module")
def kit(tmp_path_factory) -> dict[str, Path]:
    """A data file, a 128 px one, and finished ts-nvae and nvae runs, each measured with --val."""
    folder = tmp_path_factory.mktemp("misuse")
    dataset = synthetic_dataset(episodes=3, steps=4, tactile="rgb")
    paths = {"data": data.save(dataset, folder / "d.npz")}
    big = data.Dataset(**{**dataset.arrays(), "camera": dataset.camera.repeat(2, axis=2).repeat(2, axis=3)},
                       meta=dataset.meta)
    paths["data128"] = data.save(big, folder / "d128.npz")
    for variant in ("ts-nvae", "nvae"):
        paths[variant] = folder / variant
        train.train(models.variant(variant), train.TrainConfig(steps=2, **QUICK), dataset, paths[variant], dataset,
                    progress=False)
    return paths


def test_an_output_that_is_an_input_is_refused(kit, tmp_path):
    refused("view", "--data", str(kit["data"]), "--html", str(kit["data"]), names=("also an input",),
            keep=(kit["data"],))
    link = tmp_path / "link.html"
    link.symlink_to(kit["data"])
    refused("view", "--data", str(kit["data"]), "--html", str(link), names=("also an input",), keep=(kit["data"],))
    hard = tmp_path / "hard.npz"
    os.link(kit["data"], hard)
    refused("view", "--data", str(hard), "--html", str(kit["data"]), names=("also an input",), keep=(kit["data"],))
    checkpoint = kit["ts-nvae"] / "checkpoint.pt"
    refused("evaluate", "--method", "ts-nvae", "--checkpoint", str(kit["ts-nvae"]), "--trials", "1",
            "--json", str(checkpoint), names=("also an input", str(checkpoint)), keep=(kit["ts-nvae"],))


def test_a_run_of_another_method_is_not_overwritten(kit):
    run = kit["ts-nvae"]
    refused("train", "--variant", "cfil", "--data", str(kit["data"]), "--out", str(run),
            names=("holds a ts-nvae run", "another --out"), keep=(run,))
    refused("train", "--variant", "nvae", "--data", str(kit["data"]), "--out", str(run),
            names=("holds a ts-nvae run",), keep=(run,))


def test_an_existing_data_file_needs_force_and_another_kind_is_never_replaced(kit, tmp_path):
    target = tmp_path / "train.npz"
    target.write_bytes(kit["data"].read_bytes())
    small = ("--episodes", "1", "--steps", "2", "--quiet")
    refused("collect", *small, "--out", str(target), names=("--force",), keep=(target,))
    done = run_kit("collect", *small, "--out", str(target), "--force")
    assert done.returncode == 0, done.stderr
    assert data.load(target).episodes == 1
    notes = tmp_path / "notes.txt"
    notes.write_text("my notes\n")
    refused("collect", *small, "--out", str(notes), "--force", names=("not a npz file",), keep=(notes,))
    page = tmp_path / "page.html"
    page.write_text("my notes\n")
    refused("view", "--html", str(page), names=("not a html file",), keep=(page,))


@pytest.mark.parametrize("key, value, word", [("action", np.nan, "nan"), ("action", 1e30, "beyond"),
                                              ("eval_position", np.inf, "inf"), ("eval_grasp", 0.05, "beyond")])
def test_data_with_values_that_are_not_physical_is_refused(kit, tmp_path, key, value, word):
    dataset = data.load(kit["data"])
    arrays = dataset.arrays()
    arrays[key] = arrays[key].copy()
    arrays[key].flat[1] = value
    bad = data.save(data.Dataset(**arrays, meta=dataset.meta), tmp_path / "bad.npz")
    refused("train", "--data", str(bad), "--out", str(tmp_path / "run"), "--steps", "2", names=(str(bad), key, word),
            keep=(bad,))
    assert not (tmp_path / "run" / "metrics.json").exists()


def test_metrics_are_strict_json_or_not_written(tmp_path):
    with pytest.raises(ValueError, match="r.0: nan"):
        files.write_json(tmp_path / "metrics.json", {"r": [float("nan"), 1.0]})
    assert not (tmp_path / "metrics.json").exists()


@pytest.mark.parametrize("args, names", [
    (("insertion-curve", "--offsets", "65,70,100"), ("65, 70, 100 mm", "0 to 60 mm")),
    (("insertion-curve", "--offsets", "0.5,nan"), ("nan mm",)),
    (("insertion-curve", "--offsets", "inf"), ("inf mm",)),
    (("train", "--minutes", "nan"), ("--minutes", "nan min", "0 to 10080 min")),
    (("train", "--threads", "1000"), ("--threads", "1000")),
    (("train", "--steps", "0"), ("--steps", "from 1")),
    (("train", "--device", "garbage"), ("device='garbage'", "cpu")),
    (("train", "--device", "meta"), ("device='meta'",)),
    (("collect", "--seed", "-1"), ("--seed", "-1", "from 0 to 4294967295")),
    (("collect", "--seed", "100000000000000000000"), ("--seed", "from 0 to 4294967295")),
    (("collect", "--seed", "1e20"), ("--seed", "not a whole number")),
    (("collect", "--period", "100"), ("--period", "100 s", "2.5 s")),
    (("collect", "--period", "inf"), ("--period", "inf s")),
    (("collect", "--episodes", "1000000000000"), ("--episodes", "100000")),
    (("collect", "--episodes", "90000", "--resolution", "224"), ("episodes=90000", "GB", "at most")),
    (("evaluate", "--method", "ts-nvae", "--checkpoint", "x", "--start-range", "-1"),
     ("--start-range", "-1 mm", "20 mm")),
    (("evaluate", "--method", "ts-nvae", "--checkpoint", "x", "--alpha", "0"), ("--alpha", "0 1/s")),
    (("lab", "--port", "80"), ("--port", "1024")),
])
def test_numbers_outside_their_range_are_refused_in_the_unit_typed(args, names):
    refused(*args, names=names)


def test_resuming_without_validation_marks_the_metrics_stale(kit, tmp_path):
    run = tmp_path / "run"
    common = ("--data", str(kit["data"]), "--out", str(run), "--batch", "2", "--tactile-phase-steps", "0", "--quiet")
    assert run_kit("train", *common, "--steps", "2", "--val", str(kit["data"])).returncode == 0
    assert "r" in files.read_json(run / "metrics.json", "")
    done = run_kit("train", *common, "--steps", "4")
    assert done.returncode == 0, done.stderr
    metrics = files.read_json(run / "metrics.json", "")
    assert "step 4" in metrics["stale"] and metrics["measured_before"]["steps"] == 2 and "r" not in metrics


@pytest.mark.parametrize("damage", ["truncated", "random"])
def test_a_damaged_checkpoint_is_named_not_a_traceback(kit, tmp_path, damage):
    run = tmp_path / "run"
    run.mkdir()
    whole = (kit["ts-nvae"] / "checkpoint.pt").read_bytes()
    bad = run / "checkpoint.pt"
    bad.write_bytes(whole[: len(whole) // 2] if damage == "truncated" else np.random.default_rng(0).bytes(4096))
    refused("evaluate", "--method", "ts-nvae", "--checkpoint", str(run), "--trials", "1", names=(str(bad), "damaged"),
            keep=(run,))
    refused("train", "--data", str(kit["data"]), "--out", str(run), names=(str(bad),), keep=(run,))


def test_damage_inside_a_compressed_data_file_is_one_clear_error(kit, tmp_path):
    with zipfile.ZipFile(kit["data"]) as archive:
        start = archive.getinfo("camera.npy").header_offset + 60  # inside camera.npy's compressed bytes
    rng = np.random.default_rng(0)
    whole = bytearray(kit["data"].read_bytes())
    for trial in range(6):
        damaged = bytearray(whole)
        at = start + int(rng.integers(0, 200))
        damaged[at:at + 50] = rng.bytes(50)
        bad = tmp_path / f"bad-{trial}.npz"
        bad.write_bytes(bytes(damaged))
        with pytest.raises(data.DatasetError, match="bad-"):
            data.load(bad)
    refused("view", "--data", str(bad), "--html", str(tmp_path / "v.html"), names=(str(bad), "corrupt"), keep=(bad,))


def test_random_bytes_are_not_a_data_file_and_no_pickle_is_suggested(tmp_path):
    bad = tmp_path / "random.npz"
    bad.write_bytes(np.random.default_rng(1).bytes(1000))
    said = refused("view", "--data", str(bad), "--html", str(tmp_path / "v.html"), names=(str(bad),), keep=(bad,))
    assert "allow_pickle" not in said


@pytest.mark.parametrize("where", ["/proc/x.npz", "a folder", "under a file", ""])
def test_an_output_that_cannot_be_written_is_refused_before_the_work(tmp_path, where):
    (tmp_path / "file").write_text("x")
    out = {"a folder": str(tmp_path), "under a file": str(tmp_path / "file" / "x.npz")}.get(where, where)
    said = refused("collect", "--episodes", "50", "--out", out, names=(out,) if out else ("empty",))
    assert "collect:" not in said  # no progress bar: it stopped before collecting


def test_training_and_trials_refuse_unwritable_outputs_before_the_work(kit, tmp_path):
    (tmp_path / "file").write_text("x")
    under = str(tmp_path / "file" / "run")
    said = refused("train", "--data", str(kit["data"]), "--out", under, names=(under, "is a file"))
    assert "train ts-nvae" not in said  # no progress bar: no step was taken
    refused("train", "--data", str(kit["data"]), "--out", "/proc/run", names=("/proc",))
    refused("evaluate", "--method", "ts-nvae", "--checkpoint", str(kit["ts-nvae"]), "--json", "/proc/trials.json",
            names=("/proc/trials.json",), keep=(kit["ts-nvae"],))


@pytest.mark.parametrize("command", [("release", "--out"), ("course", "--out"), ("reproduce", "--fast", "--out"),
                                     ("grade", str(ROOT / "notebooks"), "--csv")])
def test_the_lecturers_commands_refuse_an_output_under_a_file(tmp_path, command):
    (tmp_path / "file").write_text("x")
    under = str(tmp_path / "file" / "out")
    refused(*command, under, names=(under, "is a file"))


def test_validation_and_goal_data_of_another_resolution_are_refused(kit, tmp_path):
    refused("train", "--data", str(kit["data"]), "--val", str(kit["data128"]), "--out", str(tmp_path / "run"),
            names=("--resolution",), keep=(kit["data"], kit["data128"]))
    refused("evaluate", "--method", "nvae", "--checkpoint", str(kit["nvae"]), "--goal-data", str(kit["data128"]),
            "--trials", "1", names=(str(kit["data128"]), "128 px"), keep=(kit["nvae"], kit["data128"]))


def test_study_on_a_damaged_reproduce_record_names_the_file(tmp_path):
    (tmp_path / "reproduce.json").write_text("{not json")
    refused("study", "--out", str(tmp_path), names=(str(tmp_path / "reproduce.json"),), keep=(tmp_path,))


def test_stale_temporary_files_of_a_killed_run_are_removed(kit, tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    dead = [run / ".checkpoint.pt.999999999.abc.tmp", run / ".checkpoint.pt.old.tmp"]
    live = run / f".checkpoint.pt.{os.getpid()}.abc.tmp"  # this process is alive: its file stays
    for p in dead + [live]:
        p.write_bytes(b"half a checkpoint")
    done = run_kit("train", "--data", str(kit["data"]), "--out", str(run), "--steps", "1", "--batch", "2",
                   "--tactile-phase-steps", "0", "--quiet")
    assert done.returncode == 0, done.stderr
    assert not any(p.exists() for p in dead) and live.exists()


def test_ctrl_c_saves_a_checkpoint_and_the_same_command_resumes(kit, tmp_path):
    run, log = tmp_path / "run", tmp_path / "stderr.txt"
    command = [sys.executable, "-m", "tsnvae_lite", "train", "--data", str(kit["data"]), "--out", str(run),
               "--steps", "120", "--batch", "2", "--tactile-phase-steps", "0", "--threads", "1"]
    with log.open("w") as stderr:
        process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=stderr, cwd=ROOT, text=True)
        deadline = time.monotonic() + 240
        while max(map(int, re.findall(r"\| *(\d+)/120", log.read_text())), default=0) < 5:
            assert process.poll() is None and time.monotonic() < deadline, log.read_text()
            time.sleep(0.2)
        process.send_signal(signal.SIGINT)
        process.wait(timeout=120)
    said = log.read_text()
    assert process.returncode == 130, said
    assert "Traceback" not in said and "interrupted" in said and "resume" in said
    step = torch.load(run / "checkpoint.pt", weights_only=True)["step"]
    assert 5 <= step < 120, said
    done = subprocess.run(command, capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert done.returncode == 0, done.stderr
    assert f"{step}/120" in done.stderr  # the progress bar starts where the interrupted run stopped
    assert torch.load(run / "checkpoint.pt", weights_only=True)["step"] == 120
