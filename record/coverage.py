"""docs/experiments.md#coverage: where ts-nvae's camera reading fails, against how far each validation frame
lies from the nearest training frame (true TCP positions, mm).

For each data seed it trains (or picks up from ``--out``) the run ``record/ablation.py`` trains with the
same ``--set`` changes, then prints, per band of distance to the training data, the share of validation
frames in it and the RMS error of the reading along X and Y (the latent taken back to the robot's frame
through the fitted lines, as ``latent_metrics`` does), and r and slope over the frames near the
training data beside those over all frames, and on which sides of the workspace the far frames lie.

    python record/coverage.py --data-seeds 0 1 2 --threads 1
    python record/coverage.py --data-seeds 0 1 2 --threads 1 --set "model.camera_encoder='conv'"

Prints ``name: value unit`` lines.
"""

from __future__ import annotations

import numpy as np
import torch

import ablation  # record/ is the script's folder, first on the path
from tsnvae_lite import latent_metrics
from tsnvae_lite.models import networks

BANDS_MM = (0.0, 1.0, 2.0, 3.0, 5.0, np.inf)  # distance to the nearest training frame
NEAR_MM = 3.0  # "near the training data": within this of a training frame
EDGE_MM = 15.0  # where the far frames lie: beyond this from the mean insertion position, per side


def nearest_mm(frames: np.ndarray, training: np.ndarray) -> np.ndarray:
    """Distance (mm) from each of ``frames`` (N, 2) to the nearest of ``training`` (M, 2), both in m."""
    gaps = frames[:, None, :] - training[None, :, :]
    return np.sqrt((gaps ** 2).sum(-1)).min(1) * 1e3


def report(name: str, evaluation: latent_metrics.Evaluation, training_positions: np.ndarray) -> None:
    frames = evaluation.position.reshape(-1, 2)
    centre = evaluation.insertion_true.mean(0)  # the walks start at the insertion positions
    distance = nearest_mm(frames, training_positions.reshape(-1, 2))
    error = (evaluation.reading - evaluation.position).reshape(-1, 2) * 1e3
    for low, high in zip(BANDS_MM[:-1], BANDS_MM[1:], strict=True):
        inside = (distance >= low) & (distance < high)
        rms = np.sqrt((error[inside] ** 2).mean(0)) if inside.any() else (np.nan, np.nan)
        print(f"{name} {low:g}-{high:g} mm from training: {inside.mean() * 100:.1f} % of frames, "
              f"error {rms[0]:.2f} / {rms[1]:.2f} mm X / Y")
    far = distance >= BANDS_MM[-2]
    away = (frames[far] - centre) * 1e3
    sides = {"-X": away[:, 0] < -EDGE_MM, "+X": away[:, 0] > EDGE_MM,
             "-Y": away[:, 1] < -EDGE_MM, "+Y": away[:, 1] > EDGE_MM}
    print(f"{name} frames over {BANDS_MM[-2]:g} mm from training, beyond {EDGE_MM:g} mm of the centre: "
          + ", ".join(f"{side} {np.mean(inside) * 100 if far.any() else 0:.0f} %" for side, inside in sides.items()))
    worst = np.argsort(-np.abs(error[:, 0]))[:3]
    print(f"{name} largest X errors: "
          + ", ".join(f"{error[i, 0]:+.1f} mm at ({(frames[i, 0] - centre[0]) * 1e3:+.0f}, "
                      f"{(frames[i, 1] - centre[1]) * 1e3:+.0f}) mm" for i in worst))
    near = distance < NEAR_MM
    r, slope, _ = latent_metrics.fit_axes(evaluation.latent.reshape(-1, 2)[near], frames[near])
    print(f"{name} r all frames: {evaluation.r[0]:.4f} / {evaluation.r[1]:.4f} X / Y")
    print(f"{name} r near training: {r[0]:.4f} / {r[1]:.4f} X / Y")
    print(f"{name} slope all frames: {evaluation.slope[0]:.3f} / {evaluation.slope[1]:.3f} X / Y")
    print(f"{name} slope near training: {slope[0]:.3f} / {slope[1]:.3f} X / Y", flush=True)


def probe(name: str, model, train_data, val_data) -> None:
    """RMS error (mm) on the frames over 5 mm from training of a least-squares map, fitted on the training
    frames, from the camera encoder's features to the true positions (supervised: a diagnosis only)."""
    def features(camera: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            encoded = networks.in_chunks(lambda images: model.camera_encoder(model.camera_tensor(images)),
                                         camera.reshape(-1, *camera.shape[-3:]))
        return np.c_[encoded.double().numpy(), np.ones(len(encoded))]
    train_positions, val_positions = (d.eval_position.reshape(-1, 2) for d in (train_data, val_data))
    weights = np.linalg.lstsq(features(train_data.camera), train_positions, rcond=None)[0]
    far = nearest_mm(val_positions, train_positions) >= BANDS_MM[-2]
    error = (features(val_data.camera)[far] @ weights - val_positions[far]) * 1e3
    rms = np.sqrt((error ** 2).mean(0))
    print(f"{name} probe over {BANDS_MM[-2]:g} mm from training: error {rms[0]:.2f} / {rms[1]:.2f} mm X / Y",
          flush=True)


def main() -> None:
    p = ablation.parser(__doc__.splitlines()[0])
    p.add_argument("--set", action="append", default=[], metavar="CONFIG.FIELD=VALUE", help="the change (repeatable)")
    args = p.parse_args()
    for name, model, train_data, val_data in ablation.kept_runs(args, ablation.parse_changes(args.set)):
        report(name, latent_metrics.evaluate(model, val_data), train_data.eval_position)
        probe(name, model, train_data, val_data)


if __name__ == "__main__":
    main()
