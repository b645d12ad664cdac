"""docs/experiments.md#decoder: what the camera decoder's alternatives cost, forward and backward for the
168 images of a step (8 sequences of 21 frames), on this machine, against the kit's in the same run.

- the kit's transposed-conv stack (64-32-16, ``networks.ConvDecoder``) and a wider one (128-64-32);
- a spatial broadcast decoder (the latent tiled over a grid with x, y coordinate channels, then
  3x3 convolutions), at 64 x 64 throughout, and at 16 x 16 with two 2x upsamplings.

    python record/decoder.py [--threads 1]

Prints ``name: value unit`` lines.
"""

from __future__ import annotations

import argparse
import time

import torch
from torch import nn

from tsnvae_lite.models.networks import ConvDecoder

IMAGES = 168  # a step's frames: 8 sequences of 21


class SpatialBroadcast(nn.Module):
    """Latent (B, D) -> image (B, 3, 64, 64): tiled on a ``grid`` x ``grid`` map with coordinates, convolved."""

    def __init__(self, latent_dim: int = 2, grid: int = 64, width: int = 32):
        super().__init__()
        self.grid = grid
        axis = torch.linspace(-1, 1, grid)
        self.register_buffer("coords", torch.stack(torch.meshgrid(axis, axis, indexing="ij"))[None])
        layers: list[nn.Module] = [nn.Conv2d(latent_dim + 2, width, 3, padding=1), nn.LeakyReLU()]
        for _ in range(2):
            layers += [nn.Conv2d(width, width, 3, padding=1), nn.LeakyReLU()]
        size = grid
        while size < 64:
            layers += [nn.Upsample(scale_factor=2), nn.Conv2d(width, width, 3, padding=1), nn.LeakyReLU()]
            size *= 2
        layers.append(nn.Conv2d(width, 3, 3, padding=1))
        self.net = nn.Sequential(*layers)

    def forward(self, latent: torch.Tensor) -> torch.Tensor:
        tiled = latent[:, :, None, None].expand(-1, -1, self.grid, self.grid)
        return self.net(torch.cat([tiled, self.coords.expand(len(latent), -1, -1, -1)], dim=1))


def milliseconds(decoder: nn.Module, repeats: int = 5) -> float:
    latents = torch.randn(IMAGES, 2)

    def once() -> None:
        decoder(latents).sum().backward()

    once()  # warm up
    started = time.perf_counter()
    for _ in range(repeats):
        once()
    return (time.perf_counter() - started) / repeats * 1e3


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    kit = milliseconds(ConvDecoder(2, 3))
    print(f"decoder kit 64-32-16: {kit:.0f} ms (168 images, forward and backward, {args.threads} threads)")
    for name, decoder in (("conv 128-64-32", ConvDecoder(2, 3, channels=(128, 64, 32))),
                          ("spatial broadcast 64x64", SpatialBroadcast(grid=64)),
                          ("spatial broadcast 16x16 + 2 upsamplings", SpatialBroadcast(grid=16))):
        ms = milliseconds(decoder)
        print(f"decoder {name}: {ms:.0f} ms ({ms / kit:.1f}x the kit's)", flush=True)


if __name__ == "__main__":
    main()
