"""`python -m tsnvae_lite doctor`: is this machine ready for the kit, and if not, what to do."""

from __future__ import annotations

import platform
import shutil
from dataclasses import dataclass, field
from importlib import metadata

from tsnvae_lite import gl, runmode

PACKAGES = ("numpy", "torch", "mujoco", "mink", "meshcat", "matplotlib", "ipywidgets", "jupyterlab", "nbmake")
INSTALL_FIX = "run `make lab` (or `make test`), which builds .venv from environment.txt"


@dataclass(frozen=True)
class Finding:
    name: str
    value: str
    ok: bool = True
    fix: str = ""


@dataclass
class Report:
    findings: list[Finding] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return all(f.ok for f in self.findings)

    def lines(self) -> list[str]:
        out = []
        for f in self.findings:
            out.append(f"{'ok ' if f.ok else 'BAD'} {f.name}: {f.value}")
            if not f.ok:
                out.append(f"    fix: {f.fix}")
        out.append("All checks passed." if self.ok else "Some checks failed; each says its fix above.")
        return out

    def __str__(self) -> str:
        return "\n".join(self.lines())


def _packages() -> list[Finding]:
    found = []
    for name in PACKAGES:
        try:
            found.append(Finding(name, metadata.version(name)))
        except metadata.PackageNotFoundError:
            found.append(Finding(name, "not installed", ok=False, fix=INSTALL_FIX))
    return found


def _render() -> Finding:
    try:
        probe = gl.probe_render()
    except gl.RenderError as err:
        return Finding("render", "failed", ok=False, fix=str(err))
    except ImportError as err:
        return Finding("render", f"mujoco does not import ({err})", ok=False, fix=INSTALL_FIX)
    return Finding("render",
                   f"MUJOCO_GL={probe.backend}, 64x64 test frame drawn, {probe.frames_per_second:.0f} frames/s")


def _torch() -> list[Finding]:
    try:
        import torch
    except ImportError as err:
        return [Finding("torch device", f"torch does not import ({err})", ok=False, fix=INSTALL_FIX)]
    device = f"cuda ({torch.cuda.get_device_name(0)})" if torch.cuda.is_available() else "cpu"
    return [Finding("torch threads", str(torch.get_num_threads())), Finding("torch device", device)]


def report() -> Report:
    """Check everything; never raises."""
    findings = [Finding("python", platform.python_version())]
    findings += _packages()
    findings.append(_render())
    findings += _torch()
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    findings.append(Finding("chromium (browser tests only)", chromium or "not found, browser tests will skip"))
    findings.append(Finding("mode", runmode.describe()))
    return Report(findings)
