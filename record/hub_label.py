"""docs/experiments.md#coverage: the kit's ts-nvae in a scene whose hub label does not repeat along X.

The hub's ports repeat along X, so beyond the training walks X is read from the hub's ends, which leave
the unmasked view at the far corners. Here the label gains bold blocks of seven colours and random
widths along the hub's whole length (the scene changed while the script runs, not the kit's), and
``record/coverage.py`` measures the runs. Its data and runs are kept apart from the kit's
(``--out``, default runs/record-hub-label): they are another scene's.

    python record/hub_label.py --data-seeds 1 2 --threads 1

Prints ``name: value unit`` lines.
"""

from __future__ import annotations

import sys

import numpy as np

import coverage  # record/ is the script's folder, first on the path
from tsnvae_lite import paths
from tsnvae_lite.sim import scene

COLOURS = [(220, 60, 50), (240, 200, 40), (60, 180, 80), (230, 230, 230), (200, 80, 200), (60, 200, 220), (250, 140, 40)]
kit_label = scene.hub_label_texture


def coloured_label(width: int = 512, height: int = 160, seed: int = scene.TEXTURE_SEED + 1) -> np.ndarray:
    """The kit's label with a strip of colour blocks along its top fifth (seen on the hub's top and front)."""
    image = kit_label(width, height, seed)
    rng = np.random.default_rng(99)
    x, block = 0, 0
    while x < width:
        w = int(rng.integers(20, 60))
        image[int(height * 0.05):int(height * 0.25), x:x + w] = COLOURS[block % len(COLOURS)]
        x += w + int(rng.integers(8, 30))
        block += 1
    return image


if __name__ == "__main__":
    scene.hub_label_texture = coloured_label  # build_model and the scene's fingerprint read it from here
    if "--out" not in sys.argv:
        sys.argv += ["--out", str(paths.ROOT / "runs" / "record-hub-label")]
    coverage.main()
