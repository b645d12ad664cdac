"""docs/experiments.md#full-pose: what limits the full-pose insertion position read from the tactile image.

On a finished ``reproduce --pose`` folder's data (30 training grasps, 70 validation ones) it prints how far
the insertion TCP's X and Y are from an affine map of the grasp's offsets, in the latent's (world) frame
and in the hand's (the insertion yaw turned back: the plug turns with the hand), and the validation RMS
error of a ridge read-out of the tactile image's 8 x 8 block means (what the tactile branch reads;
``record/stratified_grasps.py``'s ridge) fitted on the training grasps with the true pose: X and Y read
directly, and in the hand's frame turned by the yaw read (and by the true yaw). A diagnosis only.
``--grasps N ...`` renders N new training grasps (stratified as ``collect`` draws them) and 70 validation
ones, and reads out from each N, from the tactile image and from the gel's noiseless depth (a perfect
inversion of the shading): how far more grasps, or a better sensor model's inverse, would take it. It
also reads the grasp's own offsets and yaw (the hand's frame) from the block means and from
CFIL+Template's match over the expert's prints at known yaws (``cfil.demonstrate``'s bank): how well
a shift-equivariant reading, given labelled prints, finds what the block means do not; and from the
block means of the training prints moved along the gel by up to ``--shifts`` px, each with its Y offset
moved as far (the scale from the plain template's match at ±1 mm): how far such moved copies stand in for
more grasps.

    python record/pose_readout.py results [--grasps 30 100 300] [--shifts 2]

Prints ``name: value unit`` lines.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from stratified_grasps import ridge  # record/ is the script's folder, first on the path
from tsnvae_lite import data
from tsnvae_lite.baselines import cfil
from tsnvae_lite.baselines.tactile_pose import TemplateMatcher
from tsnvae_lite.models.networks import PooledEncoder
from tsnvae_lite.sim import Cell, CellConfig, GraspPose


def turn(yaw: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """R(yaw) @ xy for each row: yaw (N,), xy (N, 2)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([c * xy[:, 0] - s * xy[:, 1], s * xy[:, 0] + c * xy[:, 1]], 1)


def block_means_of(images: np.ndarray) -> np.ndarray:
    """The tactile branch's block means of (N, S, S, C) images, before its standardisation."""
    tensor = torch.as_tensor(images).permute(0, 3, 1, 2).double()
    return PooledEncoder(tensor.shape[1], tensor.shape[-1]).double().net(tensor).numpy()


def block_means(tactile: np.ndarray) -> np.ndarray:
    """Of (N, S, S, 3) uint8 tactile images, in [0, 1]."""
    return block_means_of(tactile.astype(float) / 255)


def rms_mm(error: np.ndarray) -> str:
    x, y = np.sqrt((error ** 2).mean(0)) * 1e3
    return f"{x:.3f} / {y:.3f} mm X / Y"


def rendered(cell: Cell, count: int, seed: int, matcher: TemplateMatcher) -> dict[str, np.ndarray]:
    """Of ``count`` new full-pose grasps from ``seed``: their tactile images and the gel's depth (noiseless:
    what a perfect inversion of the shading would give), the insertion poses, the grasps (offsets and yaw)
    and ``matcher``'s read of each image."""
    config = cell.config
    grasps = GraspPose.stratified(np.random.default_rng(seed), config.grasp_offset, count, config.grasp_yaw)
    images, depths, poses = [], [], []
    for k, grasp in enumerate(grasps):
        cell.reset(grasp, noise_seed=(seed, k))  # the sensor's noise, new for every image
        images.append(cell.tactile_image())
        depths.append(cell.gel_depth()[None, ..., None])
        poses.append(cell.insertion_position())
    return {"tactile image": np.array(images), "gel depth": block_means_of(np.concatenate(depths)),
            "poses": np.array(poses), "grasps": np.array([[g.offset_x, g.offset_y, g.yaw] for g in grasps]),
            "matched": np.array([matcher.pose(image) for image in images])}


def moved_prints(images: np.ndarray, background: np.ndarray, grasps: np.ndarray, shifts_px: range,
                 m_per_px: float) -> tuple[np.ndarray, np.ndarray]:
    """Each print moved along the gel's columns by each shift (the image less the no-contact frame moved,
    the no-contact frame where it leaves), its grasp's Y offset moved by as much: more training grasps."""
    prints = images.astype(float) - background
    moved_images, moved_grasps = [], []
    for shift in shifts_px:
        moved = np.roll(prints, shift, axis=2)
        if shift > 0:
            moved[:, :, :shift] = 0
        elif shift < 0:
            moved[:, :, shift:] = 0
        moved_images.append((moved + background).clip(0, 255))
        moved_grasps.append(grasps + [0.0, shift * m_per_px, 0.0])
    return np.concatenate(moved_images), np.concatenate(moved_grasps)


def read_grasps(count: int, sources: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]], truth_v: np.ndarray) -> None:
    """Each source's (training features, their grasps, validation features) ridge read-out of the offsets
    and the yaw, one axis at a time: validation RMS."""
    for source, (train_x, truth, val_x) in sources.items():
        error = []
        for axis in range(3):
            mean, scale, weights = ridge(train_x, truth[:, axis:axis + 1])
            read = (np.c_[(val_x - mean) / scale, np.ones(len(val_x))] @ weights)[:, 0]
            error.append(np.sqrt(((read - truth_v[:, axis]) ** 2).mean()))
        print(f"readout of the grasp from {count} rendered grasps' {source}: {error[0] * 1e3:.3f} / "
              f"{error[1] * 1e3:.3f} mm offset X / Y, {np.degrees(error[2]):.2f} deg yaw", flush=True)


def column_scale(cell: Cell, matcher: TemplateMatcher) -> float:
    """m of the grasp's Y offset per column the print moves, from the plain template's match at ±1 mm."""
    columns = []
    for offset in (-1e-3, 1e-3):
        cell.reset(GraspPose(0.0, offset))
        columns.append(matcher.match(cell.tactile_image())[1])
    return 2e-3 / (columns[1] - columns[0])


def more_grasps(counts: list[int], shifts_px: int) -> None:
    with Cell(CellConfig.full_pose()) as cell:
        expert = cfil.demonstrate(cell)
        matcher = TemplateMatcher(expert.tactile, expert.background, bank=(expert.bank_yaws, expert.bank))
        m_per_px = column_scale(cell, TemplateMatcher(expert.tactile, expert.background))
        print(f"the print moves one column for {m_per_px * 1e3:.3f} mm of the grasp's Y offset")
        val = rendered(cell, 70, 1, matcher)
        val_means = block_means(val["tactile image"])
        centre = val["poses"][:, :2].mean(0)
        for count in counts:
            train = rendered(cell, count, 100 + count, matcher)
            means = block_means(train["tactile image"])
            moved_images, moved_grasps = moved_prints(train["tactile image"], expert.background, train["grasps"],
                                                      range(-shifts_px, shifts_px + 1), m_per_px)
            read_grasps(count, {"block means": (means, train["grasps"], val_means),
                                f"block means, the prints moved up to {shifts_px} px": (block_means(moved_images),
                                                                                       moved_grasps, val_means),
                                "yaw-bank template": (train["matched"], train["grasps"], val["matched"])},
                        val["grasps"])
            for source, features, features_v in (("tactile image", means, val_means),
                                                 ("gel depth", train["gel depth"], val["gel depth"])):
                for what, target, truth in (("XY", train["poses"][:, :2] - centre, val["poses"][:, :2] - centre),
                                            ("yaw", train["poses"][:, 2:], val["poses"][:, 2:])):
                    mean, scale, weights = ridge(features, target)
                    error = np.c_[(features_v - mean) / scale, np.ones(len(truth))] @ weights - truth
                    shown = rms_mm(error) if what == "XY" else f"{np.degrees(np.sqrt((error ** 2).mean())):.2f} deg"
                    print(f"readout from {count} rendered grasps' {source}, {what}: {shown}", flush=True)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("results", help="a finished `reproduce --pose` output folder")
    p.add_argument("--grasps", type=int, nargs="*", default=[], help="also read out from this many rendered grasps")
    p.add_argument("--shifts", type=int, default=2, help="px: move the rendered training prints by up to this")
    args = p.parse_args()
    folder = Path(args.results) / "pose" / "data"
    training, validation = data.load(folder / "train.npz"), data.load(folder / "val.npz")
    centre = training.eval_insertion_position[:, :2].mean(0)
    for name, d in (("training", training), ("validation", validation)):
        xy, yaw = d.eval_insertion_position[:, :2] - centre, d.eval_insertion_position[:, 2]
        offsets = np.c_[d.eval_grasp[:, :2], np.ones(d.episodes)]
        for frame, target in (("latent's", xy), ("hand's", turn(-yaw, xy))):
            fitted = offsets @ np.linalg.lstsq(offsets, target, rcond=None)[0]
            print(f"{name} insertion XY off an affine map of the offsets, in the {frame} frame: "
                  f"{rms_mm(target - fitted)}")
    features = block_means(training.tactile)
    xy_t, yaw_t = training.eval_insertion_position[:, :2] - centre, training.eval_insertion_position[:, 2]
    xy_v, yaw_v = validation.eval_insertion_position[:, :2] - centre, validation.eval_insertion_position[:, 2]

    def read(target: np.ndarray) -> np.ndarray:
        mean, scale, weights = ridge(features, target)
        return np.c_[(block_means(validation.tactile) - mean) / scale, np.ones(validation.episodes)] @ weights
    yaw, hand = read(yaw_t[:, None])[:, 0], read(turn(-yaw_t, xy_t))  # one penalty a target: metres and radians
    print(f"readout yaw: {np.degrees(np.sqrt(((yaw - yaw_v) ** 2).mean())):.2f} deg")
    print(f"readout XY direct: {rms_mm(read(xy_t) - xy_v)}")
    print(f"readout XY in the hand's frame, turned by the yaw read: {rms_mm(turn(yaw, hand) - xy_v)}")
    print(f"readout XY in the hand's frame, turned by the true yaw: {rms_mm(turn(yaw_v, hand) - xy_v)}")
    more_grasps(args.grasps, args.shifts)


if __name__ == "__main__":
    main()
