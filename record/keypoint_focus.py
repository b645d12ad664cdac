"""docs/experiments.md#warp-anchor, #keypoint-padding: whether the keypoint encoder's soft-argmax pulls the far
frames' reading toward the view's centre, as a diffuse attention map does when its feature nears the edge of the
view, and how much of each map rests on the view's border.

For each data seed it picks up the run ``record/ablation.py`` trains with the same ``--set`` changes and
prints, for the validation frames near the training data and those over 5 mm from it, the model's mean
reading error away from the training frames' centre (negative: read short), each keypoint's
attention mass within 1 px of its map's peak (1: a sharp map) averaged over the keypoints, and each map's
mass in its outermost pixel ring (the border, which does not move with the scene), most first, and their
mean beside a uniform map's; then the RMS error (mm), and its mean away from that centre, of a
least-squares map from the features to the true positions, fitted on the training frames (supervised: a
diagnosis only).

    python record/keypoint_focus.py --data-seeds 14

Prints ``name: value unit`` lines.
"""

from __future__ import annotations

import numpy as np
import torch

import ablation  # record/ is the script's folder, first on the path
import coverage
from tsnvae_lite import latent_metrics
from tsnvae_lite.models import networks


def attention(model, camera: np.ndarray) -> torch.Tensor:
    """(N, K, P): each keypoint map's soft-argmax weights over its S/2 x S/2 pixels."""
    encoder = model.camera_encoder
    scale = encoder.log_temperature.exp()[:, None]
    return networks.in_chunks(lambda images: torch.softmax(
        encoder.net(model.camera_view(model.camera_tensor(images))).flatten(2) * scale, dim=-1), camera)


def peak_mass(weights: torch.Tensor) -> np.ndarray:
    """(N,): the mean over keypoints of the attention within 1 px (3 x 3) of each map's peak."""
    side = int(round(weights.shape[-1] ** 0.5))
    maps = weights.unflatten(-1, (side, side))
    pooled = torch.nn.functional.avg_pool2d(maps, 3, stride=1, padding=1, count_include_pad=True) * 9
    return pooled.flatten(2).max(-1).values.mean(-1).double().numpy()


def border_mass(weights: torch.Tensor) -> np.ndarray:
    """(N, K): each map's attention in its outermost ring of pixels."""
    side = int(round(weights.shape[-1] ** 0.5))
    ring = torch.ones(side, side, dtype=torch.bool)
    ring[1:-1, 1:-1] = False
    return weights[..., ring.flatten()].sum(-1).double().numpy()


def border_share(weights: torch.Tensor) -> float:
    """The outermost ring's share of a map's pixels."""
    side = int(round(weights.shape[-1] ** 0.5))
    return 1 - (side - 2) ** 2 / side ** 2


def features(weights: torch.Tensor, model) -> np.ndarray:
    encoder = model.camera_encoder
    coordinates = torch.cat([weights @ encoder.grid_u, weights @ encoder.grid_v], dim=-1)
    return np.c_[coordinates.double().numpy(), np.ones(len(coordinates))]


def main() -> None:
    for name, model, train_data, val_data in ablation.probed_runs(__doc__.splitlines()[0]):
        train_positions, val_positions = (d.eval_position.reshape(-1, 2) for d in (train_data, val_data))
        distance = coverage.nearest_mm(val_positions, train_positions)
        bands = {"near": distance < coverage.NEAR_MM, "far": distance >= coverage.BANDS_MM[-2]}
        outward = np.sign(val_positions - train_positions.mean(0))  # negative errors along it: read short
        evaluation = latent_metrics.evaluate(model, val_data)
        reading = (evaluation.reading - evaluation.position).reshape(-1, 2) * 1e3
        for band, inside in bands.items():
            shift = (reading * outward)[inside].mean(0)
            print(f"{name} model {band}: {inside.mean() * 100:.1f} % of frames, outward {shift[0]:+.2f} / "
                  f"{shift[1]:+.2f} mm X / Y", flush=True)
        train_weights, val_weights = (attention(model, d.camera) for d in (train_data, val_data))
        mass, border = peak_mass(val_weights), border_mass(val_weights)
        fit = np.linalg.lstsq(features(train_weights, model), train_positions, rcond=None)[0]
        error = (features(val_weights, model) @ fit - val_positions) * 1e3
        for band, inside in bands.items():
            rms, shift = np.sqrt((error[inside] ** 2).mean(0)), (error * outward)[inside].mean(0)
            print(f"{name} {band}: peak mass {mass[inside].mean():.3f}, probe error {rms[0]:.2f} / {rms[1]:.2f} mm "
                  f"X / Y, outward {shift[0]:+.2f} / {shift[1]:+.2f} mm X / Y", flush=True)
        on_border = np.sort(border.mean(0))[::-1]
        print(f"{name} border: mass of the maps {', '.join(f'{m:.2f}' for m in on_border)}; "
              f"mean {on_border.mean():.3f} (a uniform map {border_share(val_weights):.3f})", flush=True)


if __name__ == "__main__":
    main()
