"""The experiments record: its scripts start, refuse what they cannot do and parse their changes; its entries name
the committed references they quote by digest, and it stays short enough to read."""

from __future__ import annotations

import hashlib
import importlib.util
import re
import subprocess
import sys

import pytest

from tsnvae_lite import paths


def _script(name: str):
    spec = importlib.util.spec_from_file_location(name, paths.RECORD / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_ablation_parses_changes_to_each_config_and_refuses_others():
    ablation = _script("ablation")
    changes = ablation.parse_changes(["model.linear_skip=False", "train.average_decay=0", "cell.mask_robot=False"])
    assert changes == {"model": {"linear_skip": False}, "train": {"average_decay": 0}, "cell": {"mask_robot": False}}
    assert ablation.tag(changes) == "model.linear_skip=False-train.average_decay=0-cell.mask_robot=False"
    with pytest.raises(SystemExit, match="CONFIG.FIELD=VALUE"):
        ablation.parse_changes(["linear_skip=False"])


def test_same_result_leaves_out_wall_times_and_places():
    same = _script("same_result")
    record = {"steps": 20, "train_seconds": 3.2, "run": "/tmp/x", "rows": [{"seconds": 1.0, "error_mm": 0.2}]}
    assert same.stripped(record) == {"steps": 20, "rows": [{"error_mm": 0.2}]}


@pytest.mark.parametrize("script", ["tolerance", "trial_noise"])
def test_scripts_on_a_reproduce_folder_say_when_there_is_no_run(tmp_path, script):
    done = subprocess.run([sys.executable, str(paths.RECORD / f"{script}.py"), str(tmp_path)], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0 and "no ts-nvae run" in done.stdout


def test_the_grasp_coverage_finds_the_empty_edge_and_the_ridge_recovers_a_linear_map():
    import numpy as np

    from tsnvae_lite.sim import GraspPose

    stratified = _script("stratified_grasps")
    corners = [GraspPose(-0.003, -0.003), GraspPose(0.003, 0.001), GraspPose(0.0, 0.002)]
    assert stratified.empty_edge_mm(corners) == pytest.approx(1.0)  # nothing within 1 mm of the +Y edge
    rng = np.random.default_rng(0)
    x = rng.normal(size=(60, 5))
    y = x @ rng.normal(size=(5, 2)) + 0.3
    mean, scale, weights = stratified.ridge(x, y)
    fitted = np.c_[(x - mean) / scale, np.ones(len(x))] @ weights
    assert np.abs(fitted - y).max() < 1e-2


def test_the_kits_camera_field_keeps_the_board_in_view_at_the_workspace_edge():
    done = subprocess.run([sys.executable, str(paths.RECORD / "camera_field.py"), "56"], capture_output=True,
                          text=True, timeout=300)
    least = int(done.stdout.split("least ")[1].split("%")[0])
    assert done.returncode == 0 and least >= 40, done.stdout + done.stderr


def test_pose_readout_turns_vectors_the_right_way(monkeypatch):
    import numpy as np

    monkeypatch.syspath_prepend(str(paths.RECORD))  # as when run: the script's folder first on the path
    readout = _script("pose_readout")
    xy = np.array([[1.0, 0.0], [0.3, -0.2]])
    np.testing.assert_allclose(readout.turn(np.array([np.pi / 2, 0.4]), xy)[0], [0.0, 1.0], atol=1e-12)
    yaw = np.array([0.3, -1.1])
    np.testing.assert_allclose(readout.turn(-yaw, readout.turn(yaw, xy)), xy, atol=1e-12)
    images = np.random.default_rng(0).integers(0, 256, (2, 64, 64, 3), dtype=np.uint8)
    means = readout.block_means(images)
    assert means.shape == (2, 192) and means[0, 0] == pytest.approx(images[0, :8, :8, 0].mean() / 255)


def test_pose_readout_reads_a_grasp_that_its_features_hold_and_not_one_they_do_not(monkeypatch, capsys):
    import numpy as np

    monkeypatch.syspath_prepend(str(paths.RECORD))
    readout = _script("pose_readout")
    rng = np.random.default_rng(0)
    truth, truth_v = (np.c_[rng.uniform(-3e-3, 3e-3, (n, 2)), rng.uniform(-0.35, 0.35, n)] for n in (30, 70))
    mix = rng.normal(size=(3, 5))
    readout.read_grasps(30, {"linear": (truth @ mix, truth, truth_v @ mix),
                             "noise": (rng.normal(size=(30, 5)), truth, rng.normal(size=(70, 5)))}, truth_v)
    def errors(line: str) -> list[float]:  # offset X mm, offset Y mm, yaw deg
        return [float(v) for v in re.findall(r"\d+\.\d+", line.split(": ")[1])]
    linear, noise = (errors(line) for line in capsys.readouterr().out.splitlines())
    assert max(linear) < 0.01, linear  # the ridge's least penalty leaves a few micrometres
    assert min(noise[:2]) > 1.0 and noise[2] > 10, noise  # ~1.7 mm and ~12 deg: the grasps' own spread


def test_pose_readout_moves_a_print_along_the_gel_with_its_offset(monkeypatch):
    import numpy as np

    monkeypatch.syspath_prepend(str(paths.RECORD))
    readout = _script("pose_readout")
    background = np.full((64, 64, 3), 100.0)
    image = background.copy()
    image[20:30, 10:14] = 200  # a print, columns 10 to 13
    images, grasps = readout.moved_prints(image[None], background, np.array([[1e-3, 2e-3, 0.1]]), range(-2, 3), 3e-4)
    assert images.shape == (5, 64, 64, 3) and np.allclose(grasps[:, 1], 2e-3 + 3e-4 * np.arange(-2, 3))
    assert np.allclose(grasps[:, [0, 2]], [1e-3, 0.1])  # only the offset along the gel moves
    for moved, shift in zip(images, range(-2, 3), strict=True):
        columns = np.flatnonzero((moved != 100).any(axis=(0, 2)))
        assert columns.tolist() == list(range(10 + shift, 14 + shift))
    edge = image.copy()
    edge[:, 63] = 200  # what leaves the image does not come back at the other side
    assert (readout.moved_prints(edge[None], background, np.zeros((1, 3)), range(1, 2), 1e-4)[0][0, :, 0] == 100).all()


def test_tactile_readout_changes_the_phase_only_while_asked(monkeypatch):
    import torch

    from tsnvae_lite.models.tactile import TactileBranch

    monkeypatch.syspath_prepend(str(paths.RECORD))
    readout = _script("tactile_readout")
    monkeypatch.setattr(TactileBranch, "terms", lambda self, tactile: {"z_nll": self.encoder(tactile), "g_nll": 2.0})
    branch = type("Branch", (), {"encoder": torch.nn.Identity()})()
    ones = torch.ones(3, 4)
    with readout.phase_change("without", "z_nll"):
        assert TactileBranch.terms(branch, ones) == {"g_nll": 2.0}
    with readout.phase_change("noise", 0.5):
        noisy = TactileBranch.terms(branch, ones)["z_nll"]
        assert 0.1 < (noisy - ones).std() < 1.0
    assert torch.equal(TactileBranch.terms(branch, ones)["z_nll"], ones)  # as it was, noise and filter gone



def test_tactile_readout_anneals_the_step_size_to_zero_with_the_same_sum_only_while_asked(monkeypatch):
    import torch

    monkeypatch.syspath_prepend(str(paths.RECORD))
    readout = _script("tactile_readout")
    plain, weight = torch.optim.Adam, torch.nn.Parameter(torch.zeros(1))
    with readout.annealed(4):
        optimizer = torch.optim.Adam([weight], lr=1.0)
        sizes = []
        for _ in range(4):
            weight.grad = torch.ones(1)
            optimizer.step()
            sizes.append(optimizer.param_groups[0]["lr"])
    assert sizes == [1.75, 1.25, 0.75, 0.25] and sum(sizes) == 4.0  # as four steps of 1.0 shrink the weights
    assert torch.optim.Adam is plain


def test_tactile_readout_reading_roughness_is_what_a_quadratic_of_the_goal_leaves(monkeypatch):
    import numpy as np

    monkeypatch.syspath_prepend(str(paths.RECORD))
    readout = _script("tactile_readout")
    goal = np.random.default_rng(0).uniform(-3e-3, 3e-3, size=(50, 2))
    smooth = np.c_[goal[:, 0] + 40 * goal[:, 1] ** 2, 0.98 * goal[:, 1] + 30 * goal[:, 0] * goal[:, 1]]
    rough = smooth + np.c_[np.tile([1e-4, -1e-4], 25), np.zeros(50)]
    for reading, expected in ((smooth, "0.000 / 0.000 mm"), (rough, "0.09")):
        evaluation = type("Evaluation", (), {"reading": reading[:, None], "insertion_true": goal})()
        assert readout.reading_roughness(evaluation).startswith(expected)


def test_walk_kl_start_holds_the_starts_or_leaves_out_the_walks_from_the_goal_image(monkeypatch):
    import torch

    from tsnvae_lite.models import tsnvae

    monkeypatch.syspath_prepend(str(paths.RECORD))
    script = _script("walk_kl_start")
    generator = torch.Generator().manual_seed(0)
    action = torch.randn(2, 5, 2, generator=generator)
    grads = {}
    for start in script.STARTS:
        x, mean = (torch.randn(2, 6, 2, generator=generator, requires_grad=True) for _ in range(2))
        posterior = (mean, torch.ones_like(mean))
        kl = script.STARTS[start](x, posterior, action, 0.5, 0.1)
        if start == "held":
            assert torch.equal(kl, tsnvae.walk_kl(x, posterior, action, 0.5, 0.1))  # the same KLs
        kl.backward()
        grads[start] = x.grad, mean.grad
    (x_held, mean_held), (x_after, mean_after) = grads["held"], grads["after-goal"]
    assert x_held is None and (mean_held[:, :2] == 0).all() and (mean_held[:, 2:] != 0).all()  # I_0, I_1: never ends
    assert (x_after[:, 0] == 0).all() and (x_after[:, 1] != 0).all()  # I_0 starts none of them; I_1 does
    assert (mean_after[:, :3] == 0).all() and (mean_after[:, 3:] != 0).all()  # the first end is I_3


def test_far_frames_refuses_a_run_without_the_warp(tmp_path):
    done = subprocess.run([sys.executable, str(paths.RECORD / "far_frames.py"), "--set", "model.camera_warp=0.0",
                           "--data-seeds", "0", "--out", str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert done.returncode != 0 and "leave out --set model.camera_warp=0" in done.stderr
    assert not any(tmp_path.iterdir())  # refused before any data or run was made


def test_the_reach_profile_bins_frames_by_how_far_past_the_training_walks_they_lie(monkeypatch):
    import numpy as np

    monkeypatch.syspath_prepend(str(paths.RECORD))  # the script imports its neighbours
    profile = _script("reach_profile")
    training = np.array([[0.0, 0.0], [0.010, 0.0]])  # m: the walks reach +10 mm in X
    frames = np.array([[0.0045, 0.0], [0.011, 0.0], [0.0135, 0.0], [0.030, 0.0]])
    past = profile.past_reach(frames, training, axis=0, sign=1.0)
    assert np.allclose(past, [-5.5, 1.0, 3.5, 20.0])
    assert np.allclose(profile.past_reach(frames, training, axis=0, sign=-1.0), [-4.5, -11.0, -13.5, -30.0])
    rows = profile.profile(past, np.array([1.0, 2.0, 3.0, 4.0]))
    assert rows == [(-6.0, 1, 1.0), (0.0, 1, 2.0), (2.0, 1, 3.0), (6.0, 1, 4.0)]  # the far frame joins the last bin


def test_the_border_mass_is_a_maps_attention_in_its_outermost_ring(monkeypatch):
    import torch

    monkeypatch.syspath_prepend(str(paths.RECORD))
    focus = _script("keypoint_focus")
    maps = torch.zeros(1, 3, 8, 8)
    maps[0, 0] = 1 / 64  # uniform: the ring's 28 pixels of 64
    maps[0, 1, 0, 5] = 1.0  # all of it on the top edge
    maps[0, 2, 3, 4] = 1.0  # all of it inside
    assert torch.allclose(torch.tensor(focus.border_mass(maps.flatten(2))), torch.tensor([[28 / 64, 1.0, 0.0]],
                                                                                      dtype=torch.float64))


def test_the_second_plate_lies_where_the_camera_sees_it_from_every_corner(monkeypatch):
    import numpy as np

    from tsnvae_lite.sim import Cell, CellConfig, GraspPose, scene

    monkeypatch.syspath_prepend(str(paths.RECORD))
    hub_label = _script("hub_label")
    kit, plated = hub_label.kit_label(), hub_label.plate_label()
    changed = np.flatnonzero((kit != plated).any(axis=(0, 2)))
    assert changed.min() == hub_label.SECOND_PLATE and changed.max() < hub_label.SECOND_PLATE + 60
    monkeypatch.setattr(scene, "hub_label_texture", hub_label.plate_label)
    with Cell(CellConfig()) as cell:
        corner = cell.socket_position[:2] + 0.0245  # the +X, +Y corner, where the kit's plate is out of view
        cell.reset(GraspPose(), start_xy=corner)
        assert hub_label.reach_profile.plate_pixels(cell.camera_image())[0] >= 5
    monkeypatch.setattr(scene, "hub_label_texture", hub_label.kit_label)
    with Cell(CellConfig()) as cell:
        cell.reset(GraspPose(), start_xy=corner)
        assert hub_label.reach_profile.plate_pixels(cell.camera_image())[0] == 0


def test_the_coloured_ports_give_each_tongue_its_own_colour_and_the_data_another_fingerprint(monkeypatch):
    import numpy as np

    from tsnvae_lite.sim import scene

    monkeypatch.syspath_prepend(str(paths.RECORD))
    hub_label = _script("hub_label")
    kit = scene.fingerprint()
    monkeypatch.setattr(scene, "build_model", scene.build_model)  # restored after the test, as use() changes them
    monkeypatch.setattr(scene, "fingerprint", scene.fingerprint)
    hub_label.use("ports")
    model = scene.build_model()
    tongues = model.geom_rgba[[i for i in range(model.ngeom)
                               if np.isclose(model.geom_size[i], [0.0009, 0.0055, 0.0001]).all()]]
    assert len(tongues) == 7 and len(np.unique(tongues.round(3), axis=0)) == 7
    assert not np.isclose(tongues, hub_label.TONGUE_RGBA).all(1).any() and scene.fingerprint() != kit


EXPERIMENTS = paths.DOCS / "experiments.md"
READING_MINUTES = 120  # the record reads in under this many minutes at 200 words a minute (a table's bars not counted)
DEPENDS = re.compile(r"^Depends on: (\S+) \(sha1 ([0-9a-f]{8})\)$", re.M)


def _entries(text: str) -> dict[str, str]:
    return {part.split("\n", 1)[0].strip(): part for part in re.split(r"^## ", text, flags=re.M)[1:]}


def _outdated(text: str) -> list[str]:
    """Each entry not marked stale whose quoted reference has changed since its figures were taken."""
    found = []
    for name, entry in _entries(text).items():
        for path, digest in DEPENDS.findall(entry):
            now = hashlib.sha1((paths.ROOT / path).read_bytes()).hexdigest()[:8]
            if now != digest and not re.search(r"^\*\*Status\.\*\* stale\b", entry, re.M):
                found.append(f"{name}: {path} is now sha1 {now}, not the {digest} it quotes; re-measure the entry "
                             f"(and write the new digest) or mark it **Status.** stale")
    return found


def test_every_entry_quotes_the_references_as_they_are_or_is_marked_stale():
    text = EXPERIMENTS.read_text()
    assert DEPENDS.search(text)
    malformed = [line for line in text.splitlines() if line.startswith("Depends on") and not DEPENDS.match(line)]
    assert not malformed, malformed
    missing = [path for path, _ in DEPENDS.findall(text) if not (paths.ROOT / path).is_file()]
    assert not missing, missing
    outdated = _outdated(text)
    assert not outdated, "\n".join(outdated)


def test_a_changed_reference_fails_its_entry_unless_marked_stale():
    now = hashlib.sha1((paths.DOCS / "results" / "table1.md").read_bytes()).hexdigest()[:8]
    entry = "## tolerance\n**Claim.** c\n**Status.** {}\nDepends on: docs/results/table1.md (sha1 {})\n"
    assert not _outdated(entry.format("record.", now))
    assert _outdated(entry.format("record.", "00000000"))[0].startswith("tolerance: docs/results/table1.md")
    assert not _outdated(entry.format("stale (re-measure).", "00000000"))


def test_every_entry_says_when_its_figures_were_measured():
    undated = [name for name, entry in _entries(EXPERIMENTS.read_text()).items()
               if not re.search(r"^\*\*Measured\.\*\* \d{4}-\d{2}-\d{2}, kit \d+\.\d+\.\d+\.$", entry, re.M)]
    assert not undated, undated


def test_the_record_reads_in_under_its_bound():
    words = [word for word in EXPERIMENTS.read_text().split() if re.search(r"\w", word)]  # a table's bars are not read
    minutes = len(words) / 200
    assert minutes < READING_MINUTES, (f"docs/experiments.md reads in {minutes:.0f} min at 200 words a minute, over "
                                       f"{READING_MINUTES}: cut repetition, or put inline figures in tables")
