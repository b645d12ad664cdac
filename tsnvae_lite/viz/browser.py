"""Headless Chromium: a screenshot of a static view, to check in tests what a student would see.

WebGL runs on the CPU through SwiftShader. The network flags keep Chromium from reaching out
at start (a closed network refuses it, many connections at a time).
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

FLAGS = ("--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-quic", "--no-first-run", "--hide-scrollbars", "--virtual-time-budget=10000")
INSTALL = "install Debian's chromium (sudo apt-get install -y chromium), or open the HTML file in any browser"


class BrowserError(RuntimeError):
    """No browser, or the browser failed; the message says what to do."""


def find_chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def screenshot(html: str | Path, width: int = 800, height: int = 600, timeout: float = 120) -> np.ndarray:
    """Render the page at ``html`` (a file) headless and return its pixels, (height, width, 3) uint8."""
    from PIL import Image

    chromium = find_chromium()
    if chromium is None:
        raise BrowserError(f"No Chromium on this machine to take the screenshot: {INSTALL}.")
    with tempfile.TemporaryDirectory() as tmp:
        png = Path(tmp) / "shot.png"
        command = [chromium, *FLAGS, f"--user-data-dir={tmp}/profile", f"--window-size={width},{height}",
                   f"--screenshot={png}", Path(html).resolve().as_uri()]
        result = subprocess.run(command, capture_output=True, text=True, timeout=timeout)
        if not png.exists():
            raise BrowserError(f"Chromium wrote no screenshot (exit {result.returncode}): {result.stderr[-500:]}")
        return np.asarray(Image.open(png).convert("RGB"))
