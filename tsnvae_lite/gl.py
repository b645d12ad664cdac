"""Headless OpenGL for MuJoCo: choose the backend before import, and fail with the fix.

MuJoCo reads ``MUJOCO_GL`` once, when it is first imported. On a machine with no desktop
only EGL (through Mesa on a CPU, the driver on a GPU) or OSMesa can render, so the package
sets ``MUJOCO_GL=egl`` at import unless the user chose a backend.
"""

from __future__ import annotations

import os
import sys
import time
import warnings
from dataclasses import dataclass

BACKENDS = ("egl", "osmesa", "glfw")
DEFAULT_BACKEND = "egl"

FIX = (
    "Headless rendering needs EGL: install the Debian packages libegl1 and libgl1-mesa-dri "
    "(sudo apt-get install -y libegl1 libgl1-mesa-dri), or fall back to software OSMesa with "
    "`sudo apt-get install -y libosmesa6` and `export MUJOCO_GL=osmesa` before starting Python."
)


class RenderError(RuntimeError):
    """MuJoCo could not render; the message names the fix."""


def choose_backend() -> str:
    """Set ``MUJOCO_GL`` (and PyOpenGL's platform) unless the user already chose them."""
    backend = os.environ.setdefault("MUJOCO_GL", DEFAULT_BACKEND).strip().lower()
    if backend not in BACKENDS:
        raise RenderError(f"MUJOCO_GL={backend!r} is not a MuJoCo backend; use one of {BACKENDS}. {FIX}")
    if backend in ("egl", "osmesa"):
        os.environ.setdefault("PYOPENGL_PLATFORM", backend)
    if "mujoco" in sys.modules and os.environ.get("MUJOCO_GL") != backend:
        warnings.warn("mujoco was imported before tsnvae_lite; import tsnvae_lite first for headless rendering.",
                      stacklevel=1)
    return backend


def import_mujoco():
    """Import MuJoCo, turning a missing GL library into a :class:`RenderError` with the fix.

    MuJoCo loads its GL backend at import, so a machine without libEGL fails right there with
    an unhelpful AttributeError or OSError from PyOpenGL.
    """
    try:
        import mujoco
    except ModuleNotFoundError as err:
        raise ModuleNotFoundError(f"{err}: run `make lab` or `pip install -r environment.txt`.") from err
    except (ImportError, AttributeError, OSError) as err:
        raise RenderError(f"MuJoCo could not load its {os.environ.get('MUJOCO_GL')} backend ({err}). {FIX}") from err
    return mujoco


def __getattr__(name: str):
    """``from tsnvae_lite.gl import mujoco`` imports MuJoCo with the helpful error above."""
    if name == "mujoco":
        return import_mujoco()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def renderer(model, height: int, width: int):
    """A ``mujoco.Renderer``, or a :class:`RenderError` that says how to make one work."""
    mujoco = import_mujoco()
    try:
        return mujoco.Renderer(model, height, width)
    except Exception as err:  # MuJoCo raises several types, all mean "no GL context"
        raise RenderError(f"MuJoCo could not open a {os.environ.get('MUJOCO_GL')} context ({err}). {FIX}") from err


_PROBE_XML = """
<mujoco>
  <visual><quality shadowsize="0"/></visual>
  <worldbody>
    <light pos="0 0 1"/>
    <geom type="box" size="0.2 0.2 0.01" rgba="0.9 0.1 0.1 1"/>
    <camera name="top" pos="0 0 0.5"/>
  </worldbody>
</mujoco>
"""


@dataclass(frozen=True)
class ProbeResult:
    """What :func:`probe_render` saw: the backend, the mean colour drawn and the frame rate."""

    backend: str
    mean_rgb: tuple[float, float, float]
    frames_per_second: float


def probe_render(size: int = 64, frames: int = 50) -> ProbeResult:
    """Render a red plate and check it came out red; raise :class:`RenderError` otherwise."""
    mujoco = import_mujoco()

    model = mujoco.MjModel.from_xml_string(_PROBE_XML)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with renderer(model, size, size) as r:
        start = time.perf_counter()
        for _ in range(frames):
            r.update_scene(data, "top")
            image = r.render()
        fps = frames / (time.perf_counter() - start)
    mean = tuple(float(c) for c in image.reshape(-1, 3).mean(axis=0))
    if not mean[0] > 2 * max(mean[1], mean[2], 1.0):
        raise RenderError(f"A test render of a red plate came out with mean RGB {mean}, not red. {FIX}")
    return ProbeResult(os.environ.get("MUJOCO_GL", ""), mean, fps)
