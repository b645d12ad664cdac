"""The practical ranges of the kit's numbers, and command-line values checked against them.

A value outside its range is refused before any work, in the unit the user typed, with the range:
a seed that no generator takes, more threads than cores, NaN or infinity anywhere.
"""

from __future__ import annotations

import argparse
import math
import os
from typing import Callable

SEEDS = 2 ** 32  # seeds run from 0 to this, not included: numpy, torch and random all take them
START_RANGE = 0.02  # m: insertion trials start at most this far from the insertion position in X and Y, so
#                     that starts stay inside the ±25 mm workspace whatever the grasp


def check_seed(seed: int, name: str = "seed") -> None:
    """Raise ValueError unless ``seed`` is a whole number in [0, :data:`SEEDS`)."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < SEEDS:
        raise ValueError(f"{name}={seed!r}: give a whole number from 0 to {SEEDS - 1}.")


def cores() -> int:
    """The CPU cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def number(kind: type, low: float, high: float, unit: str = "", above_low: bool = False) -> Callable[[str], float]:
    """An argparse ``type``: ``kind(text)``, finite, in [low, high] (or (low, high] with ``above_low``)."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{text!r} is not {'a whole number' if kind is int else 'a number'}") from None
        inside = (value > low if above_low else value >= low) and value <= high
        if not (math.isfinite(value) and inside):
            show = (lambda v: str(int(v))) if kind is int else (lambda v: f"{v:g}")
            bounds = f"{'above' if above_low else 'from'} {show(low)} {'up ' if above_low else ''}to {show(high)}"
            raise argparse.ArgumentTypeError(f"{text}{' ' + unit if unit else ''} is outside its range: give a "
                                             f"{'whole ' if kind is int else ''}number {bounds}"
                                             f"{' ' + unit if unit else ''}")
        return value

    parse.__name__ = kind.__name__
    return parse


def seed() -> Callable[[str], int]:
    return number(int, 0, SEEDS - 1)
