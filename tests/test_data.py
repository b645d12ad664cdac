"""The data protocol and its files: determinism, contents, validation errors."""

import json
import zipfile

import numpy as np
import pytest

import tsnvae_lite  # noqa: F401
from tsnvae_lite import data
from tsnvae_lite.sim import Cell, CellConfig

SMALL = CellConfig(episodes=2, steps=3, seed=7)


@pytest.fixture(scope="module")
def small():
    return data.collect(SMALL, progress=False)


@pytest.fixture()
def saved(small, tmp_path):
    return data.save(small, tmp_path / "small.npz")


def test_same_seed_same_arrays(small):
    with Cell(SMALL) as cell:  # a cell that sensed before collects what a new one does
        cell.tactile_image()
        again = data.collect(SMALL, progress=False, cell=cell)
    for key, value in small.arrays().items():
        np.testing.assert_array_equal(value, getattr(again, key), err_msg=key)
    other = data.collect(CellConfig(episodes=2, steps=3, seed=8), progress=False)
    assert not np.array_equal(other.action, small.action)


def test_protocol(small):
    assert small.camera.shape == (2, 4, 64, 64, 3) and small.camera.dtype == np.uint8
    assert small.tactile.shape == (2, 64, 64, 3) and small.tactile.dtype == np.uint8
    assert tuple(small.meta["sensor"]["field_mm"]) == (24.0, 24.0)  # the GelSight model of the cell's finger
    assert small.action.shape == (2, 3, 2) and np.all(np.abs(small.action) <= 0.01)
    # Episodes start at the insertion position, and the arm tracks the actions.
    np.testing.assert_allclose(small.eval_position[:, 0], small.eval_insertion_position, atol=1e-7)
    moved = np.diff(small.eval_position, axis=1)
    np.testing.assert_allclose(moved, small.action * SMALL.collect_period, atol=2e-5)
    assert np.all(np.abs(small.eval_grasp[:, :2]) <= SMALL.grasp_offset)
    assert small.meta["seed"] == 7 and small.meta["format_version"] == data.FORMAT_VERSION


def test_grasps_fill_every_stratum_of_each_axis():
    from tsnvae_lite.sim import GraspPose

    poses = GraspPose.stratified(np.random.default_rng(0), 0.003, 30)
    offsets = np.array([[p.offset_x, p.offset_y] for p in poses])
    strata = np.floor((offsets + 0.003) / 0.006 * 30).astype(int)  # which 0.2 mm slice of ±3 mm each lies in
    for axis in range(2):
        assert sorted(strata[:, axis]) == list(range(30)), axis
    assert not np.array_equal(np.argsort(offsets[:, 0]), np.argsort(offsets[:, 1]))  # the axes are paired at random
    again = GraspPose.stratified(np.random.default_rng(0), 0.003, 30)
    assert [p.offset_x for p in again] == list(offsets[:, 0])
    with pytest.raises(ValueError, match="at least one"):
        GraspPose.stratified(np.random.default_rng(0), 0.003, 0)


def test_round_trip_without_pickle(small, saved):
    loaded = data.load(saved)
    for key, value in small.arrays().items():
        np.testing.assert_array_equal(value, getattr(loaded, key), err_msg=key)
    assert loaded.meta["config"]["episodes"] == 2
    with np.load(saved, allow_pickle=False) as npz:
        assert npz["meta"].shape == ()
    assert not list(saved.parent.glob("*.tmp"))  # the atomic write left nothing behind


def _rewrite(path, **changes):
    with np.load(path, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays.update(changes)
    arrays = {k: v for k, v in arrays.items() if v is not None}
    np.savez(path, **arrays)
    return path


def test_a_file_is_reused_only_for_its_own_protocol_and_scene(small, saved, monkeypatch):
    from tsnvae_lite.sim import scene

    loaded = data.load(saved)
    assert data.same_protocol(loaded, SMALL)
    assert not data.same_protocol(loaded, CellConfig(episodes=2, steps=3, seed=8))
    monkeypatch.setattr(scene, "fingerprint", lambda: "another scene")  # e.g. the wrist camera widened
    assert not data.same_protocol(loaded, SMALL)


def test_a_file_older_than_a_setting_counts_as_made_with_its_default(saved):
    meta = data.load(saved).meta
    older = {k: v for k, v in meta["config"].items() if not k.startswith(("grasp_yaw", "yaw_", "max_yaw"))}
    path = _rewrite(saved, meta=np.array(json.dumps({**meta, "config": older})))
    assert data.same_protocol(data.load(path), SMALL)
    assert not data.same_protocol(data.load(path), CellConfig.full_pose(episodes=2, steps=3, seed=7))


POSE = CellConfig.full_pose(episodes=2, steps=3, seed=7)


@pytest.fixture(scope="module")
def pose_data():
    return data.collect(POSE, progress=False)


def test_the_full_pose_protocol_records_the_yaw_with_its_units(pose_data, tmp_path):
    assert pose_data.dimensions == 3 and pose_data.action.shape == (2, 3, 3)
    assert pose_data.eval_position.shape == (2, 4, 3) and pose_data.eval_grasp.shape == (2, 4)
    assert np.all(np.abs(pose_data.action[..., 2]) <= POSE.yaw_action_range)
    assert np.all(np.abs(pose_data.eval_grasp[:, 3]) <= POSE.grasp_yaw) and np.any(pose_data.eval_grasp[:, 3] != 0)
    np.testing.assert_allclose(pose_data.eval_insertion_position[:, 2], -pose_data.eval_grasp[:, 3])
    np.testing.assert_allclose(pose_data.eval_position[:, 0], pose_data.eval_insertion_position, atol=2e-6)
    moved = np.diff(pose_data.eval_position, axis=1)
    np.testing.assert_allclose(moved, pose_data.action * POSE.collect_period, atol=3e-5)
    assert pose_data.meta["units"]["action"] == "m/s, m/s, rad/s"
    assert pose_data.meta["units"]["eval_grasp"] == "m, m, rad, rad"
    loaded = data.load(data.save(pose_data, tmp_path / "pose.npz"))
    for key, value in pose_data.arrays().items():
        np.testing.assert_array_equal(value, getattr(loaded, key), err_msg=key)
    assert data.same_protocol(loaded, POSE) and not data.same_protocol(loaded, SMALL)


def test_a_2d_model_refuses_full_pose_data_naming_itself(pose_data, small, tmp_path):
    from tsnvae_lite import latent_metrics, models, train

    quick = train.TrainConfig(steps=1, batch_size=2, threads=1, device="cpu", tactile_phase_steps=0)
    with pytest.raises(ValueError, match="variant ts-nvae has a 2-D latent, and these data are \\(x, y, yaw\\)"):
        train.train(models.variant("ts-nvae"), quick, pose_data, tmp_path / "a", progress=False)
    with pytest.raises(ValueError, match="variant ts-nvae-pose has a 3-D latent, and these data are \\(x, y\\)"):
        train.train(models.variant("ts-nvae-pose"), quick, pose_data, tmp_path / "b", small, progress=False)
    model = models.build(models.variant("ts-nvae"))
    with pytest.raises(ValueError, match="variant ts-nvae has a 2-D latent.*full-pose protocol"):
        model.batch(pose_data.camera, pose_data.action, pose_data.tactile)
    with pytest.raises(ValueError, match="variant ts-nvae has a 2-D latent"):
        latent_metrics.evaluate(model, pose_data)


def test_a_full_pose_file_with_a_yaw_beyond_its_range_is_refused(pose_data, tmp_path):
    path = data.save(pose_data, tmp_path / "pose.npz")
    grasp = pose_data.eval_grasp.copy()
    grasp[0, 3] = 1.0
    with pytest.raises(data.DatasetError, match="'grasp_yaw' reaches 1 rad"):
        data.load(_rewrite(path, eval_grasp=grasp))


def test_missing_file(tmp_path):
    with pytest.raises(data.DatasetError, match="no such file"):
        data.load(tmp_path / "absent.npz")


def test_truncated_file(saved):
    blob = saved.read_bytes()
    saved.write_bytes(blob[: len(blob) // 2])
    with pytest.raises(data.DatasetError, match="truncated or corrupt") as info:
        data.load(saved)
    assert str(saved) in str(info.value) and "collect" in str(info.value)


def test_corrupt_file(tmp_path):
    path = tmp_path / "junk.npz"
    path.write_bytes(b"this is not a zip file at all" * 10)
    with pytest.raises(data.DatasetError, match="truncated or corrupt"):
        data.load(path)


def test_foreign_npz(tmp_path):
    path = tmp_path / "foreign.npz"
    np.savez(path, x=np.zeros(3))
    with pytest.raises(data.DatasetError, match="not a tsnvae-lite data file"):
        data.load(path)


def test_pickled_object_is_refused(tmp_path):
    path = tmp_path / "pickled.npz"
    np.savez(path, meta=np.array([{"a": 1}], dtype=object))
    with pytest.raises(data.DatasetError, match=r"pickled.npz: 'meta.npy' declares shape \(1,\) of object: Python "
                                                r"objects, which only pickle can load.*Fix: write it again"):
        data.load(path)


def test_running_out_of_memory_while_loading_is_one_line(saved, monkeypatch):
    def exhausted(self, key):
        raise MemoryError

    monkeypatch.setattr(np.lib.npyio.NpzFile, "__getitem__", exhausted)
    with pytest.raises(data.DatasetError) as refused:
        data.load(saved)
    assert str(refused.value) == (f"{saved}: its arrays do not fit in the memory available now. Fix: close other "
                                  f"programs, or load it on a machine with more memory.")


def test_a_disk_that_fails_to_read_names_the_path_and_errno(saved, monkeypatch):
    import errno
    import os

    def failing(file, *args, **kwargs):
        raise OSError(errno.EIO, os.strerror(errno.EIO), os.fspath(file))

    monkeypatch.setattr(zipfile, "ZipFile", failing)
    with pytest.raises(data.DatasetError) as refused:
        data.load(saved)
    assert str(refused.value) == f"{saved}: not read: Input/output error (EIO, errno 5); check that disk and the " \
                                 f"file's permissions."


def test_a_full_disk_keeps_the_old_file_and_says_so_in_one_line(small, saved, monkeypatch):
    from tests.conftest import full_disk
    from tsnvae_lite import files

    before = saved.read_bytes()
    full_disk(monkeypatch, room=4096)
    with pytest.raises(files.OutputError, match=f"^{saved}: not written: No space left on device "
                                                f"\\(ENOSPC, errno 28\\); free space on that disk"):
        data.save(small, saved)
    monkeypatch.undo()
    assert saved.read_bytes() == before and [p.name for p in saved.parent.iterdir()] == [saved.name]


def test_a_name_too_long_to_read_is_one_line(tmp_path):
    with pytest.raises(data.DatasetError, match=r"aaaaaaaaaaaaaaaa\.\.\.\(4004 bytes\): not read: File name too long "
                                                r"\(ENAMETOOLONG, errno 36\); shorten it"):
        data.load(tmp_path / ("a" * 4000 + ".npz"))


def test_wrong_version(saved):
    meta = json.loads(str(np.load(saved)["meta"][()]))
    meta["format_version"] = 99
    _rewrite(saved, meta=np.array(json.dumps(meta)))
    with pytest.raises(data.DatasetError, match="version 99"):
        data.load(saved)


def test_missing_key(saved):
    _rewrite(saved, action=None)
    with pytest.raises(data.DatasetError, match="missing action"):
        data.load(saved)


def test_wrong_dtype(saved, small):
    _rewrite(saved, camera=small.camera.astype(np.float32))
    with pytest.raises(data.DatasetError, match="'camera' has dtype float32"):
        data.load(saved)


def test_wrong_shape(saved, small):
    _rewrite(saved, eval_grasp=small.eval_grasp[:, :2].copy())
    with pytest.raises(data.DatasetError, match="'eval_grasp' has shape"):
        data.load(saved)
    _rewrite(saved, eval_grasp=small.eval_grasp, camera=small.camera[:, :2].copy())
    with pytest.raises(data.DatasetError, match="'camera' has shape"):
        data.load(saved)


@pytest.mark.filterwarnings("ignore:Duplicate name")
def test_bad_zip_member(saved):
    with zipfile.ZipFile(saved, "a") as z:
        z.writestr("tactile.npy", b"garbage")
    with pytest.raises(data.DatasetError):
        data.load(saved)


def test_collect_command(tmp_path, capsys):
    from tsnvae_lite.cli import main

    out = tmp_path / "d" / "train.npz"
    assert main(["collect", "--episodes", "1", "--steps", "2", "--seed", "3", "--out", str(out), "--quiet"]) == 0
    loaded = data.load(out)
    assert loaded.action.shape == (1, 2, 2) and loaded.meta["seed"] == 3
    assert "wrote" in capsys.readouterr().out
    with pytest.raises(SystemExit) as refused:
        main(["collect", "--episodes", "0", "--out", str(out)])
    assert refused.value.code == 2 and "--episodes" in capsys.readouterr().err
    pose = tmp_path / "d" / "pose.npz"
    assert main(["collect", "--full-pose", "--episodes", "1", "--steps", "2", "--out", str(pose), "--quiet"]) == 0
    assert data.load(pose).action.shape == (1, 2, 3)
