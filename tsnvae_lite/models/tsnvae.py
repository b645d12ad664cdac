"""Tactile-Sensitive NewtonianVAE (the paper's section "Tactile-Sensitive NewtonianVAE").

The loss is L_x + L_z:

- L_x (eq:Lx): a NewtonianVAE ELBO whose transition prior is simplified to
  p(x_{t+1}|x_t, u_t) = N(x_t + Δt u_t, σ_x²) (eq:transition_prior), u_t the commanded Cartesian
  velocity. The latent then has the axes and the scale of the robot's Cartesian space, and
  σ_x = 1e-4 m (the UR5e's repeatability) makes that binding: a latent off by 0.1 mm costs 0.5 nat.
- L_z (eq:Lz): a tactile VAE-like branch q(z|I_z), p(I_z|z) and an insertion-position model
  p(x_g|z); x_g drawn from p(x_g|z) must decode to I_g (= I_0, the first camera image of an
  episode) through the camera decoder shared with L_x, and q(x_g|I_g) must agree with p(x_g|z).
- eq:additional_kl: both q(x_g|I_g) and p(x_g|z) are pulled to N(0, σ_g²), σ_g = 1.5 mm, the grasp
  pose variation: it fixes the latent's origin at the mean insertion position.
"""

from __future__ import annotations

import torch
from torch import nn

from tsnvae_lite.models.base import Batch, WorldModel
from tsnvae_lite.models.config import ModelConfig
from tsnvae_lite.models.distributions import gaussian_kl, gaussian_log_likelihood, rsample
from tsnvae_lite.models.networks import ConvDecoder, GaussianHead, PooledEncoder
from tsnvae_lite.models.transition import transition_mean


def additional_kl(mean_q: torch.Tensor, std_q: torch.Tensor, mean_p: torch.Tensor, std_p: torch.Tensor,
                  sigma_g: float) -> torch.Tensor:
    """eq:additional_kl: KL(q(x_g|I_g) ‖ N(0, σ_g²)) + KL(p(x_g|z) ‖ N(0, σ_g²)), summed over the last axis.

    ``mean_q, std_q`` are q(x_g|I_g), ``mean_p, std_p`` are p(x_g|z), all (..., D) in one unit with σ_g.
    """
    zero, sigma = torch.zeros_like(mean_q), torch.full_like(std_q, sigma_g)
    return (gaussian_kl(mean_q, std_q, zero, sigma) + gaussian_kl(mean_p, std_p, zero, sigma)).sum(-1)


class TactileBranch(nn.Module):
    """q(z|I_z), p(I_z|z) and p(x_g|z); its :meth:`terms` are L_z (eq:Lz) and eq:additional_kl."""

    def __init__(self, config: ModelConfig):
        super().__init__()
        self.config = config
        c = config.tactile_channels
        self.encoder = PooledEncoder(c, config.tactile_size)  # the paper's "simple CNN": pooling, not pretrained
        # q(z|I_z). Its std starts at 1, which drowns z's mean for the first ~1000 steps (eq:Lz has no KL on z,
        # so only Adam shrinks it). Starting it at 0.01 sped those steps up with the camera frozen, as in
        # bench/bench_tactile_branch.py (validation X, x_g against the reading, after 875 steps: 0.99 and 0.57 mm
        # against 1.56 and 1.63, two seeds), but not a joint run (x_g error 0.46 against 0.39 mm, 2437 steps).
        self.posterior = GaussianHead(self.encoder.features, config.z_dim, config.hidden, linear_skip=config.linear_skip)
        self.decoder = ConvDecoder(config.z_dim, c, config.tactile_size)  # p(I_z|z)
        sigma_g = config.sigma_g / config.internal_unit
        self.insertion = GaussianHead(config.z_dim, config.latent_dim, config.hidden, init_std=sigma_g,
                                      linear_skip=config.linear_skip)  # p(x_g|z)

    def insertion_mean(self, tactile: torch.Tensor) -> torch.Tensor:
        """E[p(x_g|z)] at z = E[q(z|I_z)], internal units (N, D)."""
        z_mean, _ = self.posterior(self.encoder(tactile))
        return self.insertion(z_mean)[0]

    def terms(self, tactile: torch.Tensor, image_goal: torch.Tensor, q_goal: tuple[torch.Tensor, torch.Tensor],
              camera: WorldModel, generator: torch.Generator | None) -> dict[str, torch.Tensor]:
        """The terms of eq:Lz (and eq:additional_kl if configured), each averaged over the episodes.

        tactile (B, C, S, S) is I_z, image_goal (B, 3, S, S) is I_g, q_goal is q(x_g|I_g) (B, D).
        """
        z_mean, z_std = self.posterior(self.encoder(tactile))
        z = rsample(z_mean, z_std, generator)  # E_{q(z|I_z)}
        tactile_mean = self.decoder(z)
        tactile_nll = -gaussian_log_likelihood(tactile, tactile_mean, self.config.sigma_tactile).sum((1, 2, 3))
        g_mean, g_std = self.insertion(z)  # p(x_g|z)
        x_goal = rsample(g_mean, g_std, generator)  # E_{p(x_g|z)}
        terms = {"z_nll": tactile_nll.mean(),  # −log p(I_z|z)
                 "g_nll": camera.camera_nll(image_goal, x_goal).mean(),  # −log p(I_g|x_g)
                 "g_kl": gaussian_kl(*q_goal, g_mean, g_std).sum(-1).mean()}  # KL(q(x_g|I_g) ‖ p(x_g|z))
        if self.config.additional_kl:
            sigma_g = self.config.sigma_g / self.config.internal_unit
            terms["add_kl"] = additional_kl(*q_goal, g_mean, g_std, sigma_g).mean()
        return terms


class TSNVAE(WorldModel):
    """TS-NVAE and its two ablations (``ts-nvae-sigma1``, ``ts-nvae-noaddkl``)."""

    def __init__(self, config: ModelConfig):
        if config.transition != "velocity":
            raise ValueError(f"TS-NVAE uses the velocity transition (eq:transition_prior); got {config.transition!r}.")
        super().__init__(config)

    def loss(self, batch: Batch, generator: torch.Generator | None = None) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        posterior = self.camera_posterior_of(batch.camera)  # q(x_t|I_t), t = 0..H
        x = rsample(*posterior, generator)  # E_{q(x_t|I_t)}
        prior_mean = transition_mean(x[:, :-1], batch.action, self.config.dt)  # eq:transition_prior
        sigma_x = self.config.sigma_x / self.unit
        terms = self.transition_terms(batch.camera[:, 1:], prior_mean, sigma_x, generator)  # eq:Lx
        terms.update(self.tactile_terms(batch, posterior, generator))  # eq:Lz, eq:additional_kl
        return sum(terms.values()), terms
