"""The networks both world models share: image encoders, image decoders and small MLPs.

The paper encodes 224x224 camera images with an ImageNet-pretrained ResNet18 and 64x64 tactile
images with "a simple CNN", then infers each Gaussian with "fully connected networks with two
hidden layers of 16 units and the LeakyReLU activation". The pretrained ResNet cannot be downloaded
here and is far too slow for a 2-core CPU. The heads are the paper's 2x16 LeakyReLU MLPs, each with a
linear skip beside it (:class:`GaussianHead`, measured there); the encoders were chosen by measurement,
on the kit's data (30 training, 70 validation episodes):

- camera, :class:`KeypointEncoder` (spatial soft-argmax). A supervised probe (encoder + 2x16 head
  regressing the true TCP position, 3000 Adam steps, one thread) reached 1.09 / 0.30 mm RMS (X / Y)
  on the validation episodes, against 1.23 / 0.35 mm for the "World Models" conv stack that public
  NewtonianVAE re-implementations use (:class:`ConvEncoder`, four 4x4 stride-2 convolutions), at
  58 against 77 ms a step. In TS-NVAE after 8 minutes: validation r = 0.990 / 0.9995 and position
  RMS 1.16 / 0.29 mm, against r = 0.984 / 0.9997 and 1.46 / 0.24 mm after 10 minutes of the conv stack.
  Rendering at 4x and averaging (anti-aliasing) or a more textured bench did not move the X figure
  (1.02 and 1.01 mm), so it is not aliasing: X, along the hub's row of identical ports, is simply
  read less sharply than Y. Most of what the goal images lost in X was the robot itself: the fingers turn
  with the grasp, and the latent read them too, until the wrist camera blanked them (sim/camera.py).
  So the world models' keypoint maps are dilated (``ModelConfig.keypoint_dilations``): three 3x3
  convolutions, dilated 1, 2 and 4, instead of two undilated ones, so that each map sees 33 px of the
  image instead of 13, more than the 10 px or so between two of the hub's identical ports (at the 42 deg
  wrist camera all the figures here were measured with; the 56 deg one of today puts them 7 px apart). The probe
  (3000 steps, batch 64, Adam at 1e-3) read the validation X to 0.68 instead of 0.88 mm. In TS-NVAE
  (2437 steps, seed 0, with the heads' linear skip below) r = 0.9983 / 0.9998, slope 0.984 / 0.995 and
  0.10 / 0.04 mm at the goal images, against 0.9920 / 0.9995, 0.935 / 0.993 and 0.26 / 0.08 mm
  undilated without the skip; its 40 trials inserted 40 at 0.24 mm against 39 at 0.38 mm. An encoder
  step costs a third more (175 against 131 ms for 168 images, one thread; 2437 steps took 422 against
  360 s). Without the skip the dilated camera had not helped: after 2389 steps the tactile branch had
  not caught up with it (insertion-position error 1.0 mm, against 0.39 undilated). CFIL's coarse
  network keeps two undilated convolutions: dilated, its validation error fell from 1.50 / 0.32 to
  0.79 / 0.23 mm, yet its 40 trials were no better (3, 15 and 13 insertions for the three variants,
  against 5, 17 and 16; four of cfil-template's trials ran to the step limit).
- tactile, :class:`PooledEncoder`: standardised 8 x 8 block means. A linear (ridge) read-out of
  them finds the grasp offsets of the 70 validation grasps to 0.10 / 0.15 mm from 30 training
  grasps. In TS-NVAE the insertion-position error (validation, RMS X / Y) was 1.79 / 0.71 mm with the
  conv stack, 2.10 / 0.91 mm with unstandardised block means and 1.85 / 0.43 mm with standardised
  ones. In the 7-minute `reproduce` run before two fixes, the camera read the validation goal images to
  0.48 / 0.16 mm RMS, while E[p(x_g|z)] disagreed with that reading by 1.56 / 0.36 mm
  (:meth:`tsnvae_lite.metrics.Evaluation.goal_split_mm`). Retrained alone on that run's frozen camera,
  the branch fitted the 30 training grasps to 0.24-0.28 mm but reached only 0.67-1.07 mm on
  validation, whatever block grid (4, 8, 16) or principal components it read. The encoder was not
  the cause: those 30 grasps, drawn independently, held no closing-axis offset below −1.16 mm, and
  the branch could not extrapolate there. With the grasps stratified
  (:meth:`tsnvae_lite.sim.GraspPose.stratified`) and the latent's origin a parameter of its own
  (:class:`tsnvae_lite.models.base.WorldModel`), the disagreement fell to 0.53 / 0.29 mm; with the
  robot's pixels blanked in the camera images as well, to 0.48 / 0.22 mm (7-minute `reproduce` run, 3261 steps).

Speed, forward + backward of one training step's 168 images (8 sequences x 21
frames, 64x64 RGB) on the 2-core CPU, torch.set_num_threads(2), while other developers shared the
machine (load about 1.2 to 1.6; the figures move by 2x with the load, their order did not):

    encoder, 4 stride-2 4x4 convs, channels 16-32-64-128     47-61 ms   (181 k parameters)
    encoder, 4 stride-2 4x4 convs, channels 32-64-128-256   176-542 ms  (707 k)
    encoder, 3x3 stride-2 convs + GroupNorm, 5 layers       862 ms
    decoder, transposed convs 4x4 -> 64x64, 128-64-32       198-219 ms  (702 k)
    decoder, transposed convs 4x4 -> 64x64, 64-32-16         62-92 ms   (316 k)
    decoder, spatial broadcast at 64x64, 3 convs of 32 ch   1587 ms     (21 k)
    decoder, spatial broadcast at 16x16 + 2 upsamplings     1373 ms

The spatial broadcast decoder disentangles position well, but every one of its convolutions runs
at full resolution: eight times the cost of the whole step. TS-NVAE's accuracy comes from the
transition prior (eq:transition_prior), which pins differences of latents to the commanded motion
to 0.1 mm; the decoder only has to tie the same place to the same latent across episodes, so the
cheap transposed-conv decoder, 64-32-16, is used, on 4 of the 20 transitions a sequence each step
(``ModelConfig.decoded_frames``). A whole TS-NVAE step then takes about 250 ms on one thread
(`bench/bench_train.py` prints these figures).
"""

from __future__ import annotations

import math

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
    [-1, 1], moves linearly and with sub-pixel resolution when the scene slides across the view.
    A flattened conv feature map ties position to particular pixels, and 30 episodes do not cover
    the positions the validation episodes reach; keypoints interpolate between them.
    """

    def __init__(self, in_channels: int, image_size: int = 64, keypoints: int = 16, width: int = 16,
                 dilations: tuple[int, ...] = (1, 1)):
        super().__init__()
        layers: list[nn.Module] = [nn.Conv2d(in_channels, width, 5, stride=2, padding=2)]
        for i, d in enumerate(dilations):  # 3x3 convolutions at S/2 px; the last makes the K keypoint maps
            layers += [nn.LeakyReLU(), nn.Conv2d(width, keypoints if i == len(dilations) - 1 else width, 3,
                                                  padding=d, dilation=d)]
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
    shifts colour between blocks smoothly; on 30 training grasps a linear read-out of 8 x 8 block
    means already finds both offsets to 0.1-0.15 mm on 70 held-out grasps, which the conv stack came
    nowhere near (it did not even fit the 30). The shifts are a few grey levels, so each block mean
    is standardised by the training set's mean and spread (:meth:`fit`, kept with the weights):
    unscaled, the first layer's weights would have to grow by 50x at Adam's 3e-4 a step before the
    read-out moved at all.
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


class MLP(nn.Module):
    """The paper's fully connected network: ``layers`` hidden layers of ``hidden`` LeakyReLU units, linear out."""

    def __init__(self, in_dim: int, out_dim: int, hidden: int = 16, layers: int = 2):
        super().__init__()
        sizes = [in_dim] + [hidden] * layers
        blocks: list[nn.Module] = []
        for a, b in zip(sizes[:-1], sizes[1:]):
            blocks += [nn.Linear(a, b), nn.LeakyReLU()]
        self.net = nn.Sequential(*blocks, nn.Linear(sizes[-1], out_dim))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


class GaussianHead(nn.Module):
    """Features -> (mean, std) of a diagonal Gaussian over ``dim`` values, through the paper's 2x16 MLP.

    With ``linear_skip`` the mean adds a linear map of the features, which starts at zero (so the head
    starts as the plain MLP). Why: the maps these heads learn are nearly linear (keypoints and tactile
    block means move in proportion to the position and the grasp offset), and from 30 grasps an MLP
    alone interpolates them with bends that do not hold between the grasps. A least-squares line from
    the tactile block means to the camera's readings of the 30 training goals read the 70 validation
    goals to 0.24 / 0.14 mm (X / Y); the tactile branch without the skip, trained on the same frozen
    camera (`bench/bench_tactile_branch.py`, 3500 steps, seeds 0 and 1), to 0.45 / 0.17 and 0.44 / 0.22
    mm, with the skip 0.30 / 0.16 and 0.27 / 0.17 mm, and it got there sooner: its insertion-position
    error was 0.36 and 0.35 mm after 875 steps against 1.15 and 2.12. In joint TS-NVAE runs with the
    undilated camera (4000 steps, one thread, seed 0) the insertion-position error was 0.24 mm with the
    skip in the tactile heads and 0.19 mm with it in every head, against 0.31 mm without (4274 steps);
    the camera's r stayed at 0.994 (X). With it in every head the branch also keeps up with the dilated
    camera (above): 0.30 mm after 2437 steps and 0.23 mm after 10 minutes (3483 steps).
    """

    def __init__(self, in_dim: int, dim: int, hidden: int = 16, layers: int = 2, init_std: float = 1.0,
                 linear_skip: bool = False):
        super().__init__()
        self.dim = dim
        self.mlp = MLP(in_dim, 2 * dim, hidden, layers)
        with torch.no_grad():  # start every std near init_std (internal units), not near exp(0) = 1
            self.mlp.net[-1].bias[dim:] = math.log(init_std)
        self.skip = None
        if linear_skip:
            self.skip = nn.Linear(in_dim, dim, bias=False)
            nn.init.zeros_(self.skip.weight)

    def forward(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mean, log_std = self.mlp(features).split(self.dim, dim=-1)
        if self.skip is not None:
            mean = mean + self.skip(features)
        return mean, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX).exp()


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
