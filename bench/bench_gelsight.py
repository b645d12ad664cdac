"""Tactile images per second from the GelSight-type sensor model at its default 64x64 (CPU).

The model alone (batched, every step on, depth given), the analytic plug geometry it is tested with,
and the two together. The simulated cell's MuJoCo depth render is timed by the scene's own benchmark.
"""

import time

import numpy as np

from tsnvae_lite.sim import gelsight

BATCH = 256
REPEATS = 5


def best_rate(work, images: int) -> float:
    """Images per second of the fastest of REPEATS runs (after one warm-up)."""
    work()
    best = min(_timed(work) for _ in range(REPEATS))
    return images / best


def _timed(work) -> float:
    start = time.perf_counter()
    work()
    return time.perf_counter() - start


sensor = gelsight.TactileSensor()
rng = np.random.default_rng(0)
x, y = rng.uniform(-3, 3, (2, BATCH))  # in-hand offset, mm
tilt = rng.uniform(-4, 4, BATCH)  # deg
depth = gelsight.plug_depth(sensor.config, x, y, tilt)
size = "x".join(map(str, sensor.config.resolution))

rates = {
    f"gelsight_model_batched_{size}": best_rate(lambda: sensor.render(depth), BATCH),
    f"gelsight_model_single_{size}": best_rate(lambda: [sensor.render(d) for d in depth[:64]], 64),
    f"gelsight_plug_depth_batched_{size}": best_rate(lambda: gelsight.plug_depth(sensor.config, x, y, tilt), BATCH),
    f"gelsight_plug_depth_plus_model_batched_{size}": best_rate(lambda: sensor.plug(x, y, tilt), BATCH),
}
for name, rate in rates.items():
    print(f"{name}: {rate:.0f} images/s")
