"""The world models: NewtonianVAE (``nvae.py``) and Tactile-Sensitive NewtonianVAE (``tsnvae.py``).

``build("ts-nvae")`` gives a model by the name of its row in the paper's Table I; ``config.py``
holds the settings, ``networks.py`` the encoders and decoders, ``distributions.py`` the Gaussian
KL and log-likelihood every term of the objectives is made of.
"""

from __future__ import annotations

from tsnvae_lite.models.base import Batch, DataShapeError, WorldModel
from tsnvae_lite.models.config import VARIANTS, ModelConfig, variant


def build(config: ModelConfig | str, **overrides) -> WorldModel:
    """A freshly initialised model for a config, or for a variant name with fields overridden."""
    if isinstance(config, str):
        config = variant(config, **overrides)
    elif overrides:
        raise TypeError("pass overrides with a variant name, or change the ModelConfig itself.")
    if config.transition == "newtonian":
        from tsnvae_lite.models.nvae import NewtonianVAE

        return NewtonianVAE(config)
    from tsnvae_lite.models.tsnvae import TSNVAE

    return TSNVAE(config)


__all__ = ["Batch", "DataShapeError", "ModelConfig", "VARIANTS", "WorldModel", "build", "variant"]
