"""Where training runs: the device, the thread count and subnormal flushing."""

from __future__ import annotations

import os

import pytest
import torch

from tests.conftest import QUICK, synthetic_dataset
from tsnvae_lite import compute, models, train


def test_automatic_threads_count_other_processes_not_this_one():
    import subprocess
    import sys
    import threading

    assert compute.cpu_threads(1) == 1
    with pytest.raises(ValueError, match=f"this machine has {compute.cores()} cores"):
        compute.cpu_threads(compute.cores() + 1)
    before = compute.busy_cores_of_others()
    if before > (os.cpu_count() or 1) - 0.7:
        pytest.skip(f"other processes keep {before:.1f} cores busy: no core is left to see one more by")
    stop = threading.Event()
    spinner = threading.Thread(target=lambda: [None for _ in iter(stop.is_set, True)])
    spinner.start()  # this process busy, as a notebook is just after training a model
    try:
        while_we_spin = compute.busy_cores_of_others()
    finally:
        stop.set()
        spinner.join()
    other = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        while_another_spins = compute.busy_cores_of_others()
    finally:
        other.kill()
        other.wait()
    assert while_we_spin < before + 0.5
    assert while_another_spins > before + 0.5


def test_cpu_training_flushes_subnormal_floats_on_every_thread(tmp_path):
    if not torch.set_flush_denormal(True):
        pytest.skip("this CPU cannot flush subnormal floats")
    threads = torch.get_num_threads()
    torch.set_num_threads(2)
    compute.flush_subnormals(False)
    try:
        subnormal = torch.full((1 << 22,), 1e-39)  # large enough to be split between the threads
        assert bool((subnormal * 1.0 != 0).all())  # kept by every thread, and computed on the slow path
        config = train.TrainConfig(steps=1, **{**QUICK, "threads": 2})
        train.train(models.variant("nvae"), config, synthetic_dataset(), tmp_path / "run", progress=False)
        assert bool((subnormal * 1.0 == 0).all())  # flushed by the worker thread as well as this one
    finally:
        compute.flush_subnormals(True)
        torch.set_num_threads(threads)


def test_device_is_cuda_when_torch_sees_a_gpu_else_the_cpu(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert compute.pick_device("auto").type == "cpu"
    with pytest.raises(ValueError, match="sees no CUDA GPU.*--device auto or cpu"):
        compute.pick_device("cuda")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    assert compute.pick_device("auto").type == "cuda"
    assert compute.pick_device("cpu").type == "cpu"
