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


def test_cpu_training_keeps_freed_memory_where_the_c_library_is_glibc():
    import ctypes

    try:
        glibc = hasattr(ctypes.CDLL(None), "mallopt")
    except OSError:
        glibc = False
    assert compute.keep_freed_memory() == glibc  # glibc takes both settings; another C library: nothing to set


def test_device_is_cuda_when_torch_sees_a_gpu_else_the_cpu(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert compute.pick_device("auto").type == "cpu"
    with pytest.raises(ValueError, match="sees no CUDA GPU.*--device auto or cpu"):
        compute.pick_device("cuda")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    assert compute.pick_device("auto").type == "cuda"
    assert compute.pick_device("cpu").type == "cpu"


def _feed(monkeypatch, others: list[float]):
    """compute._Sample.now yields samples 3 s apart in which other processes kept ``others`` cores busy."""
    cores = os.cpu_count() or 1
    samples, busy, wall = [], 0, 0.0
    for load in [0.0, *others]:
        wall += 3.0
        busy += int(round(load * 300 / cores * 100))  # 300 total jiffies a sample; this process: no CPU time
        samples.append(compute._Sample(busy, len(samples) * 300 * 100, 0.0, wall))
    feed = iter(samples)
    monkeypatch.setattr(compute._Sample, "now", classmethod(lambda cls: next(feed)))
    monkeypatch.setattr(compute.time, "perf_counter", lambda: 1e9)  # every tick is past its period


@pytest.mark.skipif(compute.cores() < 2, reason="one core: there is only one thread count")
def test_the_core_watch_drops_to_one_thread_beside_a_busy_core_and_comes_back_when_it_is_free(monkeypatch):
    threads = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        _feed(monkeypatch, [1.0, 1.0, 0.45, 0.0, 0.45])
        watch = compute.CoreWatch(step=10)
        counts = [watch.tick(step) for step in (11, 12, 13, 14, 15)]
        assert counts == [1, 1, 1, 2, 2]  # half a core neither drops nor raises the count
        assert watch.changes == [(10, 2), (11, 1), (14, 2)]
    finally:
        torch.set_num_threads(threads)


def test_automatic_threads_are_recorded_with_the_run_and_fixed_ones_are_not(tmp_path):
    auto = train.train(models.variant("ts-nvae"), train.TrainConfig(steps=2, **{**QUICK, "threads": 0}),
                       synthetic_dataset(), tmp_path / "auto", synthetic_dataset(), progress=False)
    assert auto["cpu_threads"][0][0] == 0 and auto["cpu_threads"][0][1] in (1, 2)
    again = train.train(models.variant("ts-nvae"), train.TrainConfig(steps=2, **{**QUICK, "threads": 0}),
                        synthetic_dataset(), tmp_path / "auto", synthetic_dataset(), progress=False)
    assert again["cpu_threads"] == auto["cpu_threads"]  # picked up, not trained: the record stands
    fixed = train.train(models.variant("ts-nvae"), train.TrainConfig(steps=2, **QUICK), synthetic_dataset(),
                        tmp_path / "fixed", progress=False)
    assert "cpu_threads" not in fixed
