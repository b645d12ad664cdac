"""docs/experiments.md#stratified-grasps and #tactile-encoder: 30 training grasps drawn independently
leave parts of the ±3 mm square out, and a read-out of the tactile block means then misses the grasps
there; a Latin hypercube (``GraspPose.stratified``) covers the square.

Two measurements:
- coverage: over ``--coverage-seeds`` draws of 30 grasps, the widest band along a square's edge that
  holds no grasp (mm), independent draws against the Latin hypercube;
- read-out: for each of ``--seeds``, 30 training grasps (either way) and 70 new uniform grasps, rendered
  by the cell's tactile sensor; the standardised 8 x 8 block means of the tactile image (what
  ``networks.PooledEncoder`` gives the tactile branch) fitted to the offsets by ridge regression, its
  penalty chosen by leave-one-out on the training grasps; the validation error, RMS and largest (mm).

    python record/stratified_grasps.py --seeds 0 1 2 3 4

Prints ``name: value unit`` lines.
"""

from __future__ import annotations

import argparse

import numpy as np

from tsnvae_lite.sim import Cell, CellConfig, GraspPose

OFFSET = CellConfig().grasp_offset  # m, ±3 mm
GRID = 8  # blocks a side, as PooledEncoder reads the tactile image
PENALTIES = np.logspace(-4, 3, 29)


def draw(rng: np.random.Generator, count: int, stratified: bool) -> list[GraspPose]:
    return (GraspPose.stratified(rng, OFFSET, count) if stratified
            else [GraspPose.sample(rng, OFFSET) for _ in range(count)])


def empty_edge_mm(grasps: list[GraspPose]) -> float:
    """The widest band along one of the square's four edges with no grasp in it (mm)."""
    xy = np.array([[g.offset_x, g.offset_y] for g in grasps])
    return float(max((xy.min(axis=0) + OFFSET).max(), (OFFSET - xy.max(axis=0)).max()) * 1e3)


def block_means(cell: Cell, grasps: list[GraspPose], noise_seed: tuple[int, ...]) -> np.ndarray:
    features = []
    for k, grasp in enumerate(grasps):
        cell.reset(grasp, noise_seed=(*noise_seed, k))  # the sensor's noise, new for every image
        image = cell.tactile_image().astype(float) / 255  # (S, S, 3)
        s = image.shape[0] // GRID
        features.append(image.reshape(GRID, s, GRID, s, -1).mean(axis=(1, 3)).ravel())
    return np.array(features)


def ridge(train_x: np.ndarray, train_y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Standardise, pick the penalty by leave-one-out, fit; returns (mean, scale, weights with intercept)."""
    mean, scale = train_x.mean(0), train_x.std(0).clip(1e-3)
    x = np.c_[(train_x - mean) / scale, np.ones(len(train_x))]
    best = None
    for penalty in PENALTIES:
        eye = np.eye(x.shape[1])
        eye[-1, -1] = 0  # the intercept is not penalised
        inverse = np.linalg.inv(x.T @ x + penalty * eye)
        hat = np.einsum("ij,jk,ik->i", x, inverse, x)
        loo = ((train_y - x @ inverse @ x.T @ train_y) / (1 - hat)[:, None]) ** 2
        if best is None or loo.mean() < best[0]:
            best = (loo.mean(), inverse @ x.T @ train_y)
    return mean, scale, best[1]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4], help="read-out seeds")
    p.add_argument("--coverage-seeds", type=int, default=1000, help="draws of 30 grasps for the coverage")
    args = p.parse_args()
    for stratified in (False, True):
        name = "stratified" if stratified else "independent"
        bands = [empty_edge_mm(draw(np.random.default_rng(s), 30, stratified)) for s in range(args.coverage_seeds)]
        print(f"{name} empty edge band: median {np.median(bands):.2f} mm, 90th percentile "
              f"{np.percentile(bands, 90):.2f} mm, largest {max(bands):.2f} mm")
    with Cell() as cell:
        for stratified in (False, True):
            name = "stratified" if stratified else "independent"
            rms, worst = [], []
            for seed in args.seeds:
                rng = np.random.default_rng(seed)
                train, val = draw(rng, 30, stratified), draw(rng, 70, False)
                mean, scale, weights = ridge(block_means(cell, train, (seed, 0)),
                                             np.array([[g.offset_x, g.offset_y] for g in train]))
                x = np.c_[(block_means(cell, val, (seed, 1)) - mean) / scale, np.ones(len(val))]
                error = (x @ weights - np.array([[g.offset_x, g.offset_y] for g in val])) * 1e3
                rms.append(np.sqrt((error ** 2).mean(0)))
                worst.append(np.abs(error).max())
                print(f"{name} seed {seed} read-out: RMS {rms[-1][0]:.3f} / {rms[-1][1]:.3f} mm X / Y, "
                      f"largest {worst[-1]:.3f} mm, empty edge band {empty_edge_mm(train):.2f} mm")
            print(f"{name} read-out mean over seeds: RMS {np.mean(rms, 0)[0]:.3f} / {np.mean(rms, 0)[1]:.3f} mm X / Y, "
                  f"largest {np.mean(worst):.3f} mm", flush=True)


if __name__ == "__main__":
    main()
