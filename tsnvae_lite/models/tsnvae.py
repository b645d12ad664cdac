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

The tactile branch (L_z, eq:additional_kl) is in :mod:`tsnvae_lite.models.tactile`.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from tsnvae_lite.models import tactile
from tsnvae_lite.models.base import Batch, TransitionNoise, WorldModel, transition_noise
from tsnvae_lite.models.config import ModelConfig
from tsnvae_lite.models.distributions import gaussian_kl, rsample
from tsnvae_lite.models.tactile import LzNoise
from tsnvae_lite.models.transition import transition_mean


class TSNVAE(WorldModel):
    """TS-NVAE and its two ablations (``ts-nvae-sigma1``, ``ts-nvae-noaddkl``)."""

    def __init__(self, config: ModelConfig):
        if config.transition != "velocity":
            raise ValueError(f"TS-NVAE uses the velocity transition (eq:transition_prior); got {config.transition!r}.")
        super().__init__(config)

    def loss(self, batch: Batch,
             generator: torch.Generator | None = None) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        if self.training and self.config.moves_walks:
            return self.moved_walks_loss(batch, generator)
        posterior = self.camera_posterior_of(batch.camera)  # q(x_t|I_t), t = 0..H
        noise = objective_noise(self, batch, generator)
        total, terms = objective(self, batch, posterior, noise)
        if self.config.walk_kl:
            x = posterior[0] + posterior[1] * noise.camera.posterior
            terms["walk_kl"] = walk_kl(x, posterior, batch.action, self.config.dt, self.config.sigma_x / self.unit)
            total = total + terms["walk_kl"]
        return total, terms

    def moved_walks_loss(self, batch: Batch,
                         generator: torch.Generator | None) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """The kit's training loss with moved walks (``camera_shift``, ``camera_warp``): the second half of the batch
        moved in the image, for L_x alone (docs/departures.md)."""
        kept = len(batch.camera) - len(batch.camera) // 2
        own = Batch(batch.camera[:kept], batch.action[:kept], None if batch.tactile is None else batch.tactile[:kept])
        walks = batch.camera[kept:]
        if self.config.camera_warp:
            moves = self.warp_moves(len(walks), generator, walks.device)
            if self.config.latent_dim == 3:  # the camera turns with the tool
                moves = self.turned_moves(moves, batch.action[kept:])
            moved = self.warped_sequences(walks, moves)
        else:
            moved = self.shifted_sequences(walks, generator)
        camera = torch.empty_like(batch.camera)  # keeps the batch's channels-last layout, which torch.cat would drop
        camera[:kept], camera[kept:] = own.camera, moved
        batch = Batch(camera, batch.action)
        posterior = self.camera_posterior_of(batch.camera)  # q(x_t|I_t), t = 0..H
        noise = transition_noise(self, batch, generator)
        terms = lx(self, batch, posterior, noise)  # eq:Lx
        if self.config.walk_kl:
            x = posterior[0] + posterior[1] * noise.posterior
            terms["walk_kl"] = walk_kl(x, posterior, batch.action, self.config.dt, self.config.sigma_x / self.unit)
        moved_posterior = (posterior[0][kept:], posterior[1][kept:])
        terms.update(self.tactile_terms(own, (posterior[0][:kept], posterior[1][:kept]), generator))  # eq:Lz
        if self.config.warp_kl:
            terms["warp_kl"] = warp_kl(self, walks, moves, moved_posterior, generator)
        return sum(terms.values()), terms


@dataclass(frozen=True)
class ObjectiveNoise:
    """The randomness of one estimate of TS-NVAE's objective: eq:Lx's draws, then eq:Lz's (None without the branch)."""

    camera: TransitionNoise
    tactile: LzNoise | None


def objective_noise(model: WorldModel, batch: Batch, generator: torch.Generator | None = None) -> ObjectiveNoise:
    """The noise of one estimate of :func:`objective` for ``batch``, from ``generator``."""
    camera = transition_noise(model, batch, generator)
    branch = model.tactile_branch
    return ObjectiveNoise(camera, None if branch is None else tactile.lz_noise(branch, len(batch.camera), generator))


def objective(model: WorldModel, batch: Batch, posterior: tuple[torch.Tensor, torch.Tensor],
              noise: ObjectiveNoise) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """TS-NVAE's objective on a batch of episodes, L_x + L_z (eq:Lx, eq:Lz, and eq:additional_kl where the variant
    has it): the total, nats a sequence, and its terms. ``posterior`` is q(x_t|I_t) of every frame; the first frame
    of each episode is its I_g."""
    terms = lx(model, batch, posterior, noise.camera)
    if noise.tactile is not None:
        q_goal = (posterior[0][:, 0], posterior[1][:, 0])  # q(x_g|I_g): I_0 is I_g ("Data collection")
        terms.update(tactile.lz(model.tactile_branch, model.tactile_images(batch), batch.camera[:, 0], q_goal,
                                model.camera_nll, noise.tactile))
    return sum(terms.values()), terms


def lx(model: WorldModel, batch: Batch, posterior: tuple[torch.Tensor, torch.Tensor],
       noise: TransitionNoise) -> dict[str, torch.Tensor]:
    """L_x (eq:Lx) of a batch, nats a sequence: {"nll": the image term decoded from the transition prior's
    draw, "kl": the transition KL}, with the prior of eq:transition_prior; ``posterior`` is q(x_t|I_t) of
    every frame, (B, H+1, D) each, and ``noise`` the estimate's draws."""
    x = posterior[0] + posterior[1] * noise.posterior  # E_{q(x_t|I_t)}
    prior_mean = transition_mean(x[:, :-1], batch.action, model.config.dt)  # eq:transition_prior
    return model.transition_terms(batch.camera, posterior, prior_mean, model.config.sigma_x / model.unit, noise)


def warp_kl(model: WorldModel, walks: torch.Tensor, moves: torch.Tensor,
            moved_posterior: tuple[torch.Tensor, torch.Tensor], generator: torch.Generator | None) -> torch.Tensor:
    """KL(q(x'_k|I'_k) ‖ N(x_k + t, σ_x²)), x_k ~ q(x_k|I_k), for one random frame k of each walk (B, H+1, 3,
    S, S) and its view I'_k moved by ``moves`` t (B, 2) m; nats a moved walk.

    L_x ties only differences of latents, so alone it leaves a moved walk's latents free to sit anywhere
    (only the shared decoder places them). The move is known: as a step of eq:transition_prior with
    Δt u = t, it says where the moved walk lies (docs/experiments.md#warp-anchor).
    """
    rows = torch.arange(len(walks), device=walks.device)
    frames = torch.randint(walks.shape[1], (len(walks),), generator=generator, device=walks.device)
    x = rsample(*model.camera_posterior_of(walks[rows, frames]), generator)
    target = x + model.to_internal(moves).to(x.dtype)
    sigma = torch.full_like(target, model.config.sigma_x / model.unit)
    mean, std = moved_posterior[0][rows, frames], moved_posterior[1][rows, frames]
    return gaussian_kl(mean, std, target, sigma).sum(-1).mean()


def walk_kl(x: torch.Tensor, posterior: tuple[torch.Tensor, torch.Tensor], action: torch.Tensor, dt: float,
            sigma: float) -> torch.Tensor:
    """The means' part of KL(q(x_{t+k}|I_{t+k}) ‖ N(x_t + Δt Σ_{s<k} u_{t+s}, k σ_x²)), summed over t and k ≥ 2,
    averaged over sequences: k steps of eq:transition_prior compose into that Gaussian exactly.

    The one-step KL barely notices a latent whose scale is off by a percent (one step's error is a
    small part of σ_x); over k steps the error grows k-fold and its cost with it. Only the means
    take part, so the posterior's std stays what the one-step KL makes it.
    """
    steps = action.shape[1]
    reach = torch.cat([torch.zeros_like(action[:, :1]), dt * action.cumsum(1)], 1)  # Δt Σ_{s<t} u_s, t = 0..H
    start, end = torch.triu_indices(steps + 1, steps + 1, offset=2, device=x.device)
    gap = posterior[0][:, end] - x[:, start] - (reach[:, end] - reach[:, start])
    return (gap ** 2 / (2 * sigma ** 2 * (end - start).to(x.dtype))[None, :, None]).sum((1, 2)).mean()
