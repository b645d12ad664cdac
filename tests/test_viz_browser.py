"""The cell's static view in a real browser: are the robot, the hub and the plug drawn where they project?

For each object the page is shot twice, once as is and once with that object hidden. The pixels
that change must lie around the object's projected position and carry the object's colours.
Skips without Chromium on a student's machine; under CI (CI=true) a missing Chromium fails.
"""

import os

import numpy as np
import pytest

import tsnvae_lite  # noqa: F401
from tsnvae_lite.gl import mujoco
from tsnvae_lite.sim import Cell, GraspPose
from tsnvae_lite.viz import CellView, browser, mirror

WIDTH, HEIGHT = 800, 600

if browser.find_chromium() is None:
    if os.environ.get("CI"):
        pytest.fail(f"CI must run the browser check, but Chromium is missing: {browser.INSTALL}", pytrace=False)
    pytest.skip(f"no Chromium on this machine ({browser.INSTALL})", allow_module_level=True)


@pytest.fixture(scope="module")
def view(tmp_path_factory):
    cell = Cell()
    cell.reset(GraspPose(0.001, -0.002))
    view = CellView(cell.model, cell.data)
    # A black sky, so no object can pass for the background.
    view.vis["/Background"].set_property("top_color", [0, 0, 0])
    view.vis["/Background"].set_property("bottom_color", [0, 0, 0])
    folder = tmp_path_factory.mktemp("view")
    full = browser.screenshot(view.save(folder / "full.html"), WIDTH, HEIGHT).astype(int)
    return cell, view, folder, full


def _chroma(rgb: np.ndarray) -> np.ndarray:
    rgb = np.asarray(rgb, float).reshape(-1, 3)
    return rgb / np.maximum(rgb.sum(axis=1, keepdims=True), 1e-6)


def _object_colours(view: CellView, views: list[mirror.GeomView]) -> np.ndarray:
    colours = []
    for v in views:
        material = view.model.geom_matid[v.geom]
        tex = view.model.mat_texid[material, mujoco.mjtTextureRole.mjTEXROLE_RGB] if material >= 0 else -1
        if tex >= 0:
            h, w, c = view.model.tex_height[tex], view.model.tex_width[tex], view.model.tex_nchannel[tex]
            start = view.model.tex_adr[tex]
            pixels = view.model.tex_data[start:start + h * w * c].reshape(-1, c)[::97, :3] / 255
            colours.extend(pixels)
        else:
            colours.append(view.mirror.rgba(v.geom)[:3])
    return np.array(colours)


# The plug is 12 mm long, a few pixels in the whole cell's view: it is checked in a close-up.
@pytest.mark.parametrize("body, window, close_up", [("base", 120, None), ("hub", 40, None), ("plug", 60, 0.15)])
def test_object_is_drawn_where_it_projects_in_its_colours(view, body, window, close_up):
    cell, cell_view, folder, full = view
    views = cell_view.mirror.geoms_of_body(mujoco.mj_name2id(cell.model, mujoco.mjtObj.mjOBJ_BODY, body))
    if body == "base":  # the arm alone: the gripper and plug have their own checks
        gripper = mujoco.mj_name2id(cell.model, mujoco.mjtObj.mjOBJ_BODY, "flange")
        views = [v for v in views if v not in cell_view.mirror.geoms_of_body(gripper)]
    assert views, f"{body}: none of its geoms is in the view"
    centre = np.mean([cell.data.geom_xpos[v.geom] for v in views], axis=0)
    target, eye = cell_view.target, cell_view.eye
    if close_up:
        target, eye = centre, centre + close_up * (cell_view.eye - cell_view.target) / np.linalg.norm(
            cell_view.eye - cell_view.target)
        mirror.look_at(cell_view.vis, target, eye, cell_view.fov_deg)
        full = browser.screenshot(cell_view.save(folder / f"close_{body}.html"), WIDTH, HEIGHT).astype(int)
    for v in views:
        cell_view.vis[v.path].set_property("visible", False)
    hidden = browser.screenshot(cell_view.save(folder / f"without_{body}.html"), WIDTH, HEIGHT).astype(int)
    for v in views:
        cell_view.vis[v.path].set_property("visible", True)
    mirror.look_at(cell_view.vis, cell_view.target, cell_view.eye, cell_view.fov_deg)

    changed = np.abs(full - hidden).sum(axis=-1) > 30
    u, v = mirror.project(centre, target, eye, cell_view.fov_deg, WIDTH, HEIGHT)[0]
    rows = slice(max(int(v) - window, 0), int(v) + window)
    cols = slice(max(int(u) - window, 0), int(u) + window)
    near = changed[rows, cols]
    assert near.sum() >= 0.05 * near.size, (f"{body}: only {near.sum()} pixels drawn near its projection "
                                            f"({u:.0f}, {v:.0f})")
    assert changed.sum() - near.sum() <= near.sum(), f"{body}: drawn mostly away from where it projects"

    drawn = _chroma(full[rows, cols][near])
    expected = _chroma(_object_colours(cell_view, views))
    nearest = np.min(np.linalg.norm(drawn[:, None] - expected[None], axis=-1), axis=1)
    assert np.mean(nearest < 0.06) > 0.8, f"{body}: the drawn pixels do not carry its colours"
