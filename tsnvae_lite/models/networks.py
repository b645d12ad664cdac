"""The networks both world models share: image encoders, image decoders and small MLPs.

The paper encodes 224x224 camera images with an ImageNet-pretrained ResNet18 and 64x64 tactile
images with "a simple CNN", then infers each Gaussian with "fully connected networks with two hidden
layers of 16 units and the LeakyReLU activation". The pretrained ResNet cannot be downloaded here and
is far too slow for a 2-core CPU, so the camera encoder is a keypoint network at 64 px
(:class:`KeypointEncoder`), the tactile encoder standardised block means (:class:`PooledEncoder`),
and each Gaussian head the paper's 2x16 MLP with a linear skip (:class:`GaussianHead`; Table I's camera head
64 units wide). Why each, measured: docs/experiments.md (#camera-encoder, #keypoint-padding, #tactile-encoder,
#linear-skip, #decoder).
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
import torch
from torch import nn

LOG_STD_MIN, LOG_STD_MAX = -12.0, 8.0  # clamp of predicted log standard deviations (internal units)


class ConvEncoder(nn.Module):
    """Image (B, C, S, S) in [0, 1] -> features (B, F); four 4x4 stride-2 convolutions, S -> S/16."""

    def __init__(self, in_channels: int, image_size: int = 64, channels: tuple[int, ...] = (16, 32, 64, 128)):
        super().__init__()
        if image_size % 2 ** len(channels):
            raise ValueError(f"image_size={image_size} px: it must be a multiple of {2 ** len(channels)} "
                             f"for {len(channels)} stride-2 convolutions (64 is the kit's size).")
        layers: list[nn.Module] = []
        previous = in_channels
        for width in channels:
            layers += [nn.Conv2d(previous, width, 4, stride=2, padding=1), nn.LeakyReLU()]
            previous = width
        self.net = nn.Sequential(*layers, nn.Flatten())
        self.features = previous * (image_size // 2 ** len(channels)) ** 2

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        return self.net(image)


class KeypointEncoder(nn.Module):
    """Image (B, C, S, S) -> 2K keypoint coordinates: a 5x5 stride-2 convolution, 3x3 ones at S/2 px
    (``dilations``), then a spatial soft-argmax.

    Each of the K channels becomes a probability map over the image; its expected (u, v), in
    [-1, 1], moves linearly and with sub-pixel resolution when the scene slides across the view, so
    keypoints interpolate between the positions 30 episodes cover. Dilations widen what each map
    sees beyond the spacing of the hub's identical ports (docs/experiments.md#camera-encoder). ``padding``
    "replicate" repeats the border pixels: with "zeros" the border itself is a feature, and maps that settle on
    it stay put while the scene slides (docs/experiments.md#keypoint-padding).
    """

    def __init__(self, in_channels: int, image_size: int = 64, keypoints: int = 16, width: int = 16,
                 dilations: tuple[int, ...] = (1, 1), padding: str = "zeros"):
        super().__init__()
        layers: list[nn.Module] = [nn.Conv2d(in_channels, width, 5, stride=2, padding=2, padding_mode=padding)]
        for i, d in enumerate(dilations):  # 3x3 convolutions at S/2 px; the last makes the K keypoint maps
            layers += [nn.LeakyReLU(), nn.Conv2d(width, keypoints if i == len(dilations) - 1 else width, 3,
                                                  padding=d, dilation=d, padding_mode=padding)]
        self.net = nn.Sequential(*layers)
        self.field_px = 5 + 4 * sum(dilations)  # receptive field of a keypoint map, in input pixels
        side = image_size // 2
        grid = torch.linspace(-1.0, 1.0, side)
        self.register_buffer("grid_u", grid.repeat(side), persistent=False)  # column coordinate of each pixel
        self.register_buffer("grid_v", grid.repeat_interleave(side), persistent=False)  # row coordinate
        self.log_temperature = nn.Parameter(torch.zeros(keypoints))
        self.features = 2 * keypoints

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        maps = self.net(image).flatten(2)  # (B, K, P)
        attention = torch.softmax(maps * self.log_temperature.exp()[:, None], dim=-1)
        return torch.cat([attention @ self.grid_u, attention @ self.grid_v], dim=-1)


class PooledEncoder(nn.Module):
    """Image (B, C, S, S) -> the mean of each channel over a ``grid`` x ``grid`` of blocks, standardised.

    For the tactile image: a grasp offset moves the plug's print across the gel and tilts it, which
    shifts colour between blocks smoothly. The shifts are a few grey levels, so each block mean is
    standardised by the training set's mean and spread (:meth:`fit`, kept with the weights), or the
    first layer's weights would have to grow for thousands of steps before the read-out moved
    (docs/experiments.md#tactile-encoder).
    """

    def __init__(self, in_channels: int, image_size: int = 64, grid: int = 8):
        super().__init__()
        if image_size % grid:
            raise ValueError(f"image_size={image_size} px: it must be a multiple of grid={grid}.")
        self.net = nn.Sequential(nn.AvgPool2d(image_size // grid), nn.Flatten())
        self.features = in_channels * grid * grid
        self.register_buffer("mean", torch.zeros(self.features))
        self.register_buffer("scale", torch.ones(self.features))

    @torch.no_grad()
    def fit(self, images: torch.Tensor) -> None:
        """Standardise by these (training) images: zero mean, unit spread per block (floor 1e-3)."""
        pooled = self.net(images)
        self.mean.copy_(pooled.mean(0))
        self.scale.copy_(pooled.std(0).clamp_min(1e-3) if len(pooled) > 1 else torch.ones_like(self.scale))

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        return (self.net(image) - self.mean) / self.scale


class PooledKeypointEncoder(nn.Module):
    """Image (B, C, S, S) -> :class:`PooledEncoder`'s block means and a :class:`KeypointEncoder`'s 2K keypoints
    (scaled to about one unit a pixel, the block means' order): where the print lies, beside its colours."""

    def __init__(self, in_channels: int, image_size: int = 64, keypoints: int = 8):
        super().__init__()
        self.pooled = PooledEncoder(in_channels, image_size)
        self.keypoints = KeypointEncoder(in_channels, image_size, keypoints, dilations=(1, 2), padding="replicate")
        self.features = self.pooled.features + self.keypoints.features
        self.keypoint_scale = image_size / 2

    def fit(self, images: torch.Tensor) -> None:
        self.pooled.fit(images)

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        return torch.cat([self.pooled(image), self.keypoints(image) * self.keypoint_scale], -1)


class MLP(nn.Module):
    """The paper's fully connected network: ``layers`` hidden layers of ``hidden`` LeakyReLU units, linear out."""

    def __init__(self, in_dim: int, out_dim: int, hidden: int = 16, layers: int = 2):
        super().__init__()
        sizes = [in_dim] + [hidden] * layers
        blocks: list[nn.Module] = []
        for a, b in zip(sizes[:-1], sizes[1:], strict=True):
            blocks += [nn.Linear(a, b), nn.LeakyReLU()]
        self.net = nn.Sequential(*blocks, nn.Linear(sizes[-1], out_dim))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


class GaussianHead(nn.Module):
    """Features -> (mean, std) of a diagonal Gaussian over ``dim`` values, through the paper's 2x16 MLP.

    With ``linear_skip`` the mean adds a linear map of the features, which starts at zero (so the head
    starts as the plain MLP). The maps these heads learn are nearly linear (keypoints and tactile block
    means move in proportion to the position and the grasp offset), and from 30 grasps an MLP alone
    bends between them (docs/experiments.md#linear-skip).
    """

    def __init__(self, in_dim: int, dim: int, hidden: int = 16, layers: int = 2,
                 init_std: float | tuple[float, ...] = 1.0, linear_skip: bool = False):
        super().__init__()
        self.dim = dim
        self.mlp = MLP(in_dim, 2 * dim, hidden, layers)
        with torch.no_grad():  # start every std near init_std (internal units, one or one a value), not near exp(0) = 1
            self.mlp.net[-1].bias[dim:] = (math.log(init_std) if isinstance(init_std, (int, float))
                                           else torch.log(torch.as_tensor(init_std)))
        self.skip = None
        if linear_skip:
            self.skip = nn.Linear(in_dim, dim, bias=False)
            nn.init.zeros_(self.skip.weight)

    def forward(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mean, log_std = self.mlp(features).split(self.dim, dim=-1)
        if self.skip is not None:
            mean = mean + self.skip(features)
        return mean, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX).exp()


def turned(xy: torch.Tensor, yaw: torch.Tensor) -> torch.Tensor:
    """R(yaw) xy: plane vectors (..., 2) turned by angles (...,) in radians."""
    cos, sin = torch.cos(yaw), torch.sin(yaw)
    return torch.stack([cos * xy[..., 0] - sin * xy[..., 1], sin * xy[..., 0] + cos * xy[..., 1]], -1)


def in_chunks(encode: Callable[[np.ndarray], torch.Tensor], images: np.ndarray, chunk: int = 256) -> torch.Tensor:
    """``encode`` applied to (..., S, S, C) images ``chunk`` at a time, without gradients: (N, F), N images in all."""
    images = np.asarray(images)
    flat = images.reshape(-1, *images.shape[-3:])
    with torch.no_grad():
        return torch.cat([encode(flat[i:i + chunk]) for i in range(0, len(flat), chunk)])


class ConvDecoder(nn.Module):
    """Latent (B, D) -> image mean (B, C, S, S): a linear layer to 4x4, then 4x4 stride-2 transposed convs."""

    def __init__(self, latent_dim: int, out_channels: int, image_size: int = 64,
                 channels: tuple[int, ...] = (64, 32, 16)):
        super().__init__()
        ups = len(channels) + 1
        if image_size != 4 * 2 ** ups:
            raise ValueError(f"image_size={image_size} px: this decoder makes {4 * 2 ** ups} px images; "
                             f"use {len(channels)} channel entries for 64 px.")
        self.start = channels[0] * 2
        self.fc = nn.Sequential(nn.Linear(latent_dim, self.start * 16), nn.LeakyReLU())
        layers: list[nn.Module] = []
        previous = self.start
        for width in channels:
            layers += [nn.ConvTranspose2d(previous, width, 4, stride=2, padding=1), nn.LeakyReLU()]
            previous = width
        layers.append(nn.ConvTranspose2d(previous, out_channels, 4, stride=2, padding=1))
        self.net = nn.Sequential(*layers)

    def forward(self, latent: torch.Tensor) -> torch.Tensor:
        return self.net(self.fc(latent).view(-1, self.start, 4, 4))
