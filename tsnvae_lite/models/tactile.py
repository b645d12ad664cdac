"""The tactile branch (the paper's section "Tactile-Sensitive NewtonianVAE"): L_z and eq:additional_kl.

q(z|I_z) encodes the tactile image of the grasp, p(I_z|z) decodes it, and p(x_g|z) is the insertion
position in the camera's latent space. x_g drawn from p(x_g|z) must decode to I_g through the camera
decoder (passed in as its likelihood), and q(x_g|I_g) must agree with p(x_g|z) (eq:Lz); with
eq:additional_kl both are pulled to N(0, σ_g²), σ_g the grasp pose variation. TS-NVAE, its ablations
and NVAE+tactile share this branch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import torch
from torch import nn

from tsnvae_lite.models.config import ModelConfig
from tsnvae_lite.models.distributions import gaussian_kl, gaussian_log_likelihood
from tsnvae_lite.models.networks import ConvDecoder, GaussianHead, PooledEncoder, PooledKeypointEncoder, turned

# −log p(I|x) of images (B, 3, S, S) decoded from latents (B, D): the camera decoder's likelihood
CameraNLL = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]


def additional_kl(mean_q: torch.Tensor, std_q: torch.Tensor, mean_p: torch.Tensor, std_p: torch.Tensor,
                  sigma_g: float | tuple[float, ...]) -> torch.Tensor:
    """eq:additional_kl: KL(q(x_g|I_g) ‖ N(0, σ_g²)) + KL(p(x_g|z) ‖ N(0, σ_g²)), summed over the last axis.

    ``mean_q, std_q`` are q(x_g|I_g), ``mean_p, std_p`` are p(x_g|z), all (..., D) in one unit with σ_g;
    ``sigma_g`` is one std, or one an axis (the full pose's diag(σ_g², σ_g², σ_θg²)).
    """
    zero = torch.zeros_like(mean_q)
    sigma = (torch.full_like(std_q, sigma_g) if isinstance(sigma_g, (int, float))
             else torch.as_tensor(sigma_g, dtype=std_q.dtype, device=std_q.device).expand_as(std_q))
    return (gaussian_kl(mean_q, std_q, zero, sigma) + gaussian_kl(mean_p, std_p, zero, sigma)).sum(-1)


@dataclass(frozen=True)
class LzNoise:
    """The standard-normal noise of eq:Lz's two draws, drawn before the terms are computed: one estimate,
    whatever order they are computed in."""

    z: torch.Tensor  # (B, z_dim): z = mean + std · ε of q(z|I_z)
    goal: torch.Tensor  # (B, D): x_g = mean + std · ε of p(x_g|z)


def lz_noise(branch: "TactileBranch", episodes: int, generator: torch.Generator | None) -> LzNoise:
    """The noise of one estimate of eq:Lz for ``episodes`` grasps, from ``generator``."""
    weight = next(branch.parameters())
    draw = lambda size: torch.randn((episodes, size), generator=generator, dtype=weight.dtype,  # noqa: E731
                                    device=weight.device)
    return LzNoise(draw(branch.config.z_dim), draw(branch.config.latent_dim))


def lz(branch: "TactileBranch", tactile: torch.Tensor, image_goal: torch.Tensor,
       q_goal: tuple[torch.Tensor, torch.Tensor], camera_nll: CameraNLL, noise: LzNoise) -> dict[str, torch.Tensor]:
    """The terms of eq:Lz (and of eq:additional_kl if the branch has it), each averaged over the episodes.

    tactile (B, C, S, S) is I_z, image_goal (B, 3, S, S) is I_g, q_goal is q(x_g|I_g) (B, D); each
    expectation of eq:Lz is one reparameterised draw with ``noise``.
    """
    z_mean, z_std = branch.tactile_posterior(tactile)  # q(z|I_z)
    z = z_mean + z_std * noise.z  # E_{q(z|I_z)}
    tactile_mean = branch.decoder(z)
    tactile_nll = -gaussian_log_likelihood(tactile, tactile_mean, branch.config.sigma_tactile).sum((1, 2, 3))
    g_mean, g_std = branch.insertion_of(z)  # p(x_g|z)
    x_goal = g_mean + g_std * noise.goal  # E_{p(x_g|z)}
    terms = {"z_nll": tactile_nll.mean(),  # −log p(I_z|z)
             "g_nll": camera_nll(image_goal, x_goal).mean(),  # −log p(I_g|x_g)
             "g_kl": gaussian_kl(*q_goal, g_mean, g_std).sum(-1).mean()}  # KL(q(x_g|I_g) ‖ p(x_g|z))
    if branch.config.additional_kl:
        terms["add_kl"] = additional_kl(*q_goal, g_mean, g_std, branch.config.internal_sigma_g).mean()
    return terms


class TactileBranch(nn.Module):
    """q(z|I_z), p(I_z|z) and p(x_g|z); its :meth:`terms` are L_z (eq:Lz) and eq:additional_kl."""

    def __init__(self, config: ModelConfig):
        super().__init__()
        self.config = config
        c = config.tactile_channels
        # the paper's "simple CNN" (docs/experiments.md#tactile-encoder)
        self.encoder = (PooledKeypointEncoder(c, config.tactile_size, config.tactile_keypoints)
                        if config.tactile_keypoints else PooledEncoder(c, config.tactile_size))
        self.posterior = GaussianHead(self.encoder.features, config.z_dim, config.hidden,
                                      linear_skip=config.linear_skip)  # q(z|I_z)
        self.decoder = ConvDecoder(config.z_dim, c, config.tactile_size)  # p(I_z|z)
        self.insertion = GaussianHead(config.z_dim, config.latent_dim, config.hidden, init_std=config.internal_sigma_g,
                                      linear_skip=config.linear_skip)  # p(x_g|z)
        self.pivot = None
        if config.latent_dim == 3 and config.rigid_insertion:
            self.pivot = nn.Parameter(torch.zeros(2))  # p_0, internal units
            self.yaw_unit = config.axis_units[2]  # rad per internal unit of the yaw

    def insertion_of(self, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """p(x_g|z): mean and std (..., D), internal units.

        With a yaw (``rigid_insertion``) the head gives the yaw θ_g and a vector v, and the mean's X and
        Y are p_0 + R(θ_g) v: the plug turns with the hand, so the TCP that puts its tip on the socket
        moves by the grasp's offset turned by the insertion yaw. Affine in the offsets only in the
        hand's frame, the map is a product of offset and yaw in the latent's (docs/experiments.md#full-pose).
        """
        mean, std = self.insertion(z)
        if self.pivot is None:
            return mean, std
        xy = self.pivot + turned(mean[..., :2], mean[..., 2] * self.yaw_unit)
        return torch.cat([xy, mean[..., 2:]], -1), std

    def insertion_mean(self, tactile: torch.Tensor) -> torch.Tensor:
        """E[p(x_g|z)] at z = E[q(z|I_z)], internal units (N, D)."""
        z_mean, _ = self.posterior(self.encoder(tactile))
        return self.insertion_of(z_mean)[0]

    def tactile_posterior(self, tactile: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """q(z|I_z): mean and std (B, z_dim) of tactile images (B, C, S, S)."""
        return self.posterior(self.encoder(tactile))

    def terms(self, tactile: torch.Tensor, image_goal: torch.Tensor, q_goal: tuple[torch.Tensor, torch.Tensor],
              camera_nll: CameraNLL, generator: torch.Generator | None) -> dict[str, torch.Tensor]:
        """:func:`lz` with its noise drawn from ``generator``."""
        return lz(self, tactile, image_goal, q_goal, camera_nll, lz_noise(self, len(tactile), generator))
