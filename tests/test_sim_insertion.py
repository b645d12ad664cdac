"""Insertion is decided by contact physics: about 1 mm of error is the limit, as on the real cell."""

import numpy as np
import pytest

import tsnvae_lite  # noqa: F401
from tsnvae_lite.sim import Cell, GraspPose, InsertionSim, success_curve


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
