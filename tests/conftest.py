"""Shared test helpers."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

import tsnvae_lite  # noqa: F401  (chooses headless GL before any test imports mujoco)
from tsnvae_lite import data
from tsnvae_lite.paths import ROOT


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item, call):
    """Keep each phase's report on the test (``item.report_call``), so a fixture can tell a failure."""
    report = yield
    setattr(item, f"report_{report.when}", report)
    return report


@pytest.fixture(autouse=True)
def _library_functions_only():
    """A test that checks a function leaves nothing in the student's pipeline for the next test."""
    yield
    from tsnvae_lite.teaching import mine

    mine.forget()


def run_kit(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    """Run `python -m tsnvae_lite ARGS` in a fresh interpreter (GL is chosen at import)."""
    full_env = {**os.environ, **(env or {})}
    return subprocess.run([sys.executable, "-m", "tsnvae_lite", *args], capture_output=True, text=True,
                          env=full_env, cwd=ROOT, timeout=300)


MM_PER_PX = 1.5  # synthetic camera: the scene moves one pixel per 1.5 mm


def synthetic_dataset(episodes: int = 3, steps: int = 5, seed: int = 0, tactile: str | None = "depth") -> data.Dataset:
    """Episodes in the data files' layout: a blob that moves with the arm, and a tactile square at the grasp offset."""
    rng = np.random.default_rng(seed)
    offset = rng.uniform(-0.003, 0.003, size=(episodes, 2))  # grasp offset, m
    action = rng.uniform(-0.01, 0.01, size=(episodes, steps, 2)).astype(np.float32)  # m/s
    position = offset[:, None] + np.concatenate([np.zeros((episodes, 1, 2)), np.cumsum(action * 0.5, axis=1)], axis=1)
    grid = np.arange(64)
    centre = 32 + position * 1e3 / MM_PER_PX  # px
    blob = np.exp(-((grid[None, None, None, :] - centre[..., 0, None, None]) ** 2
                    + (grid[None, None, :, None] - centre[..., 1, None, None]) ** 2) / 40.0)
    camera = np.repeat((blob * 255).astype(np.uint8)[..., None], 3, axis=-1)
    depth = np.full((episodes, 64, 64), 0.025, np.float32)
    for e, (dx, dy) in enumerate(np.round(offset * 1e3 * 3).astype(int)):  # 3 px a mm
        depth[e, 24 + dy:40 + dy, 24 + dx:40 + dx] = 0.019
    tactile_images = {"depth": depth, "rgb": np.repeat(((0.025 - depth) * 4e4).astype(np.uint8)[..., None], 3, -1),
                      None: None}[tactile]
    grasp = np.concatenate([offset, np.zeros((episodes, 1))], axis=1)
    meta = {"format": data.FORMAT, "format_version": data.FORMAT_VERSION, "seed": seed}
    return data.Dataset(camera, tactile_images, action, position, offset.copy(), grasp, meta)


QUICK = dict(batch_size=2, learning_rate=1e-3, checkpoint_every=2, threads=1, device="cpu", tactile_phase_steps=3)


@pytest.fixture(scope="module")
def cell():
    """The simulated cell, shared by a module's tests."""
    from tsnvae_lite.sim import Cell

    with Cell() as c:
        yield c


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A real (tiny) dataset from the cell, and a folder for runs."""
    from tsnvae_lite.sim import CellConfig

    folder = tmp_path_factory.mktemp("runs")
    dataset = data.collect(CellConfig(episodes=2, steps=3, seed=5), progress=False)
    data.save(dataset, folder / "train.npz")
    return dataset, folder


@pytest.fixture(scope="session")
def fast_results(tmp_path_factory):
    """A `reproduce --fast` folder, made once (test_reproduce and test_study share an xdist group)."""
    out = tmp_path_factory.mktemp("fast") / "results"
    done = run_kit("reproduce", "--fast", "--out", str(out), "--threads", "1", "--quiet")
    assert done.returncode == 0, done.stderr[-2000:]
    return out


def full_disk(monkeypatch: pytest.MonkeyPatch, room: int) -> None:
    """Make every file opened from a descriptor (atomic_open's temporary files) refuse, as a full disk does
    (ENOSPC), to grow past ``room`` bytes."""
    import errno
    import io

    class Full(io.FileIO):
        def write(self, b) -> int:
            if self.tell() + len(memoryview(b)) > room:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            return super().write(b)

    def fdopen(fd: int, mode: str = "r", *args, **kwargs):
        raw = io.BufferedWriter(Full(fd, "w"))
        return raw if "b" in mode else io.TextIOWrapper(raw)

    monkeypatch.setattr(os, "fdopen", fdopen)
