"""tsnvae-lite: Tactile-Sensitive NewtonianVAE (Okumura et al., IROS 2022) on a laptop CPU.

Importing the package chooses headless rendering before anything imports MuJoCo
(see :mod:`tsnvae_lite.gl`), so every notebook and command renders without a desktop.
"""

from tsnvae_lite import gl as _gl

_gl.choose_backend()

__version__ = "0.1.0"
