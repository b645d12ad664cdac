"""docs/experiments.md#warp-anchor: whether the far frames read short because of what the warp cannot show.

For each data seed it picks up the run ``record/ablation.py`` trains with the same ``--set`` changes (a run
with ``model.camera_warp``, the kit's default), and for every validation frame over 5 mm from the training data
it makes the frame the warp would have made: the nearest training frame through the view's homography of the move
between the two TCP positions (``Cell.camera_motion``, as ``TSNVAE.warped_sequences`` moves a walk). It prints
the reading error (mm) of the real far frames and of those made ones, RMS and its mean away from the
training frames' centre (negative: read short), and how far the made frames' pixels are from the real ones.
If the made frames read right and the real ones short, the far frames fail on what a plane's homography
does not carry (the hub's height, the view's edges); if both read short, on the warp's reach.

    python record/far_frames.py --data-seeds 13 14

Prints ``name: value unit`` lines.
"""

from __future__ import annotations

import numpy as np
import torch

import ablation  # record/ is the script's folder, first on the path
import coverage
from tsnvae_lite import latent_metrics, models
from tsnvae_lite.models import networks


def readings(model, evaluation: latent_metrics.Evaluation, images: torch.Tensor) -> np.ndarray:
    """(N, 2) m: E[q(x|I)] of images (N, 3, S, S), taken back to the robot's frame through the fitted lines."""
    latent = networks.in_chunks(lambda chunk: model.camera_posterior_of(torch.as_tensor(chunk))[0], images)
    return (model.to_metres(latent.double().numpy()) - np.asarray(evaluation.intercept)) / np.asarray(evaluation.slope)


def main() -> None:
    p = ablation.parser(__doc__.splitlines()[0])
    p.add_argument("--set", action="append", default=[], metavar="CONFIG.FIELD=VALUE",
                   help="the run's change (repeatable)")
    args = p.parse_args()
    changes = ablation.parse_changes(args.set)
    if not models.variant("ts-nvae", **changes["model"]).camera_warp:
        raise SystemExit("far_frames.py needs a run trained with the warp: leave out --set model.camera_warp=0 "
                         "(the kit's default, 0.006 m).")
    torch.set_num_threads(max(args.threads, 1))
    for name, model, train_data, val_data in ablation.kept_runs(args, changes):
        evaluation = latent_metrics.evaluate(model, val_data)
        train_positions, val_positions = (d.eval_position.reshape(-1, 2) for d in (train_data, val_data))
        distance = np.sqrt(((val_positions[:, None, :] - train_positions[None, :, :]) ** 2).sum(-1))  # m
        far = np.flatnonzero(distance.min(1) * 1e3 >= coverage.BANDS_MM[-2])
        nearest = distance[far].argmin(1)
        move = val_positions[far] - train_positions[nearest]  # m, TCP move from the nearest training frame
        real = model.camera_tensor(val_data.camera.reshape(-1, *val_data.camera.shape[-3:])[far])
        source = model.camera_tensor(train_data.camera.reshape(-1, *train_data.camera.shape[-3:])[nearest])
        made = model.warped_sequences(source[:, None], torch.as_tensor(move))[:, 0]  # one-frame walks
        keep = model.camera_keep.bool()
        outward = np.sign(val_positions[far] - train_positions.mean(0))
        print(f"{name} far frames: {len(far)}, move from the nearest training frame "
              f"{np.abs(move).mean(0)[0] * 1e3:.1f} / {np.abs(move).mean(0)[1] * 1e3:.1f} mm X / Y on average, "
              f"largest {np.abs(move).max() * 1e3:.1f} mm")
        for label, images in (("real", real), ("made", made), ("nearest, not moved", source)):
            error = (readings(model, evaluation, images) - val_positions[far]) * 1e3
            rms, shift = np.sqrt((error ** 2).mean(0)), (error * outward).mean(0)
            pixels = ((images - real)[:, :, keep] * 255).pow(2).mean().sqrt().item()
            print(f"{name} {label}: error {rms[0]:.2f} / {rms[1]:.2f} mm X / Y, outward {shift[0]:+.2f} / "
                  f"{shift[1]:+.2f} mm X / Y, RMS from the real frames {pixels:.1f} grey levels", flush=True)


if __name__ == "__main__":
    main()
