"""docs/experiments.md#camera-field: how much of the wrist camera's unmasked frame the textured board
fills at the workspace's +Y edge, for a square field of 42 (a square crop of the D435i's), 56 (the
kit's) and 66 degrees. Where the board shrinks, the hub's alike ports fill the frame and X turns
ambiguous.

For each field a cell is built with ``CellConfig.camera_field`` (its robot mask found again), the TCP at Y
= +25 mm from the socket and X from -25 to +25 mm; a segmentation render counts the board's pixels.

    python record/camera_field.py [FIELDS_DEG...]

Prints ``name: value unit`` lines.
"""

from __future__ import annotations

import sys

import numpy as np

from tsnvae_lite import gl
from tsnvae_lite.gl import mujoco
from tsnvae_lite.sim import Cell, CellConfig, GraspPose
from tsnvae_lite.sim.camera import WRIST_CAMERA, _scene_option

EDGE = 0.025  # m: the workspace's half width, CellConfig.workspace_half_width


def board_share(cell: Cell, renderer, board: int, mask: np.ndarray, start_xy: np.ndarray) -> float:
    cell.reset(GraspPose(), start_xy)
    renderer.update_scene(cell.data, WRIST_CAMERA, scene_option=_scene_option((0, 1, 2, 3)))
    ids, kinds = np.moveaxis(renderer.render(), -1, 0)
    board_pixels = (kinds == int(mujoco.mjtObj.mjOBJ_GEOM)) & (ids == board) & ~mask
    return float(board_pixels.sum() / (~mask).sum())


def main() -> None:
    fields = [float(v) for v in sys.argv[1:]] or [42.0, 56.0, 66.0]
    for field in fields:
        with Cell(CellConfig(camera_field=field)) as cell:
            board = mujoco.mj_name2id(cell.model, mujoco.mjtObj.mjOBJ_GEOM, "board")
            resolution = cell.config.camera_resolution
            renderer = gl.renderer(cell.model, resolution, resolution)
            renderer.enable_segmentation_rendering()
            try:
                mask = cell.robot_mask()
                shares = [board_share(cell, renderer, board, mask, cell.socket_position[:2] + [x, EDGE])
                          for x in np.linspace(-EDGE, EDGE, 5)]
            finally:
                renderer.close()
        print(f"field {field:g} deg board share at +25 mm Y: mean {np.mean(shares):.0%}, "
              f"least {min(shares):.0%} of the unmasked frame ({(~mask).mean():.0%} of the frame unmasked)")

if __name__ == "__main__":
    main()
