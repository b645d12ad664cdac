"""Diagonal Gaussians: the only distribution family the world models use.

The paper: "All posterior and prior were modeled as Gaussian distribution." Every term of the
objectives (eq:nvae_elbo, eq:Lx, eq:Lz, eq:additional_kl) is either a Gaussian log-likelihood or a
KL divergence between two Gaussians, written here once, in closed form, element by element.
The callers sum over the dimensions they mean.
"""

from __future__ import annotations

import math

import torch

LOG_2PI = math.log(2.0 * math.pi)


def gaussian_kl(mean_q: torch.Tensor, std_q: torch.Tensor, mean_p: torch.Tensor, std_p: torch.Tensor) -> torch.Tensor:
    """KL(N(mean_q, std_q²) ‖ N(mean_p, std_p²)), element by element (nats), in closed form.

    KL = log(σ_p/σ_q) + (σ_q² + (μ_q − μ_p)²) / (2 σ_p²) − 1/2.

    Every argument is in the same unit; the KL does not depend on which (scale all four by s and it
    is unchanged), which is what lets the models compute in a well-conditioned internal unit.
    """
    ratio = (std_q / std_p) ** 2
    return 0.5 * (ratio + ((mean_q - mean_p) / std_p) ** 2 - 1.0 - torch.log(ratio))


def gaussian_log_likelihood(x: torch.Tensor, mean: torch.Tensor, std: torch.Tensor | float) -> torch.Tensor:
    """log N(x | mean, std²), element by element (nats). No epsilon anywhere: std must be positive."""
    std = torch.as_tensor(std, dtype=mean.dtype, device=mean.device)
    return -0.5 * (((x - mean) / std) ** 2 + LOG_2PI) - torch.log(std)


def rsample(mean: torch.Tensor, std: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
    """A reparameterised draw mean + std·ε, ε ~ N(0, 1) from ``generator`` (seeded by the caller)."""
    noise = torch.randn(mean.shape, generator=generator, dtype=mean.dtype, device=mean.device)
    return mean + std * noise
