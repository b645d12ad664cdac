"""The test-mode switch: one environment variable that shortens runs under CI.

`make test` sets ``TSNVAE_LITE_TEST=1``. Notebooks ask the library for sizes through
:func:`pick`, so a student and CI execute the same notebook text: the student gets the
paper's full setting, CI a short run that still shows the effect.
"""

from __future__ import annotations

import os
from typing import TypeVar

ENV_VAR = "TSNVAE_LITE_TEST"
_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"", "0", "false", "no", "off"}

T = TypeVar("T")


def is_test_mode() -> bool:
    """True when ``TSNVAE_LITE_TEST`` asks for short runs."""
    value = os.environ.get(ENV_VAR, "").strip().lower()
    if value in _TRUE:
        return True
    if value in _FALSE:
        return False
    raise ValueError(
        f"{ENV_VAR}={os.environ[ENV_VAR]!r} is not understood: set it to 1 for short test runs, "
        f"or 0 (or unset it) for the full setting."
    )


def pick(full: T, test: T) -> T:
    """Return ``test`` in test mode and ``full`` otherwise."""
    return test if is_test_mode() else full


def describe() -> str:
    """One line for a notebook to print, so the reader knows which setting ran."""
    if is_test_mode():
        return f"Test mode ({ENV_VAR}=1): short runs, the figures only show the trend."
    return "Full setting: the paper's sizes (set TSNVAE_LITE_TEST=1 for short test runs)."
