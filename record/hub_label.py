"""docs/experiments.md#coverage, #hub-plate: the kit's ts-nvae in a scene whose hub holds more that does not
repeat along X.

The hub's ports repeat along X, and its one mark in view that does not, the logo plate at its -X end,
leaves the camera's view once the TCP is past +12 to +18 mm in X. ``--label`` changes the scene while the script runs
(not the kit's): ``colour``, bold blocks of seven colours and random widths along the label's whole
length; ``plate``, a second plate with a red inset, 23 mm on the -X side of the target port, where the
camera sees it from every corner of the workspace; ``ports``, each port's tongue in a colour of its own,
so that no two ports look alike. It prints the plate pixels in view over the workspace, then
``record/coverage.py`` and ``record/reach_profile.py`` measure the runs. Data and runs are kept apart from
the kit's (``--out``, default runs/record-hub-LABEL): they are another scene's.

    python record/hub_label.py --label colour --data-seeds 1 2 --threads 1
    python record/hub_label.py --label plate --data-seeds 21 23 --threads 1

Prints ``name: value unit`` lines.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

import coverage  # record/ is the script's folder, first on the path
import reach_profile
from tsnvae_lite import paths
from tsnvae_lite.sim import Cell, CellConfig, GraspPose, scene

COLOURS = [(220, 60, 50), (240, 200, 40), (60, 180, 80), (230, 230, 230), (200, 80, 200), (60, 200, 220),
           (250, 140, 40)]
SECOND_PLATE = 150  # texel column of the second plate's -X edge (of 512 over the hub's 112 mm): 23 mm from the target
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


def plate_label(width: int = 512, height: int = 160, seed: int = scene.TEXTURE_SEED + 1) -> np.ndarray:
    """The kit's label with a second white plate, its inset red so the two plates differ."""
    image = kit_label(width, height, seed)
    x = SECOND_PLATE * width // 512
    image[int(height * 0.70):int(height * 0.90), x:x + 60 * width // 512] = (230, 230, 235)
    image[int(height * 0.74):int(height * 0.86), x + 30 * width // 512:x + 52 * width // 512] = (200, 60, 40)
    return image


TONGUE_RGBA = (0.12, 0.25, 0.75, 1.0)  # assets/cell.xml: the tongue inside each port, all alike
kit_build, kit_fingerprint = scene.build_model, scene.fingerprint


def coloured_ports():
    """The kit's cell with the seven tongues in seven colours, from the hub's -X end."""
    model = kit_build()
    tongues = np.flatnonzero(np.all(np.isclose(model.geom_rgba, TONGUE_RGBA), axis=1))
    colours = [c for c in COLOURS if min(c) <= reach_profile.PLATE_GREY] + [(90, 60, 230)]  # none reads as the plate
    for geom, colour in zip(tongues[np.argsort(model.geom_pos[tongues, 0])], colours, strict=True):
        model.geom_rgba[geom] = (*np.divide(colour, 255), 1.0)
    return model


def use(label: str) -> None:
    """Put ``label``'s scene in place of the kit's, for the cell and for the data files' fingerprint."""
    if label == "ports":
        scene.build_model = coloured_ports
        scene.fingerprint = lambda: kit_fingerprint() + "-coloured-ports"  # what the geoms' colours change
    else:
        scene.hub_label_texture = {"colour": coloured_label, "plate": plate_label}[label]


LABELS = ("colour", "plate", "ports")


def plate_in_view() -> None:
    """Prints the plate pixels the wrist camera sees with the TCP over a 9 x 3 grid of the workspace."""
    xs, ys = np.linspace(-0.0245, 0.0245, 9), (-0.0245, 0.0, 0.0245)  # m from the target, inside the ±25 mm box
    with Cell(CellConfig()) as cell:
        centre = cell.socket_position[:2].copy()
        for y in ys:
            counts = []
            for x in xs:
                cell.reset(GraspPose(), start_xy=centre + [x, y])
                counts.append(int(reach_profile.plate_pixels(cell.camera_image())[0]))
            print(f"plate pixels in view at Y {y * 1e3:+.1f} mm, X {xs[0] * 1e3:+.1f} to {xs[-1] * 1e3:+.1f} mm: "
                  + " ".join(map(str, counts)) + " px")


if __name__ == "__main__":
    choice = argparse.ArgumentParser(add_help=False)
    choice.add_argument("--label", choices=LABELS, required=True)
    known, rest = choice.parse_known_args()
    plate_in_view()  # the kit's label first
    use(known.label)  # build_model and the scene's fingerprint read it from the module
    plate_in_view()
    sys.argv = [sys.argv[0], *rest]
    if "--out" not in rest:
        sys.argv += ["--out", str(paths.ROOT / "runs" / ("record-hub-label" if known.label == "colour" else
                                                        f"record-hub-{known.label}"))]
    coverage.main()
    reach_profile.main()  # the same runs, picked up
