"""Replays of an episode as a meshcat animation, with the ghost plug, and the `view` command."""

import numpy as np
import pytest
import umsgpack

from tests.conftest import run_kit
from tsnvae_lite import data
from tsnvae_lite.gl import mujoco
from tsnvae_lite.sim import Cell, CellConfig
from tsnvae_lite.viz import replay


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    collected = data.collect(CellConfig(episodes=2, steps=3, seed=5), progress=False)
    path = data.save(collected, tmp_path_factory.mktemp("data") / "walk.npz")
    return data.load(path), path


def _tracks(view) -> dict[str, dict[str, list]]:
    animation = umsgpack.unpackb(view.window.tree.animation)
    return {a["path"]: {t["name"]: [k["value"] for k in t["keys"]] for t in a["clip"]["tracks"]}
            for a in animation["animations"]}


def test_replay_follows_the_recorded_walk_and_draws_the_ghost_at_the_estimate(dataset):
    ds, _ = dataset
    estimated = ds.eval_position[1] + np.array([0.002, -0.001])  # a model 2 mm off in X, -1 mm in Y
    cell = Cell(CellConfig(**ds.meta["config"]))
    view = replay.episode(ds, 1, estimated=estimated, cell=cell)
    tracks = _tracks(view)
    assert {f"/meshcat/{v.path}" for v in view.mirror.views} <= set(tracks)
    plug = tracks["/meshcat/cell/plug_shell"][".position"]
    ghost = tracks["/meshcat/cell/ghost/plug_shell"][".position"]
    assert len(plug) == ds.steps + 1
    assert np.allclose(np.array(ghost) - np.array(plug), [0.002, -0.001, 0.0])
    # the last frame is the cell as it was at the end of the walk
    shell = mujoco.mj_name2id(view.model, mujoco.mjtObj.mjOBJ_GEOM, "plug_shell")
    moved = np.array(plug[-1]) - np.array(plug[0])
    assert np.allclose(moved[:2], ds.eval_position[1, -1] - ds.eval_position[1, 0], atol=1e-6)
    assert np.allclose(plug[-1], cell.data.geom_xpos[shell], atol=1e-9)


def test_replay_without_a_model_hides_the_ghost(dataset):
    ds, _ = dataset
    view = replay.episode(ds, 0)
    assert "/meshcat/cell/ghost/plug_shell" not in _tracks(view)


def test_a_full_pose_episode_replays_its_yaw_and_its_grasp():
    ds = data.collect(CellConfig.full_pose(episodes=1, steps=3, seed=5), progress=False)
    cell = Cell(CellConfig(**ds.meta["config"]))
    view = replay.episode(ds, 0, cell=cell)  # the last frame is left in the cell
    np.testing.assert_allclose(cell.tcp_pose(), ds.eval_position[0, -1], atol=1e-6)
    assert cell.grasp.yaw == ds.eval_grasp[0, 3] != 0
    assert len(_tracks(view)["/meshcat/cell/plug_shell"][".quaternion"]) == ds.steps + 1
    with pytest.raises(ValueError, match=r"expected \(frames, 3\) TCP poses"):
        replay.trajectory(cell, cell.grasp, ds.eval_position[0, :, :2], 0.5)


def test_bad_requests_say_what_exists(dataset):
    ds, _ = dataset
    with pytest.raises(IndexError, match="episodes 0 to 1"):
        replay.episode(ds, 2)
    with pytest.raises(ValueError, match=r"expected \(4, 2\)"):
        replay.episode(ds, 0, estimated=np.zeros((3, 2)))


def test_view_command_writes_the_static_page_and_the_replay(dataset, tmp_path):
    _, path = dataset
    still = run_kit("view", "--html", str(tmp_path / "cell.html"))
    assert still.returncode == 0, still.stderr
    walk = run_kit("view", "--html", str(tmp_path / "walk.html"), "--data", str(path), "--episode", "1")
    assert walk.returncode == 0, walk.stderr
    assert "set_animation" not in still.stdout and "episode 1" in walk.stdout
    for page in ("cell.html", "walk.html"):
        assert "new MeshCat.Viewer" in (tmp_path / page).read_text()
    missing = run_kit("view", "--html", str(tmp_path / "x.html"), "--data", str(tmp_path / "none.npz"))
    assert missing.returncode == 2 and "no such file" in missing.stderr
