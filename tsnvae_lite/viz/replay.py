"""Replays in meshcat: a data-collection walk, or any trajectory of the arm, with a ghost plug.

The ghost is a translucent blue copy of the plug placed where a model *believes* the plug is:
the paper's "explainable" latent, made visible. Its offset from the real plug is the estimate's
error, drawn to scale.
"""

from __future__ import annotations

import numpy as np

from tsnvae_lite.data import Dataset
from tsnvae_lite.sim import Cell, GraspPose
from tsnvae_lite.viz.cell_view import CellView


def trajectory(cell: Cell, grasp: GraspPose, positions: np.ndarray, period: float,
               estimated: np.ndarray | None = None, live: bool = False) -> CellView:
    """An animation of the arm through ``positions`` (T, D) TCP poses (:meth:`Cell.tcp_pose`: XY in m, and
    yaw in rad in the full-pose cell), one frame every ``period`` s.

    ``estimated`` (T, D), if given, is where a model places the TCP at each frame; the ghost
    plug is drawn that far from the real one in X and Y.
    """
    positions = np.asarray(positions, float)
    d = len(cell.tcp_pose())
    if positions.ndim != 2 or positions.shape[1] != d or len(positions) == 0:
        raise ValueError(f"positions has shape {positions.shape}; expected (frames, {d}) TCP poses (XY in metres"
                         f"{', yaw in radians' if d == 3 else ''}).")
    if estimated is not None and np.shape(estimated) != positions.shape:
        raise ValueError(f"estimated has shape {np.shape(estimated)}; expected {positions.shape}, one pose a frame.")

    def state_at(i: int):
        cell.reset(grasp, positions[i])
        return cell.data

    view = CellView(cell.model, state_at(0), live=live)
    offsets = None
    if estimated is not None:
        offsets = np.zeros((len(positions), 3))
        offsets[:, :2] = (np.asarray(estimated, float) - positions)[:, :2]
    view.animate(len(positions), state_at, fps=1 / period, ghost_offsets=offsets)
    return view


def episode(dataset: Dataset, index: int, estimated: np.ndarray | None = None,
            cell: Cell | None = None, live: bool = False) -> CellView:
    """Replay episode ``index`` of a data file as it was collected (its grasp, its walk)."""
    if not 0 <= index < dataset.episodes:
        raise IndexError(f"episode {index} does not exist: the file has episodes 0 to {dataset.episodes - 1}.")
    config = dataset.cell_config()
    cell = cell or Cell(config)
    row = dataset.eval_grasp[index]
    grasp = GraspPose(row[0], row[1], row[3] if len(row) == 4 else 0.0)  # (offset_x, offset_y, tilt[, yaw])
    return trajectory(cell, grasp, dataset.eval_position[index], config.collect_period, estimated, live)

