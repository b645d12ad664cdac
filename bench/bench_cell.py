"""Speed of the simulated cell: camera frames/s, control steps/s, insertion and collection time.

Prints ``name: value unit`` lines. Targets: camera >= 500 frames/s at 64x64, the paper's
30 x 20 dataset at 64x64 in under 30 s.
"""

from __future__ import annotations

import time

import numpy as np

import tsnvae_lite  # noqa: F401  (headless GL before mujoco)
from tsnvae_lite import data
from tsnvae_lite.sim import Cell, CellConfig, GraspPose


def rate(fn, seconds: float = 1.0) -> float:
    fn()  # warm up
    count, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        fn()
        count += 1
    return count / (time.perf_counter() - start)


def main() -> None:
    start = time.perf_counter()
    cell = Cell(CellConfig())
    print(f"cell_build: {time.perf_counter() - start:.3f} s")
    cell.reset(GraspPose(0.001, -0.002))
    print(f"camera_fps_64: {rate(cell.camera_image):.0f} frames/s")
    print(f"gel_depth_fps_64: {rate(cell.gel_depth):.0f} frames/s")
    print(f"tactile_fps_64_one_at_a_time: {rate(cell.tactile_image):.0f} images/s (depth render + GelSight model)")

    def batch_of_256() -> None:  # render the depths, then run the model on the whole batch
        cell.sensor.render(np.stack([cell.gel_depth() for _ in range(256)]), cell.gel_surface_distance)

    print(f"tactile_fps_64_batched: {256 * rate(batch_of_256, 2.0):.0f} images/s (depth render + GelSight model)")
    for resolution in (128, 224):
        big = Cell(CellConfig(camera_resolution=resolution))
        print(f"camera_fps_{resolution}: {rate(big.camera_image):.0f} frames/s")
        big.close()
    sign = [1.0]

    def back_and_forth(period: float):
        def step() -> None:  # alternate +X and -X so the walk never leaves the workspace
            sign[0] = -sign[0]
            cell.step([sign[0] * 0.01, 0.0], period)
        return step

    print(f"control_step_0.05s: {1000 / rate(back_and_forth(cell.config.control_period)):.3f} ms")
    print(f"collect_step_0.5s: {1000 / rate(back_and_forth(cell.config.collect_period)):.3f} ms")
    print(f"insertion_trial: {1000 / rate(cell.insert):.2f} ms")
    start = time.perf_counter()
    data.collect(CellConfig(), progress=False)
    print(f"collect_30x20_64px: {time.perf_counter() - start:.2f} s")


if __name__ == "__main__":
    main()
