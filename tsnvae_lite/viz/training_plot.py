"""Watching a model learn: a lesson's trainings drawn live in the notebook, and what their histories show.

:class:`TrainingPlot` is the ``report`` of :func:`tsnvae_lite.train.train`: one figure for all the runs
of a lesson, a row each (the joint steps' loss terms, the latent's r per axis on the validation
episodes, the tactile phase's terms), redrawn as a PNG in place every few seconds of wall time. It only
reads the run's :class:`~tsnvae_lite.train.History`, so the training's numbers are the same with it
or without; outside a Jupyter kernel it does nothing. A run picked up rather than trained draws the
same figure from the history its checkpoint keeps. :func:`first_r_above` and :func:`half_fall_steps`
read a history for the lessons' questions.
"""

from __future__ import annotations

import functools
import io
import time
from typing import Callable

import numpy as np

from tsnvae_lite.train import History, Report

EVERY_S = 5.0  # s of wall time between redraws
MOST_DRAWING = 0.03  # the largest share of the wall time redrawing takes: slower redraws come further apart


def notebook_display() -> Callable | None:
    """IPython's ``display`` in a Jupyter kernel (JupyterLab, nbmake); None elsewhere (a script, a terminal)."""
    try:
        from IPython import get_ipython
    except ImportError:
        return None
    shell = get_ipython()
    if shell is None or getattr(shell, "kernel", None) is None:
        return None
    from IPython.display import display

    return display


class TrainingPlot:
    """One figure for the runs of a lesson, redrawn in place as they train (``reporter(label)`` each).

    ``display`` is IPython's ``display`` (the default, in a kernel) or anything called alike:
    ``display(image, display_id=True)`` returns a handle whose ``update(image)`` redraws it. Redraws
    come ``every_s`` apart, or further where drawing would take more than ``most_drawing`` of the time.
    """

    def __init__(self, title: str, every_s: float = EVERY_S, display: Callable | None = None,
                 most_drawing: float = MOST_DRAWING):
        if not every_s >= 0 or not 0 < most_drawing <= 1:
            raise ValueError(f"every_s={every_s!r}, most_drawing={most_drawing!r}: give 0 or more seconds between "
                             f"redraws, and a share of the time above 0, at most 1.")
        self.title, self.every_s, self.most_drawing = title, every_s, most_drawing
        self.display = display if display is not None else notebook_display()
        self.histories: dict[str, History] = {}
        self._handle = None
        self._rows: dict[str, tuple[tuple, np.ndarray]] = {}  # label: (what was drawn, its pixels)
        self._next = 0.0  # time.monotonic() of the next redraw

    def reporter(self, label: str) -> Report:
        """The ``report`` of :func:`tsnvae_lite.train.train` for the run shown as ``label``."""
        return functools.partial(self.update, label)

    def update(self, label: str, history: History, final: bool = False) -> None:
        """Take ``label``'s history so far; redraw if the last redraw is old enough, or ``final``."""
        if self.display is None:
            return
        self.histories[label] = history
        started = time.monotonic()
        if not final and started < self._next:
            return
        from IPython.display import Image

        image = Image(data=self.png(), format="png")
        if self._handle is None:
            self._handle = self.display(image, display_id=True)
        else:
            self._handle.update(image)
        took = time.monotonic() - started
        self._next = started + max(self.every_s, took / self.most_drawing)

    def png(self) -> bytes:
        """The figure of the histories taken so far, as PNG bytes: a row each run, stacked. A row whose
        history has not grown since it was last drawn (a finished run's) is not drawn again."""
        from PIL import Image as PILImage

        pixels = []
        for index, (label, history) in enumerate(self.histories.items()):
            drawn = (index, len(history.loss), len(history.r or ()), len(history.tactile), history.r is None)
            if self._rows.get(label, (None,))[0] != drawn:
                canvas = figure(label, history, self.title if index == 0 else "").canvas
                canvas.draw()
                self._rows[label] = drawn, np.asarray(canvas.buffer_rgba())[..., :3].copy()
            pixels.append(self._rows[label][1])
        buffer = io.BytesIO()
        PILImage.fromarray(np.concatenate(pixels)).save(buffer, format="png")
        return buffer.getvalue()


WIDTH_IN, ROW_IN, TITLE_IN, DPI = 12.6, 2.8, 0.35, 72  # a row of the plot, the overall title above the first


def figure(label: str, history: History, title: str = ""):
    """One run's row of the plot, a matplotlib Figure (no pyplot, so no GUI): the joint steps' loss terms,
    r per axis on the validation episodes and, for a run with a tactile branch, its phase's terms."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    above = TITLE_IN if title else 0.0
    height = ROW_IN + above
    shown = Figure(figsize=(WIDTH_IN, height), dpi=DPI)
    FigureCanvasAgg(shown)
    axes = shown.subplots(1, 3 if history.tactile_phase_steps else 2)
    # margins in inches, fixed: a layout engine would double the time a redraw takes
    shown.subplots_adjust(left=0.06, right=0.98, bottom=0.55 / height, top=1 - (0.3 + above) / height, wspace=0.25)
    _terms(axes[0], history.columns, history.loss, f"{label}: joint steps", history.steps)
    _r(axes[1], history, label)
    if history.tactile_phase_steps:
        _terms(axes[2], history.tactile_columns, history.tactile, f"{label}: tactile phase",
               history.tactile_phase_steps)
    if title:
        shown.suptitle(title, fontsize=11)
    return shown


def _terms(ax, columns: list[str], rows: list[list[float]], title: str, planned: int) -> None:
    """Each loss term against the step, on a symmetric log scale (the image terms can be negative)."""
    data = np.asarray(rows, dtype=np.float64).reshape(-1, len(columns))
    for i, name in enumerate(columns[1:], 1):
        ax.plot(data[:, 0], data[:, i], lw=1.2 if name == "loss" else 0.9, label=name,
                color="k" if name == "loss" else None)
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set_xlim(0, planned)
    done = int(data[-1, 0]) if len(data) else 0
    ax.set_title(f"{title}, step {done} of {planned}", fontsize=9, y=1.0)
    ax.set_xlabel("step")
    ax.set_ylabel("nats (symlog)")
    if len(data):
        ax.legend(fontsize=6, ncol=2, loc="upper right", framealpha=0.5)


def _r(ax, history: History, label: str) -> None:
    """r per axis of the latent against the true position, on the validation episodes."""
    ax.set_xlim(0, history.steps)
    ax.set_ylim(-1.05, 1.05)
    ax.axhline(0.0, color="0.8", lw=0.8)
    ax.set_xlabel("step")
    ax.set_ylabel("r (validation)")
    if history.r is None:
        ax.set_title(f"{label}: r not recorded (trained without r)", fontsize=9, y=1.0)
        return
    data = np.asarray(history.r, dtype=np.float64)
    for axis in range(data.shape[1] - 1 if data.ndim == 2 else 0):
        ax.plot(data[:, 0], data[:, axis + 1], marker=".", label=f"r {('X', 'Y', 'yaw')[axis]}")
    latest = ", ".join(f"{v:.3f}" for v in data[-1, 1:]) if len(data) else "first value to come"
    ax.set_title(f"{label}: r = {latest}", fontsize=9, y=1.0)
    if len(data):
        ax.legend(fontsize=7, loc="lower right")


def first_r_above(history: History, threshold: float = 0.9) -> list[int | None]:
    """Per latent axis, the first recorded step where |r| reached ``threshold`` (a flipped axis counts);
    None where it never did."""
    if history.r is None:
        raise ValueError(f"this {history.variant} run recorded no r as it trained (a run prepared before the kit "
                         f"kept r): delete its folder in runs/lessons/ and train it again to record it.")
    data = np.abs(np.asarray(history.r, dtype=np.float64))
    axes = data.shape[1] - 1 if data.ndim == 2 else 0
    return [next((int(row[0]) for row in data if row[axis + 1] >= threshold), None) for axis in range(axes)]


def half_fall_steps(history: History, tactile: bool = False) -> dict[str, int | None]:
    """Per loss term, the first step by which it had come half of its way down from its first row to its
    lowest: which term falls first. None for a term that ended no lower than its first row (it rose).
    ``tactile``: of the tactile phase's terms instead of the joint steps'."""
    columns, rows = (history.tactile_columns, history.tactile) if tactile else (history.columns, history.loss)
    data = np.asarray(rows, dtype=np.float64).reshape(-1, len(columns))
    found = {}
    for i, name in enumerate(columns[1:], 1):
        if not len(data) or data[-1, i] >= data[0, i]:
            found[name] = None
            continue
        halfway = data[0, i] - (data[0, i] - data[:, i].min()) / 2
        found[name] = int(data[np.argmax(data[:, i] <= halfway), 0])
    return found
