"""Shared test helpers."""

from __future__ import annotations

import os

import tsnvae_lite  # noqa: F401  (chooses headless GL before any test imports mujoco)
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run_kit(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    """Run `python -m tsnvae_lite ARGS` in a fresh interpreter (GL is chosen at import)."""
    full_env = {**os.environ, **(env or {})}
    return subprocess.run([sys.executable, "-m", "tsnvae_lite", *args], capture_output=True, text=True,
                          env=full_env, cwd=ROOT, timeout=300)
