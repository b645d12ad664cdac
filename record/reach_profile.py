"""docs/experiments.md#hub-plate: how the camera's reading fails at each edge of the training walks.

For each data seed it picks up the run ``record/ablation.py`` trains with the same ``--set`` and
``--steps``, and for each side of the workspace (+X, -X, +Y, -Y) bins the validation frames by how far
their true TCP lies past the training walks' farthest frame on that side (mm; negative: inside). Per bin
it prints the frames' count, their mean reading error along that axis, outward (negative: read short,
toward the centre), and, for the X sides, the mean count of label pixels in view: the hub's logo plate is
its one mark in the camera's view that does not repeat along X (``sim.scene.hub_label_texture``), and the ports
repeat 13.5 mm apart. A step in the error at 0 mm is a reading that stops where the training walks stopped.

    python record/reach_profile.py --data-seeds 21 23
    python record/reach_profile.py --data-seeds 21 23 --steps 2000

Prints ``name: value unit`` lines.
"""

from __future__ import annotations

import numpy as np

import ablation  # record/ is the script's folder, first on the path
from tsnvae_lite import latent_metrics

EDGES_MM = (-6.0, -4.0, -2.0, 0.0, 2.0, 4.0, 6.0)  # past the training walks' reach; frames further out join the last
SIDES = {"+X": (0, 1.0), "-X": (0, -1.0), "+Y": (1, 1.0), "-Y": (1, -1.0)}
PLATE_GREY = 170  # a pixel of the white logo plate: every channel above this (the wood's blue channel stays under 120)


def past_reach(frames: np.ndarray, training: np.ndarray, axis: int, sign: float) -> np.ndarray:
    """mm past the training positions' farthest along ``sign`` * ``axis`` of each frame (N, 2) m; negative inside."""
    return (sign * frames[:, axis] - (sign * training[:, axis]).max()) * 1e3


def profile(past_mm: np.ndarray, values: np.ndarray) -> list[tuple[float, int, float]]:
    """(bin's lower edge mm, frames, mean of ``values``) for each bin of EDGES_MM that holds a frame."""
    bins = np.digitize(past_mm, EDGES_MM)  # 0: deeper inside than the first edge, left out
    return [(EDGES_MM[b - 1], int((bins == b).sum()), float(values[bins == b].mean()))
            for b in range(1, len(EDGES_MM) + 1) if (bins == b).any()]


def plate_pixels(camera: np.ndarray) -> np.ndarray:
    """(N,) label-plate pixels in each frame (..., S, S, 3) uint8."""
    return (camera.reshape(-1, *camera.shape[-3:]).min(-1) > PLATE_GREY).sum((-1, -2))


def main() -> None:
    for name, model, train_data, val_data in ablation.probed_runs(__doc__.splitlines()[0]):
        evaluation = latent_metrics.evaluate(model, val_data)
        frames, training = evaluation.position.reshape(-1, 2), train_data.eval_position.reshape(-1, 2)
        error = (evaluation.reading - evaluation.position).reshape(-1, 2) * 1e3
        plate = plate_pixels(val_data.camera)
        centre = evaluation.insertion_true.mean(0)  # the walks start at the insertion positions
        print(f"{name} r: {evaluation.r[0]:.4f} / {evaluation.r[1]:.4f} X / Y, slope {evaluation.slope[0]:.3f} / "
              f"{evaluation.slope[1]:.3f}")
        for side, (axis, sign) in SIDES.items():
            past = past_reach(frames, training, axis, sign)
            rows = profile(past, sign * error[:, axis])
            plates = dict((low, mean) for low, _, mean in profile(past, plate)) if axis == 0 else {}
            reach = (sign * (sign * training[:, axis]).max() - centre[axis]) * 1e3
            print(f"{name} {side}: training walks reach {reach:+.1f} mm from the centre; outward error by mm past "
                  f"them: " + ", ".join(
                      f"{low:+g}: {mean:+.2f} mm ({count}" + (f", plate {plates[low]:.0f} px)" if plates else ")")
                      for low, count, mean in rows), flush=True)


if __name__ == "__main__":
    main()
