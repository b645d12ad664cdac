"""Insertion is decided by contact physics: about 1 mm of error is the limit, as on the real cell."""

import numpy as np
import pytest

import tsnvae_lite  # noqa: F401
from tsnvae_lite.sim import Cell, GraspPose, InsertionConfig, InsertionSim, success_curve, yaw_curve
from tsnvae_lite.sim.insertion import yaw_catch_deg


@pytest.fixture(scope="module")
def sim():
    return InsertionSim()


def test_zero_offset_inserts(sim):
    result = sim.trial(np.zeros(2))
    assert result.success
    assert result.depth_mm >= sim.config.required_depth * 1000


@pytest.mark.parametrize("angle", np.linspace(0, 2 * np.pi, 8, endpoint=False))
def test_two_millimetres_fails_in_every_direction(sim, angle):
    result = sim.trial(0.002 * np.array([np.cos(angle), np.sin(angle)]))
    assert not result.success
    assert result.error_mm == pytest.approx(2.0)
    assert result.depth_mm < 0.5  # it stalls on the top face


@pytest.mark.parametrize("error", [(0.0007, 0.0), (0.0, 0.0007), (0.0005, -0.0005)])
def test_lead_in_catches_sub_millimetre_errors(sim, error):
    assert sim.trial(np.array(error)).success


def test_curve_falls_around_one_millimetre(sim):
    rows = success_curve([0.5, 1.0, 1.5], trials=12, seed=0, sim=sim)
    rates = [r["success_rate"] for r in rows]
    assert rates[0] == 1.0 and rates[2] == 0.0
    assert rates[0] >= rates[1] >= rates[2]


def test_cell_insert_from_the_arm_pose():
    cell = Cell()
    grasp = GraspPose(-0.002, 0.0015)
    cell.reset(grasp)
    assert cell.insert().success
    cell.reset(grasp, start_xy=cell.insertion_position() + [0.002, 0.0])
    result = cell.insert()
    assert not result.success
    assert result.error_mm == pytest.approx(2.0, abs=1e-3)


def test_insertion_curve_command_writes_json_and_png(tmp_path):
    import json

    from tsnvae_lite.cli import main

    out = tmp_path / "curve.json"
    assert main(["insertion-curve", "--offsets", "0,2", "--trials", "3", "--json", str(out)]) == 0
    rows = json.loads(out.read_text())
    assert [(r["offset_mm"], r["success_rate"]) for r in rows] == [(0.0, 1.0), (2.0, 0.0)]
    assert out.with_suffix(".png").stat().st_size > 1000
    assert main(["insertion-curve", "--offsets", "a,b"]) == 2


@pytest.mark.parametrize("offset", [0.012, 0.025, 0.035])
def test_a_plug_far_off_the_socket_lands_on_the_hub_not_beside_it(offset):
    # The top face spans the whole workspace: a plug 25 mm off must stall on it, not fall past it.
    result = InsertionSim().trial(np.array([offset, -offset / 2]))
    assert not result.success and abs(result.depth_mm) < 0.5


@pytest.fixture(scope="module")
def yaw_sim():
    return InsertionSim(InsertionConfig(yaw=True))


def test_the_square_model_is_the_papers_and_refuses_a_yaw(sim):
    assert [sim.model.joint(k).name for k in range(sim.model.njnt)] == ["x", "y", "z"]
    with pytest.raises(ValueError, match="holds the plug square"):
        sim.trial(np.zeros(2), np.radians(2))


@pytest.mark.parametrize("error", [(0.0, 0.0), (0.0007, 0.0), (0.002, 0.0)])
def test_a_yaw_free_plug_held_square_inserts_as_the_square_model(sim, yaw_sim, error):
    square, free = sim.trial(np.array(error)), yaw_sim.trial(np.array(error))
    assert free.success == square.success
    assert free.depth_mm == pytest.approx(square.depth_mm, abs=0.01)


@pytest.mark.parametrize("sign", [1, -1])
def test_the_chamfer_turns_a_small_yaw_in_and_a_large_one_stalls(yaw_sim, sign):
    catch = yaw_sim.config.yaw_catch_range  # corners at the chamfer's outer edge, ~9.5 deg
    inserted = yaw_sim.trial(np.zeros(2), sign * 0.7 * catch)
    assert inserted.success and inserted.yaw_error_deg == pytest.approx(sign * 0.7 * np.degrees(catch))
    assert not yaw_sim.trial(np.zeros(2), sign * 1.3 * catch).success


def test_a_yaw_error_narrows_the_positioning_catch(yaw_sim):
    error = np.array([0.0007, 0.0])  # inside the square catch range
    assert yaw_sim.trial(error).success and not yaw_sim.trial(error, np.radians(6)).success


def test_yaw_curve_falls_with_yaw_and_with_offset(yaw_sim):
    rows = yaw_curve([0, 5, 14], [0, 0.75], trials=6, seed=0, sim=yaw_sim)
    rate = {(r["offset_mm"], r["yaw_deg"]): r["success_rate"] for r in rows}
    assert rate[0, 0] == rate[0, 5] == 1.0 and rate[0, 14] == 0.0
    assert rate[0.75, 5] < rate[0, 5]
    assert yaw_catch_deg(rows) == 5 and yaw_catch_deg(rows, 0.75) == 0


@pytest.mark.parametrize("bad, message", [(95, "within ±90 deg"), (-3, "from 0 to 90 deg"), (float("nan"), "nan deg")])
def test_a_yaw_out_of_range_is_refused_with_the_limit(yaw_sim, bad, message):
    with pytest.raises(ValueError, match=message):
        yaw_curve([bad], [0], trials=1, sim=yaw_sim)


def test_insertion_curve_command_with_yaw_writes_the_grid(tmp_path, capsys):
    import json

    from tsnvae_lite.cli import main

    out = tmp_path / "yaw.json"
    assert main(["insertion-curve", "--offsets", "0", "--yaw-offsets", "0,14", "--trials", "2",
                 "--json", str(out)]) == 0
    rows = json.loads(out.read_text())
    assert [(r["yaw_deg"], r["success_rate"]) for r in rows] == [(0.0, 1.0), (14.0, 0.0)]
    assert "every trial inserted up to 0 deg" in capsys.readouterr().out
    assert out.with_suffix(".png").stat().st_size > 1000
    assert main(["insertion-curve", "--offsets", "0", "--yaw-offsets", "95"]) == 2
