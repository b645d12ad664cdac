"""What every world model has: the camera posterior q(x|I), the camera decoder p(I|x), the tactile
branch when the variant has one, and the boundary where arrays in pixels, metres and m/s become
tensors in the internal unit (see ``ModelConfig.internal_unit``) and back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from tsnvae_lite.models.config import ModelConfig
from tsnvae_lite.models.distributions import gaussian_kl, gaussian_log_likelihood
from tsnvae_lite.models.networks import ConvDecoder, ConvEncoder, GaussianHead, KeypointEncoder, in_chunks, turned
from tsnvae_lite.models.tactile import TactileBranch


@dataclass
class Batch:
    """A mini-batch of full sequences, already in the model's units.

    camera  (B, H+1, 3, S, S) float in [0, 1]: I_0 (= I_g) ... I_H
    action  (B, H, D) float: u_t, velocity in internal units per second
    tactile (B, C, S, S) float in [0, 1], or None: I_z, one an episode
    """

    camera: torch.Tensor
    action: torch.Tensor
    tactile: torch.Tensor | None = None


@dataclass(frozen=True)
class TransitionNoise:
    """The randomness of one estimate of the camera objective (eq:nvae_elbo, eq:Lx), drawn before its terms are
    computed: the same estimate whatever order they are computed in."""

    posterior: torch.Tensor  # (B, H+1, D): x̃_t = mean + std · ε of q(x_t|I_t)
    prior: torch.Tensor  # (B, H, D): x̂_{t+1} = prior mean + σ · ε of the transition prior
    decoded: torch.Tensor  # (B, k) indices: the transitions whose image term is computed (all H, or decoded_frames)


def transition_noise(model: "WorldModel", batch: Batch, generator: torch.Generator | None = None) -> TransitionNoise:
    """The noise of one estimate of the camera objective for ``batch``, from ``generator``."""
    sequences, steps = batch.action.shape[:2]
    weight = next(model.parameters())
    normal = lambda frames: torch.randn((sequences, frames, model.config.latent_dim), generator=generator,  # noqa: E731
                                        dtype=weight.dtype, device=weight.device)
    posterior, prior = normal(steps + 1), normal(steps)
    k = model.config.decoded_frames
    if 0 < k < steps:  # k random transitions a sequence; their sum is scaled by steps/k, keeping its expectation
        decoded = torch.rand(sequences, steps, generator=generator, device=weight.device).argsort(1)[:, :k]
    else:
        decoded = torch.arange(steps, device=weight.device).expand(sequences, steps)
    return TransitionNoise(posterior, prior, decoded)


class DataShapeError(ValueError):
    """Arrays that do not fit the model; the message names the array, its shape and the fix."""


def _image_channels_first(images: torch.Tensor) -> torch.Tensor:
    return images.movedim(-1, -3)


class WorldModel(nn.Module):
    """Camera encoder and decoder, tactile branch, and the unit boundary. Subclasses add their objective."""

    def __init__(self, config: ModelConfig):
        super().__init__()
        self.config = config
        d = config.latent_dim
        if config.camera_encoder == "conv":
            self.camera_encoder = ConvEncoder(3, config.camera_size)
        else:
            self.camera_encoder = KeypointEncoder(3, config.camera_size, config.keypoints,
                                                  dilations=config.keypoint_dilations, padding=config.keypoint_padding)
        # A posterior std of about σ_x at the start keeps the first transition KLs near their optimum's scale.
        self.camera_posterior = GaussianHead(self.camera_encoder.features, d, config.camera_hidden or config.hidden,
                                             init_std=min(1.0, config.sigma_x / config.internal_unit),
                                             linear_skip=config.linear_skip)
        self.camera_decoder = ConvDecoder(d, 3, config.camera_size)  # p(I|x), shared by I_t and I_g (eq:Lz)
        # The latent's origin, a parameter of its own: q(x|I) adds it, p(I|x) subtracts it. L_x ties only
        # differences of latents to the actions, so only eq:additional_kl (NVAE: the N(0, 1) KL) places the
        # origin; left to the head's bias and the decoder's first layer together, it moved far more slowly
        # (docs/experiments.md#latent-origin). Same model, same optimum; a better-conditioned path to it.
        self.latent_origin = nn.Parameter(torch.zeros(d))
        self.tactile_branch = None
        if config.tactile:
            self.tactile_branch = TactileBranch(config)
        # The nearest gel depth of the training set (m): fitted by fit_normaliser, saved with the weights.
        self.register_buffer("tactile_depth_near", torch.tensor(0.0, dtype=torch.float64))
        if config.moves_walks:  # the pixels every view keeps: fitted by fit_normaliser (see moved_sequences)
            self.register_buffer("camera_keep", torch.ones(config.camera_size, config.camera_size))
        if config.camera_warp:  # the view's homography per metre of TCP move (sim.camera.plane_motion), fitted too
            self.register_buffer("camera_motion", torch.zeros(2, 3, 3, dtype=torch.float64))

    # --- the unit boundary -------------------------------------------------------------------------
    @property
    def unit(self) -> float:
        return self.config.internal_unit

    def _units_like(self, values):
        """The unit (2-D), or one unit an axis (``ModelConfig.axis_units``) as ``values``' kind of array."""
        if self.config.latent_dim == 2:
            return self.unit
        units = np.asarray(self.config.axis_units)
        return torch.as_tensor(units, dtype=values.dtype, device=values.device) if torch.is_tensor(values) else units

    def to_internal(self, metres: torch.Tensor | np.ndarray | float):
        """Lengths (m) or velocities (m/s), and yaws (rad) or yaw rates, into internal units: divide, exactly."""
        return metres / self._units_like(metres)

    def to_metres(self, internal):
        """Internal latents back to metres (and radians): multiply by the unit."""
        return internal * self._units_like(internal)

    @property
    def device(self) -> torch.device:
        return next(self.parameters()).device

    def fit_normaliser(self, tactile: np.ndarray | None, camera: np.ndarray | None = None,
                       camera_motion: np.ndarray | None = None) -> None:
        """Remember what the tactile side needs from the training set: for raw depth its nearest point,
        then the tactile encoder's standardisation (``PooledEncoder.fit``). With ``camera_shift`` or
        ``camera_warp``, the camera pixels black in every training frame (the robot's) are blanked, grown
        by as far as a move can carry them; ``camera_warp`` needs ``camera_motion``, the cell's
        ``Cell.camera_motion()``, and keeps it."""
        if camera is not None and self.config.moves_walks:
            blank = np.all(np.asarray(camera).reshape(-1, *np.shape(camera)[-3:]) == 0, axis=(0, -1))
            if self.config.camera_warp:
                if camera_motion is None or np.shape(camera_motion) != (2, 3, 3):
                    raise ValueError(f"camera_warp={self.config.camera_warp!r} needs the cell's camera_motion, "
                                     f"(2, 3, 3); "
                                     f"got {None if camera_motion is None else np.shape(camera_motion)}: pass "
                                     f"Cell(config).camera_motion() for the data's cell.")
                self.camera_motion.copy_(torch.as_tensor(camera_motion))
                reach = warp_reach(blank, np.asarray(camera_motion, dtype=np.float64), self.config.camera_warp)
                self.camera_keep.copy_(torch.as_tensor(~reach).float())
            else:
                s = self.config.camera_shift
                grown = nn.functional.max_pool2d(torch.as_tensor(blank)[None, None].float(), 2 * s + 1, stride=1,
                                                 padding=s)[0, 0]
                self.camera_keep.copy_(1.0 - grown)
        if tactile is None or self.tactile_branch is None:
            return
        if self.config.tactile_channels == 1:
            self.tactile_depth_near.fill_(float(np.min(tactile)))
        self.tactile_branch.encoder.fit(self.tactile_tensor(tactile))

    def camera_tensor(self, camera: np.ndarray | torch.Tensor) -> torch.Tensor:
        """Camera images (..., S, S, 3) uint8 -> (..., 3, S, S) float in [0, 1] on the model's device."""
        images = torch.as_tensor(camera, device=self.device)
        if images.dtype != torch.uint8:
            raise DataShapeError(f"camera images have dtype {images.dtype}; expected uint8 RGB (0..255), "
                                 f"as `python -m tsnvae_lite collect` writes them.")
        return _image_channels_first(images.float() / 255.0)

    def tactile_tensor(self, tactile: np.ndarray | torch.Tensor) -> torch.Tensor:
        """Tactile images -> (N, C, S, S) float in [0, 1]: raw depth (N, S, S) float m, or RGB (N, S, S, 3) uint8.

        Depth becomes "nearness": 1 at the nearest gel point of the training set, falling to 0 at
        ``tactile_depth_window`` beyond it, so the far plane behind an uncontacted gel reads 0.
        """
        t = torch.as_tensor(tactile, device=self.device)
        if self.config.tactile_channels == 1:
            if t.dtype == torch.uint8 or t.ndim != 3:
                raise DataShapeError(f"tactile has shape {tuple(t.shape)} and dtype {t.dtype}, but this model was "
                                     f"built for raw gel depth (N, S, S) float; build it with tactile_channels=3 "
                                     f"for RGB tactile images.")
            window = self.config.tactile_depth_window
            near = self.tactile_depth_near.to(t.dtype)
            return ((near + window - t) / window).clamp(0.0, 1.0).float()[:, None]
        if t.dtype != torch.uint8 or t.ndim != 4 or t.shape[-1] != 3:
            raise DataShapeError(f"tactile has shape {tuple(t.shape)} and dtype {t.dtype}, but this model was built "
                                 f"for RGB tactile images (N, S, S, 3) uint8; "
                                 f"build it with tactile_channels=1 for depth.")
        return _image_channels_first(t.float() / 255.0)

    def check_dimensions(self, dimensions: int) -> None:
        """ValueError unless data of ``dimensions`` D fit this model's latent (``ModelConfig.check_dimensions``)."""
        self.config.check_dimensions(dimensions)

    def batch(self, camera: np.ndarray, action: np.ndarray, tactile: np.ndarray | None = None) -> Batch:
        """Arrays as the data files hold them (uint8 images, actions in m/s) -> a :class:`Batch`."""
        self.check_dimensions(np.shape(action)[-1])
        u = torch.as_tensor(np.asarray(action, dtype=np.float64), device=self.device)
        return Batch(camera=self.camera_tensor(camera), action=self.to_internal(u).float(),
                     tactile=None if tactile is None or self.tactile_branch is None else self.tactile_tensor(tactile))

    # --- the shared pieces of the objectives ---------------------------------------------------------
    def camera_view(self, images: torch.Tensor) -> torch.Tensor:
        """What the encoder reads and the decoder draws of images (..., 3, S, S): all of it, or with
        ``camera_shift`` or ``camera_warp`` the pixels ``camera_keep`` keeps."""
        return images * self.camera_keep if self.config.moves_walks else images

    def shifted_sequences(self, images: torch.Tensor, generator: torch.Generator | None) -> torch.Tensor:
        """Each sequence (B, H+1, 3, S, S) translated as a whole by a uniform integer (du, dv) within
        ±``camera_shift`` px, edges repeated: as if its walk had started that far away. The transitions
        still hold, so L_x shows the encoder the hub where no training walk went. The robot's black
        pixels move with the shift, but never beyond the blanked margin around them, so a shifted view
        and a real one blank the same pixels."""
        s = self.config.camera_shift
        size = images.shape[-1]
        offsets = torch.randint(0, 2 * s + 1, (len(images), 2), generator=generator, device=images.device).tolist()
        padded = nn.functional.pad(images.flatten(0, 1), (s, s, s, s), mode="replicate").unflatten(0, images.shape[:2])
        return torch.stack([padded[i, ..., v:v + size, u:u + size] for i, (u, v) in enumerate(offsets)])

    def warp_moves(self, count: int, generator: torch.Generator | None, device: torch.device) -> torch.Tensor:
        """(count, 2) m, float64: TCP moves (t_x, t_y), each uniform within ±``camera_warp`` m; with the yaw
        (D = 3) uniform within a disc of that radius, which stays inside the square however it is turned."""
        t = torch.rand(count, 2, generator=generator, device=device, dtype=torch.float64)
        if self.config.latent_dim == 3:
            radius, angle = t[:, 0].sqrt(), 2 * math.pi * t[:, 1]
            return torch.stack([radius * angle.cos(), radius * angle.sin()], 1) * self.config.camera_warp
        return (t * 2 - 1) * self.config.camera_warp

    def turned_moves(self, moves: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """(B, H+1, 2) m: each walk's move ``moves`` (B, 2), taken in its first frame's camera, in every frame's
        camera: turned back by the yaw the walk's yaw rates (``action`` (B, H, 3), internal) added since.
        One fixed move of the TCP, seen by a camera that turns with the tool (``Cell.camera_motion``)."""
        rate = self.to_metres(action.double())[..., 2]  # rad/s
        yaw = torch.cat([torch.zeros_like(rate[:, :1]), self.config.dt * rate.cumsum(1)], 1)  # rad since frame 0
        cos, sin, tx, ty = yaw.cos(), yaw.sin(), moves[:, None, 0], moves[:, None, 1]
        return torch.stack([cos * tx + sin * ty, cos * ty - sin * tx], -1)  # R_z(yaw)ᵀ t

    def warped_sequences(self, images: torch.Tensor, moves: torch.Tensor) -> torch.Tensor:
        """Each sequence (B, H+1, 3, S, S) as the camera would have seen it with the TCP ``moves`` (B, 2) m
        away, every frame through one homography of the view's plane (``camera_motion``), bilinear, edges
        repeated; ``moves`` (B, H+1, 2) gives each frame its own (a turning camera's, :meth:`turned_moves`).
        Unlike a translation, it moves the near side of this oblique view more than the far side, as a real
        move does (docs/experiments.md#camera-warp)."""
        homography = torch.eye(3, dtype=torch.float64, device=images.device) \
            - torch.einsum("...k,kij->...ij", moves, self.camera_motion)
        if moves.dim() == 3:
            return through_homographies(images.flatten(0, 1), homography.flatten(0, 1)).unflatten(0, images.shape[:2])
        return through_homographies(images.flatten(1, 2), homography).unflatten(1, images.shape[1:3])

    def camera_posterior_of(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """q(x|I) for images (..., 3, S, S): mean and std (..., D), internal units."""
        lead = images.shape[:-3]
        images = self.camera_view(images)
        mean, std = self.camera_posterior(self.camera_encoder(images.reshape(-1, *images.shape[-3:])))
        mean = mean + self.latent_origin
        if self.config.latent_dim == 3 and self.config.rigid_camera:
            # The camera turns with the tool: the view's plane moves in the camera's frame, the TCP's in the world's
            mean = torch.cat([self.latent_origin[:2] + turned(mean[:, :2] - self.latent_origin[:2],
                                                              mean[:, 2] * self.config.axis_units[2]), mean[:, 2:]], -1)
        return mean.reshape(*lead, -1), std.reshape(*lead, -1)

    def camera_nll(self, images: torch.Tensor, latents: torch.Tensor) -> torch.Tensor:
        """−log p(I|x) for images (..., 3, S, S) decoded from latents (..., D): one value an image (nats)."""
        lead = images.shape[:-3]
        mean = self.camera_decoder((latents - self.latent_origin).reshape(-1, latents.shape[-1])).reshape(images.shape)
        nll = -gaussian_log_likelihood(self.camera_view(images), self.camera_view(mean), self.config.sigma_image)
        return nll.reshape(*lead, -1).sum(-1)

    def transition_terms(self, images: torch.Tensor, posterior: tuple[torch.Tensor, torch.Tensor],
                         prior_mean: torch.Tensor, prior_std: float, noise: TransitionNoise) -> dict[str, torch.Tensor]:
        """The two terms of eq:nvae_elbo / eq:Lx for every transition, given the prior's mean (B, H, D).

        ``images`` (B, H+1, 3, S, S) and ``posterior``, q(x_t|I_t) of every frame, as the loss computed it
        (encoding frames 1..H again would nearly double the step: docs/experiments.md#encoding-once).
        The reconstruction decodes a draw from the *transition prior*, not from the posterior:
        E_{p(x_{t+1}|x_t, u_t)}[−log p(I_{t+1}|x_{t+1})]; the KL is KL(q(x_{t+1}|I_{t+1}) ‖ p(x_{t+1}|x_t, u_t)).
        Both are summed over time and averaged over the sequences of the batch.
        """
        std = torch.full_like(prior_mean, prior_std)
        x_next = prior_mean + std * noise.prior
        rows, steps = torch.arange(len(prior_mean))[:, None], prior_mean.shape[1]
        decoded = images[:, 1:][rows, noise.decoded], x_next[rows, noise.decoded]
        nll = self.camera_nll(*decoded).sum(1) * (steps / noise.decoded.shape[1])
        kl = gaussian_kl(posterior[0][:, 1:], posterior[1][:, 1:], prior_mean, std).sum((1, 2))
        return {"nll": nll.mean(), "kl": kl.mean()}

    def tactile_terms(self, batch: Batch, posterior: tuple[torch.Tensor, torch.Tensor],
                      generator: torch.Generator | None) -> dict[str, torch.Tensor]:
        """L_z (eq:Lz) and, if configured, eq:additional_kl; ``posterior`` is q(x|I) of every frame."""
        if self.tactile_branch is None:
            return {}
        q_goal = (posterior[0][:, 0], posterior[1][:, 0])  # q(x_g|I_g): I_0 is I_g ("Data collection")
        return self.tactile_branch.terms(self.tactile_images(batch), batch.camera[:, 0], q_goal, self.camera_nll,
                                         generator)

    def tactile_images(self, batch: Batch) -> torch.Tensor:
        """The batch's I_z, which a variant with a tactile branch needs."""
        if batch.tactile is None:
            raise DataShapeError(f"variant {self.config.variant!r} trains a tactile branch, but the batch has no "
                                 f"tactile images; pass the data file's 'tactile' array.")
        return batch.tactile

    def loss(self, batch: Batch,
             generator: torch.Generator | None = None) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """The objective to minimise (nats a sequence) and its terms; subclasses implement it."""
        raise NotImplementedError

    # --- evaluation, in metres ----------------------------------------------------------------------
    @torch.no_grad()
    def encode(self, camera: np.ndarray) -> np.ndarray:
        """E[q(x|I)] of camera images (..., S, S, 3) uint8, in metres (..., D); the true positions are never used."""
        camera = np.asarray(camera)
        means = in_chunks(lambda images: self.camera_posterior_of(self.camera_tensor(images))[0], camera)
        return self.to_metres(means.double().cpu().numpy()).reshape(*camera.shape[:-3], -1)

    @torch.no_grad()
    def predict_insertion(self, tactile: np.ndarray) -> np.ndarray:
        """E[p(x_g|z)] at z = E[q(z|I_z)], in metres (N, D), for tactile images as the data files hold them."""
        if self.tactile_branch is None:
            raise ValueError(f"variant {self.config.variant!r} has no tactile branch, so no p(x_g|z); "
                             f"use nvae-tactile or a ts-nvae variant.")
        mean = self.tactile_branch.insertion_mean(self.tactile_tensor(tactile))
        return self.to_metres(mean.double().cpu().numpy())


def source_grid(inverse: torch.Tensor, size: int) -> torch.Tensor:
    """grid_sample's grid (B, S, S, 2) that reads each output pixel p from inverse[b] @ p (pixel centres at
    i + 0.5, u right, v down): the image moved by the homographies whose inverses are ``inverse`` (B, 3, 3)."""
    centres = torch.arange(size, dtype=inverse.dtype, device=inverse.device) + 0.5
    v, u = torch.meshgrid(centres, centres, indexing="ij")
    pixels = torch.stack([u.flatten(), v.flatten(), torch.ones_like(u.flatten())])
    source = inverse @ pixels
    source = source[:, :2] / source[:, 2:]
    return (source / size * 2 - 1).transpose(1, 2).reshape(len(inverse), size, size, 2)


def through_homographies(images: torch.Tensor, homographies: torch.Tensor) -> torch.Tensor:
    """Images (B, C, S, S), each through its homography (B, 3, 3) of pixel coordinates: the output at p is the
    input at H⁻¹ p, bilinear, edges repeated."""
    grid = source_grid(torch.linalg.inv(homographies), images.shape[-1]).to(images.dtype)
    return nn.functional.grid_sample(images, grid, mode="bilinear", padding_mode="border", align_corners=False)


def warp_reach(blank: np.ndarray, motion: np.ndarray, width: float) -> np.ndarray:
    """(S, S) bool: the pixels whose bilinear sources touch a ``blank`` pixel for some move within ±``width``
    m through the homographies of ``motion`` (2, 3, 3). The moves tried lie on a lattice at most 2 mm apart,
    corners included: over 2 mm no pixel of this view moves 2 px, so the lattice's neighbours cover the
    moves between."""
    size = blank.shape[-1]
    reach = blank.copy()
    lattice = np.linspace(-width, width, 1 + 2 * math.ceil(width / 0.002))
    for tx in lattice:
        for ty in lattice:
            homography = np.eye(3) - tx * motion[0] - ty * motion[1]
            source = source_grid(torch.as_tensor(np.linalg.inv(homography))[None], size)[0].numpy()
            source = (source + 1) / 2 * size - 0.5  # in pixel indices
            for du in (0, 1):
                for dv in (0, 1):
                    u = np.clip(np.floor(source[..., 0]).astype(int) + du, 0, size - 1)
                    v = np.clip(np.floor(source[..., 1]).astype(int) + dv, 0, size - 1)
                    reach |= blank[v, u]
    return reach


def standard_normal_kl(posterior: tuple[torch.Tensor, torch.Tensor], sigma_internal: float) -> torch.Tensor:
    """NVAE's KL(q(x|I) ‖ N(0, σ²)) summed over frames and dimensions, averaged over sequences."""
    mean, std = posterior
    return gaussian_kl(mean, std, torch.zeros_like(mean), torch.full_like(std, sigma_internal)).sum((1, 2)).mean()
