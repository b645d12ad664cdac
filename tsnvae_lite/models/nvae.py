"""NewtonianVAE (Jaques, Burke and Hospedales, CVPR 2021), the paper's baselines (section "NewtonianVAE").

The latent x_t follows a double integrator driven by an *acceleration* u_t:

    v_t     = (x_t − x_{t−1}) / Δt                                 (v_0 = 0: the arm rests at I_0)
    v_{t+1} = v_t + Δt (A x_t + B v_t + C u_t)                     eq:nvae_vt
    p(x_{t+1}|x_t, u_t; v_{t+1}) = N(x_t + Δt v_{t+1}, σ²)          eq:nvae_trans

with A = diag f_A, log(−B) = diag f_B, log C = diag f_C (networks of x_t, v_t, u_t; ``nvae-trainabc``)
or A = 0, B = 0, C = 1 (``nvae``). Training maximises the ELBO eq:nvae_elbo, plus the extra
KL(q(x|I) ‖ N(0, 1)) used in the small-data setting, σ = 1 throughout: no domain knowledge.
``nvae-tactile`` adds TS-NVAE's tactile loss L_z (eq:Lz) to it.
"""

from __future__ import annotations

import torch
from torch import nn

from tsnvae_lite.models.base import Batch, WorldModel, standard_normal_kl, transition_noise
from tsnvae_lite.models.config import ModelConfig
from tsnvae_lite.models.networks import MLP
from tsnvae_lite.models.transition import acceleration_from_velocity, finite_velocity, newtonian_transition_mean


class TransitionMatrices(nn.Module):
    """The diagonals of A, B, C (eq:nvae_vt): fixed at 0, 0, 1, or from networks of (x_t, v_t, u_t).

    B < 0 and C > 0 by construction (log(−B) and log C are what the networks output): that sign
    structure, with the diagonal form, is what makes the latent axis-aligned and P-controllable.
    The networks start at A = 0, B = −1, C = 1 (zero last layer).
    """

    def __init__(self, config: ModelConfig):
        super().__init__()
        d = config.latent_dim
        self.trainable = config.trainable_abc
        if self.trainable:
            self.f_a, self.f_b, self.f_c = (MLP(3 * d, d, config.hidden) for _ in range(3))
            for f in (self.f_a, self.f_b, self.f_c):
                nn.init.zeros_(f.net[-1].weight)
                nn.init.zeros_(f.net[-1].bias)

    def forward(self, x: torch.Tensor, v: torch.Tensor, u: torch.Tensor):
        if not self.trainable:
            return 0.0, 0.0, 1.0
        inputs = torch.cat([x, v, u], dim=-1)
        return self.f_a(inputs), -torch.exp(self.f_b(inputs)), torch.exp(self.f_c(inputs))


class NewtonianVAE(WorldModel):
    """``nvae``, ``nvae-trainabc`` and ``nvae-tactile``."""

    def __init__(self, config: ModelConfig):
        if config.transition != "newtonian":
            raise ValueError(f"NewtonianVAE uses the Newtonian transition (eq:nvae_trans); got {config.transition!r}.")
        super().__init__(config)
        self.matrices = TransitionMatrices(config)

    def loss(self, batch: Batch,
             generator: torch.Generator | None = None) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        dt = self.config.dt
        posterior = self.camera_posterior_of(batch.camera)  # q(x_t|I_t), t = 0..H
        noise = transition_noise(self, batch, generator)
        # E_{q(x_t|I_t) q(x_{t-1}|I_{t-1})}: one draw a frame, used twice
        x = posterior[0] + posterior[1] * noise.posterior
        u = acceleration_from_velocity(batch.action, dt)  # the baselines' action is an acceleration
        x_t = x[:, :-1]
        x_prev = torch.cat([x[:, :1], x[:, :-2]], dim=1)  # x_{-1} := x_0, so v_0 = 0
        v_t = finite_velocity(x_t, x_prev, dt)
        a, b, c = self.matrices(x_t, v_t, u)
        prior_mean, _ = newtonian_transition_mean(x_t, v_t, u, dt, a, b, c)  # eq:nvae_trans, eq:nvae_vt
        sigma = self.config.sigma_x / self.unit
        terms = self.transition_terms(batch.camera, posterior, prior_mean, sigma, noise)  # eq:nvae_elbo
        if self.config.standard_normal_kl:
            terms["n01_kl"] = standard_normal_kl(posterior, 1.0 / self.unit)  # KL(q(x|I) ‖ N(0, 1)), 1 m
        terms.update(self.tactile_terms(batch, posterior, generator))  # nvae-tactile: eq:Lz
        return sum(terms.values()), terms
