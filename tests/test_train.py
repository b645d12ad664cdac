"""Training: checkpoints, resume, metrics.json, the `train` command. On tiny synthetic episodes, so it is fast."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from tests.conftest import QUICK, run_kit, synthetic_dataset
from tsnvae_lite import cli, data, models, train


def _params(model: torch.nn.Module) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in model.state_dict().items()}


def test_checkpoint_round_trip_loads_without_pickle(tmp_path):
    dataset = synthetic_dataset()
    train.train(models.variant("ts-nvae"), train.TrainConfig(steps=3, **QUICK), dataset, tmp_path, progress=False)
    state = torch.load(tmp_path / train.CHECKPOINT, weights_only=True)
    assert state["step"] == 3 and state["model_config"]["variant"] == "ts-nvae"
    model = train.load_model(tmp_path, device="cpu")
    assert not model.training and state["average_updates"] == 3
    branch = {f"tactile_branch.{k}": v for k, v in state["tactile_phase"]["weights"].items()}
    for key, value in model.state_dict().items():  # the trained model: the weight average, the tactile phase's branch
        assert torch.equal(value, branch.get(key, state["average"][key])), key
    assert model.encode(dataset.camera).shape == (3, 6, 2)
    assert model.predict_insertion(dataset.tactile).shape == (3, 2)
    assert not list(tmp_path.glob("*.tmp")), "a temporary file was left behind"


def test_a_checkpoint_with_settings_this_kit_does_not_know_fails_clearly(tmp_path):
    train.train(models.variant("ts-nvae"), train.TrainConfig(steps=2, **QUICK), synthetic_dataset(), tmp_path,
                progress=False)
    path = tmp_path / train.CHECKPOINT
    state = torch.load(path, weights_only=True)
    state["model_config"]["resnet_depth"] = 18  # written by some other version
    torch.save(state, path)
    with pytest.raises(ValueError, match=r"unknown ModelConfig settings \['resnet_depth'\].*another version"):
        train.load_model(tmp_path, device="cpu")


def test_resumed_training_equals_one_uninterrupted_run(tmp_path):
    dataset = synthetic_dataset()
    config = train.TrainConfig(steps=6, **QUICK)
    train.train(models.variant("nvae-tactile"), config, dataset, tmp_path / "whole", progress=False)
    train.train(models.variant("nvae-tactile"), config, dataset, tmp_path / "parts", progress=False,
                max_steps_this_run=3)
    assert torch.load(tmp_path / "parts" / train.CHECKPOINT, weights_only=True)["step"] == 3
    train.train(models.variant("nvae-tactile"), config, dataset, tmp_path / "parts", progress=False)  # resumes
    whole = torch.load(tmp_path / "whole" / train.CHECKPOINT, weights_only=True)
    parts = torch.load(tmp_path / "parts" / train.CHECKPOINT, weights_only=True)
    assert parts["step"] == whole["step"] == 6
    for weights in ("model", "average"):
        for key, value in whole[weights].items():
            assert torch.equal(value, parts[weights][key]), (weights, key)
    for key, value in whole["tactile_phase"]["weights"].items():
        assert torch.equal(value, parts["tactile_phase"]["weights"][key]), key
    assert [row[:2] for row in whole["history"]] == [row[:2] for row in parts["history"]]


def _branch_disagreement_mm(model, dataset) -> float:
    """RMS of E[p(x_g|z)] against the camera's reading E[q(x_g|I_g)] of the episodes' goal images (mm)."""
    reading = model.encode(dataset.camera[:, 0])
    return float(np.sqrt(np.mean((model.predict_insertion(dataset.tactile) - reading) ** 2)) * 1e3)


def test_the_tactile_phase_trains_the_branch_alone_after_the_joint_steps(tmp_path):
    dataset = synthetic_dataset(episodes=6)
    joint_only = train.TrainConfig(steps=4, **{**QUICK, "tactile_phase_steps": 0})
    train.train(models.variant("ts-nvae"), joint_only, dataset, tmp_path / "joint", progress=False)
    with_phase = train.TrainConfig(steps=4, **{**QUICK, "tactile_phase_steps": 300})
    train.train(models.variant("ts-nvae"), with_phase, dataset, tmp_path / "phase", progress=False,
                max_steps_this_run=2)  # interrupted: no phase before the joint steps are done
    assert "tactile_phase" not in torch.load(tmp_path / "phase" / train.CHECKPOINT, weights_only=True)
    result = train.train(models.variant("ts-nvae"), with_phase, dataset, tmp_path / "phase", progress=False)
    assert result["steps"] == 4 and result["tactile_phase_steps"] == 300 and result["tactile_phase_seconds"] > 0
    assert torch.load(tmp_path / "joint" / train.CHECKPOINT, weights_only=True).get("tactile_phase") is None
    before, after = (train.load_model(tmp_path / "joint", device="cpu"),
                     train.load_model(tmp_path / "phase", device="cpu"))
    for key, value in before.state_dict().items():
        if not key.startswith("tactile_branch."):
            assert torch.equal(value, after.state_dict()[key]), key  # the camera is the joint steps' one
    assert not torch.equal(before.tactile_branch.insertion.skip.weight, after.tactile_branch.insertion.skip.weight)
    assert _branch_disagreement_mm(after, dataset) < 0.5 * _branch_disagreement_mm(before, dataset)
    state = torch.load(tmp_path / "phase" / train.CHECKPOINT, weights_only=True)
    train.train(models.variant("ts-nvae"), train.TrainConfig(steps=6, **{**QUICK, "tactile_phase_steps": 300}),
                dataset, tmp_path / "phase", progress=False)  # more joint steps: a new camera, so a new phase
    again = torch.load(tmp_path / "phase" / train.CHECKPOINT, weights_only=True)
    assert again["tactile_phase"]["at_step"] == 6 and state["tactile_phase"]["at_step"] == 4
    with pytest.raises(ValueError, match="tactile_phase_steps=-1"):
        train.TrainConfig(tactile_phase_steps=-1)


def test_the_tactile_phase_decay_shrinks_the_branch_and_a_new_decay_runs_the_phase_again(tmp_path):
    dataset = synthetic_dataset(episodes=6)
    plain = train.TrainConfig(steps=4, **{**QUICK, "tactile_phase_steps": 200, "tactile_weight_decay": 0.0})
    decayed = train.TrainConfig(steps=4, **{**QUICK, "tactile_phase_steps": 200})  # the kit's decay, 1
    train.train(models.variant("ts-nvae"), plain, dataset, tmp_path, progress=False)
    before = torch.load(tmp_path / train.CHECKPOINT, weights_only=True)["tactile_phase"]
    train.train(models.variant("ts-nvae"), decayed, dataset, tmp_path, progress=False)  # same camera, other decay
    after = torch.load(tmp_path / train.CHECKPOINT, weights_only=True)["tactile_phase"]
    assert (before["weight_decay"], after["weight_decay"]) == (0.0, 1.0)
    norm = {name: sum(float(w.norm() ** 2) for k, w in phase["weights"].items() if k.endswith("weight"))
            for name, phase in (("plain", before), ("decayed", after))}
    assert norm["decayed"] < 0.9 * norm["plain"]
    with pytest.raises(ValueError, match="tactile_weight_decay=-0.1"):
        train.TrainConfig(tactile_weight_decay=-0.1)


def test_weight_average_follows_early_steps_closely_and_averages_later_ones():
    net = torch.nn.Linear(1, 1, bias=False)
    with torch.no_grad():
        net.weight.fill_(0.0)
    average = train.WeightAverage(net, decay=0.5)
    with torch.no_grad():
        net.weight.fill_(1.0)
    average.update(net)  # step 1 keeps min(0.5, 2/11) of the average
    assert average.weights["weight"].item() == pytest.approx(9 / 11)
    assert net.weight.item() == 1.0, "averaging must not touch the model's own weights"
    late = train.WeightAverage(net, decay=0.9, updates=1000)  # later, the decay caps what a step keeps
    with torch.no_grad():
        net.weight.fill_(2.0)
    late.update(net)
    assert late.weights["weight"].item() == pytest.approx(0.9 * 1.0 + 0.1 * 2.0)
    none = train.WeightAverage(net, decay=0.0)
    with torch.no_grad():
        net.weight.fill_(3.0)
    none.update(net)
    assert none.weights["weight"].item() == 3.0
    with pytest.raises(ValueError, match="average_decay=1"):
        train.TrainConfig(average_decay=1.0)


def test_resume_refuses_other_settings(tmp_path):
    dataset = synthetic_dataset()
    train.train(models.variant("ts-nvae"), train.TrainConfig(steps=1, **QUICK), dataset, tmp_path, progress=False)
    with pytest.raises(ValueError, match="holds a ts-nvae run"):
        train.train(models.variant("ts-nvae-noaddkl"), train.TrainConfig(steps=2, **QUICK), dataset, tmp_path,
                    progress=False)
    with pytest.raises(ValueError, match="other model settings"):
        train.train(models.variant("ts-nvae", linear_skip=False), train.TrainConfig(steps=2, **QUICK), dataset,
                    tmp_path, progress=False)
    with pytest.raises(ValueError, match="average decay 0.995"):
        train.train(models.variant("ts-nvae"), train.TrainConfig(steps=2, average_decay=0.9, **QUICK), dataset,
                    tmp_path, progress=False)


def test_resume_takes_a_checkpoint_that_predates_a_setting(tmp_path):
    """A model setting added since a checkpoint was written had its default then: the run resumes."""
    dataset = synthetic_dataset()
    train.train(models.variant("ts-nvae"), train.TrainConfig(steps=1, **QUICK), dataset, tmp_path, progress=False)
    state = torch.load(tmp_path / train.CHECKPOINT, weights_only=True)
    del state["model_config"]["keypoints"], state["model_config"]["rigid_insertion"]
    torch.save(state, tmp_path / train.CHECKPOINT)
    result = train.train(models.variant("ts-nvae"), train.TrainConfig(steps=2, **QUICK), dataset, tmp_path,
                         progress=False)
    assert result["steps"] == 2


def test_metrics_json_has_the_documented_keys(tmp_path):
    dataset = synthetic_dataset()
    result = train.train(models.variant("ts-nvae"), train.TrainConfig(steps=2, **QUICK), dataset, tmp_path,
                         validation=synthetic_dataset(4, 5, seed=1), progress=False)
    written = json.loads((tmp_path / train.METRICS).read_text())
    assert written == json.loads(json.dumps(result))
    for key in ("r", "slope", "xg_error_mm", "train_seconds", "steps"):
        assert key in written, key
    assert len(written["r"]) == len(written["slope"]) == 2 and written["steps"] == 2
    assert written["xg_error_mm"] >= 0 and written["episodes"] == 4


def test_no_insertion_error_without_a_tactile_branch(tmp_path):
    result = train.train(models.variant("nvae"), train.TrainConfig(steps=1, **QUICK), synthetic_dataset(tactile=None),
                         tmp_path, validation=synthetic_dataset(seed=1), progress=False)
    assert result["xg_error_mm"] is None and len(result["r"]) == 2


def test_train_command_trains_resumes_and_measures(tmp_path, capsys):
    data.save(synthetic_dataset(), tmp_path / "train.npz")
    data.save(synthetic_dataset(4, 5, seed=1), tmp_path / "val.npz")
    args = ["train", "--variant", "ts-nvae", "--data", str(tmp_path / "train.npz"), "--val", str(tmp_path / "val.npz"),
            "--out", str(tmp_path / "run"), "--batch", "2", "--threads", "1", "--device", "cpu", "--quiet",
            "--tactile-phase-steps", "2"]
    assert cli.main(args + ["--steps", "2"]) == 0
    assert cli.main(args + ["--steps", "3"]) == 0  # resumes at step 2
    assert json.loads((tmp_path / "run" / train.METRICS).read_text())["steps"] == 3
    assert "insertion error" in capsys.readouterr().out


def test_a_second_training_into_a_run_folder_in_use_is_refused_and_the_first_run_stands(tmp_path):
    import re
    import signal
    import subprocess
    import sys
    import time

    from tsnvae_lite.paths import ROOT

    data.save(synthetic_dataset(), tmp_path / "train.npz")
    run, log = tmp_path / "run", tmp_path / "first.txt"
    args = [sys.executable, "-m", "tsnvae_lite", "train", "--data", str(tmp_path / "train.npz"), "--out", str(run),
            "--batch", "2", "--threads", "1", "--device", "cpu", "--tactile-phase-steps", "0"]
    with log.open("w") as stderr:
        first = subprocess.Popen(args + ["--seed", "1", "--steps", "100000"], stdout=subprocess.PIPE, stderr=stderr,
                                 cwd=ROOT, text=True)
        deadline = time.monotonic() + 120
        while max(map(int, re.findall(r"\| *(\d+)/100000", log.read_text())), default=0) < 1:  # it trains
            assert first.poll() is None and time.monotonic() < deadline, log.read_text()
            time.sleep(0.1)
        second = run_kit(*args[3:], "--seed", "2", "--steps", "3", "--quiet")
        first.send_signal(signal.SIGINT)  # the first stops after a step and saves it
        first.wait(timeout=120)
    assert second.returncode == 2 and "Traceback" not in second.stderr, second.stderr
    said = second.stderr.strip()
    assert said.startswith(f"error: {run}: process {first.pid} (python -m tsnvae_lite train ")  # the folder, the holder
    assert said.endswith("wait for it to finish, or pass another --out.") and "\n" not in said
    assert first.returncode == 130, log.read_text()
    state = train.read_checkpoint(run)  # one run, whole: the first's
    assert state["train_config"]["seed"] == 1 and state["step"] >= 1
    assert sorted(p.name for p in run.iterdir()) == ["checkpoint.pt"]


def test_each_variant_trains_with_its_own_tactile_decay_unless_told(tmp_path, monkeypatch):
    from tsnvae_lite.experiments import common

    data.save(synthetic_dataset(), tmp_path / "train.npz")
    decays = {}

    def recorded(model_config, train_config, *args, **kwargs):
        decays.setdefault(model_config.variant, []).append(train_config.tactile_weight_decay)
        return {"steps": 1, "train_seconds": 0.0, "device": "cpu"}

    monkeypatch.setattr(train, "train", recorded)
    for variant, told in (("ts-nvae", []), ("ts-nvae-pose", []), ("ts-nvae-pose", ["--tactile-weight-decay", "0.5"])):
        assert cli.main(["train", "--variant", variant, "--data", str(tmp_path / "train.npz"), "--quiet",
                         "--out", str(tmp_path / f"{variant}-{len(told)}")] + told) == 0
    for method in ("ts-nvae", "ts-nvae-pose"):  # Table I's and the full-pose table's pipeline
        common.train_method(method, tmp_path / method, synthetic_dataset(), None, 0, 1, 1, 1, 1, 1, False)
    assert decays == {"ts-nvae": [1.0, 1.0], "ts-nvae-pose": [0.0, 0.5, 0.0]}


def test_train_command_reports_bad_data_clearly(tmp_path, capsys):
    data.save(synthetic_dataset(tactile="depth"), tmp_path / "train.npz")
    assert cli.main(["train", "--data", str(tmp_path / "missing.npz"), "--out", str(tmp_path / "run")]) == 2
    assert "collect" in capsys.readouterr().err


def test_train_command_says_a_refusal_of_the_system_in_one_line(tmp_path, capsys, monkeypatch):
    import errno
    import os

    def failing(path):
        raise OSError(errno.EIO, os.strerror(errno.EIO), str(path))

    monkeypatch.setattr(data, "load", failing)  # an OSError that no reader turned into its own words
    assert cli.main(["train", "--data", str(tmp_path / "d.npz"), "--out", str(tmp_path / "run")]) == 2
    assert capsys.readouterr().err == (f"error: {tmp_path / 'd.npz'}: refused: Input/output error (EIO, errno 5); "
                                       f"check that path and its disk.\n")


def test_history_rows_follow_their_columns(tmp_path):
    train.train(models.variant("nvae-tactile"), train.TrainConfig(steps=10, **QUICK), synthetic_dataset(), tmp_path,
                progress=False)
    state = torch.load(tmp_path / train.CHECKPOINT, weights_only=True)
    columns = train.history_columns(models.variant("nvae-tactile"))
    assert columns == ["step", "loss", "nll", "kl", "n01_kl", "z_nll", "g_nll", "g_kl"]
    (row,) = state["history"]
    assert row[0] == 10 and len(row) == len(columns) and row[1] == pytest.approx(sum(row[2:]), rel=1e-5)
    again = train.train(models.variant("nvae-tactile"), train.TrainConfig(steps=10, **QUICK), synthetic_dataset(),
                        tmp_path, progress=False)  # already finished: nothing to do, and no error
    assert again["steps"] == 10


def test_training_never_reads_the_true_positions(tmp_path):
    dataset, blind = synthetic_dataset(), synthetic_dataset()
    for key in ("eval_position", "eval_insertion_position", "eval_grasp"):
        setattr(blind, key, np.full_like(getattr(blind, key), np.nan))
    config = train.TrainConfig(steps=3, **QUICK)
    train.train(models.variant("ts-nvae"), config, dataset, tmp_path / "seen", progress=False)
    train.train(models.variant("ts-nvae"), config, blind, tmp_path / "blind", progress=False)
    seen = torch.load(tmp_path / "seen" / train.CHECKPOINT, weights_only=True)["model"]
    for key, value in torch.load(tmp_path / "blind" / train.CHECKPOINT, weights_only=True)["model"].items():
        assert torch.equal(value, seen[key]), key




def test_camera_warp_trains_with_the_data_cells_view_and_keeps_it(tmp_path):
    from tsnvae_lite.sim import Cell

    dataset = synthetic_dataset()
    train.train(models.variant("ts-nvae", camera_warp=0.004), train.TrainConfig(steps=2, **QUICK), dataset, tmp_path,
                progress=False)
    model = train.load_model(tmp_path, device="cpu")
    with Cell(dataset.cell_config()) as cell:
        assert np.array_equal(model.camera_motion.numpy(), cell.camera_motion())
    assert 0 < model.camera_keep.mean() < 1


def test_a_checkpoint_the_disk_refuses_keeps_the_old_one_and_says_why_in_one_line(tmp_path, monkeypatch):
    import subprocess
    import sys

    from tests.conftest import full_disk
    from tsnvae_lite import checkpoints, files
    from tsnvae_lite.paths import ROOT

    path = checkpoints.write(tmp_path / "checkpoint.pt", {"format": "old", "w": torch.zeros(4)})
    before = path.read_bytes()
    with monkeypatch.context() as patch:
        full_disk(patch, room=1000)
        with pytest.raises(files.OutputError, match=f"^{path}: not written: No space left on device "
                                                    f"\\(ENOSPC, errno 28\\)"):
            checkpoints.write(path, {"format": "new", "w": torch.zeros(10_000)})
    # A real refusal: a file-size limit (`ulimit -f`), which torch's own writer would report as a RuntimeError.
    script = ("import resource, signal, sys, torch\nfrom tsnvae_lite import checkpoints\n"
              "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
              "resource.setrlimit(resource.RLIMIT_FSIZE, (8192, resource.getrlimit(resource.RLIMIT_FSIZE)[1]))\n"
              "try:\n    checkpoints.write(sys.argv[1], {'format': 'new', 'w': torch.zeros(10_000)})\n"
              "except ValueError as err:\n    print(err)\n")
    done = subprocess.run([sys.executable, "-c", script, str(path)], capture_output=True, text=True, cwd=ROOT,
                          timeout=120)
    assert done.returncode == 0 and done.stdout.startswith(f"{path}: not written: File too large (EFBIG, errno 27); "
                                                           f"the file would pass the largest size"), done.stderr
    assert path.read_bytes() == before and [p.name for p in tmp_path.iterdir()] == ["checkpoint.pt"]


def test_a_checkpoint_path_too_long_to_read_is_one_line(tmp_path):
    from tsnvae_lite import checkpoints

    with pytest.raises(checkpoints.CheckpointError, match=r"\.\.\.\(4000 bytes\): not read: File name too long "
                                                          r"\(ENAMETOOLONG, errno 36\); shorten it"):
        train.load_model(tmp_path / ("a" * 4000), device="cpu")


def test_a_checkpoint_too_big_to_load_or_unreadable_is_one_line(tmp_path, monkeypatch):
    import errno
    import os

    from tsnvae_lite import archives, checkpoints

    path = checkpoints.write(tmp_path / "checkpoint.pt", {"format": "f", "format_version": 1, "w": torch.zeros(4)})
    assert checkpoints.read(path, "f", 1, "train one")["w"].shape == (4,)
    with monkeypatch.context() as patch:
        patch.setattr(archives, "available_memory", lambda: 100)  # fewer bytes free than the file inflates to
        with pytest.raises(checkpoints.CheckpointError, match=f"^{path}: its members declare .* more than half of "
                                                              f"the 100 bytes of memory available now; close other"):
            checkpoints.read(path, "f", 1, "train one")

    def failing(error: BaseException):
        def load(*args, **kwargs):
            raise error
        return load

    monkeypatch.setattr(torch, "load", failing(MemoryError()))
    with pytest.raises(checkpoints.CheckpointError, match=f"^{path}: does not fit in the memory available now; close"):
        checkpoints.read(path, "f", 1, "train one")
    monkeypatch.setattr(torch, "load", failing(OSError(errno.EIO, os.strerror(errno.EIO), str(path))))
    with pytest.raises(checkpoints.CheckpointError) as refused:
        checkpoints.read(path, "f", 1, "train one")
    assert str(refused.value) == f"{path}: not read: Input/output error (EIO, errno 5); train one."
