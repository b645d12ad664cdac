"""docs/experiments.md#camera-warp: how a TCP move changes the wrist camera's view, and which plane's
homography (``Cell.camera_motion``) predicts it best.

First the flow: the pixel motion of points on the plane ``MOTION_PLANE_DEPTH`` under the port's top for a
4 mm move along X and along Y, its mean and its spread over the view (a translation would move every
pixel alike). Then, over random moves within ±6 mm from random starts within ±12 mm of the insertion
position, the RMS difference (grey levels of 255, pixels 4 px off the robot and 6 px off the edges)
between the frame rendered after the move and the frame before it, warped by each plane's homography,
by the best translation (half-pixel grid within ±6 px), or left as it was.

    python record/camera_warp.py [--moves 12] [--seed 5]

Prints ``name: value unit`` lines.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from tsnvae_lite.models.base import through_homographies
from tsnvae_lite.sim import Cell, GraspPose
from tsnvae_lite.sim.camera import plane_motion
from tsnvae_lite.sim.cell import MOTION_PLANE_DEPTH

DEPTHS = (0.0, 0.005, 0.01, 0.015, 0.02)  # m under the port's top
SHIFTS = np.array([[[1, 0, du / 2], [0, 1, dv / 2], [0, 0, 1.0]] for du in range(-12, 13) for dv in range(-12, 13)])


def warped(image: np.ndarray, homographies: np.ndarray) -> np.ndarray:
    """``image`` (S, S, 3) through each of ``homographies`` (N, 3, 3)."""
    batch = torch.as_tensor(image).permute(2, 0, 1)[None].expand(len(homographies), -1, -1, -1)
    return through_homographies(batch, torch.as_tensor(homographies)).permute(0, 2, 3, 1).numpy()


def rms(images: np.ndarray, target: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """(N,) grey levels: each of ``images`` (N, S, S, 3) against ``target``, over the pixels ``keep`` marks."""
    return np.sqrt(((images - target) ** 2)[:, keep].mean((1, 2)))


def flow(cell: Cell, motion: np.ndarray, move: np.ndarray) -> np.ndarray:
    """(N, 2) px: how the move carries each pixel of the view that lies on the plane."""
    size = cell.config.camera_resolution
    pixels = np.stack([*np.meshgrid(np.arange(size) + 0.5, np.arange(size) + 0.5),
                       np.ones((size, size))]).reshape(3, -1)
    moved = (np.eye(3) - move[0] * motion[0] - move[1] * motion[1]) @ pixels
    return (moved[:2] / moved[2] - pixels[:2]).T


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--moves", type=int, default=12, help="random moves to judge the planes on")
    p.add_argument("--seed", type=int, default=5, help="seed of the starts and moves")
    args = p.parse_args()
    rng = np.random.default_rng(args.seed)
    with Cell() as cell:
        socket_height = cell.socket_position[2]
        motions = {depth: plane_motion(cell.model, cell.data, cell.config.camera_resolution, socket_height - depth)
                   for depth in DEPTHS}
        for axis, move in (("X", np.array([0.004, 0.0])), ("Y", np.array([0.0, 0.004]))):
            moved = flow(cell, motions[MOTION_PLANE_DEPTH], move)
            length = np.linalg.norm(moved, axis=1)
            print(f"flow of a 4 mm move along {axis}: mean ({moved[:, 0].mean():+.2f}, {moved[:, 1].mean():+.2f}) px, "
                  f"length {length.min():.2f} to {length.max():.2f} px over the view")
        errors: dict[str, list[float]] = {f"plane {depth * 1e3:g} mm under the port's top": [] for depth in DEPTHS}
        errors |= {"best translation": [], "no warp": []}
        insertion = cell.insertion_position()
        for _ in range(args.moves):
            start = insertion + rng.uniform(-0.012, 0.012, 2)
            move = rng.uniform(-0.006, 0.006, 2)
            cell.reset(GraspPose(), start)
            before = cell.camera_image().astype(np.float32)
            cell.reset(GraspPose(), start + move)
            after = cell.camera_image().astype(np.float32)
            robot = torch.as_tensor((before == 0).all(-1), dtype=torch.float32)[None, None]
            keep = torch.nn.functional.max_pool2d(robot, 9, stride=1, padding=4)[0, 0].numpy() == 0
            keep[:6], keep[-6:], keep[:, :6], keep[:, -6:] = False, False, False, False
            planes = np.stack([np.eye(3) - move[0] * m[0] - move[1] * m[1] for m in motions.values()] + [np.eye(3)])
            planes_error = rms(warped(before, planes), after, keep)
            for name, value in zip(list(errors)[:len(DEPTHS)] + ["no warp"], planes_error, strict=True):
                errors[name].append(float(value))
            errors["best translation"].append(float(rms(warped(before, SHIFTS), after, keep).min()))
    for name, values in errors.items():
        print(f"{name}: {np.mean(values):.2f} grey levels RMS over {args.moves} moves")


if __name__ == "__main__":
    main()
