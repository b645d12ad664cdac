"""The students' handout: the kit without its solutions, its tests and the lecturers' guide.

A release folder holds the student notebooks, the library, the assets and the set-up files, so
`make lab` inside it builds its own environment and opens the lessons. The library is there in
full: the lessons fall back on its reference implementations when an exercise is not done, so a
student can read them; the exercises teach by building, and grading checks held-out cases.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from tsnvae_lite import paths

RELEASED = ("README.md", "Makefile", "environment.txt", "pyproject.toml", ".gitignore",
            "assets", "bench", "docs", "notebooks", "tsnvae_lite")
SKIPPED = ("__pycache__", "*.pyc", "*.egg-info", ".ipynb_checkpoints")


def build(out: str | Path, root: Path = paths.ROOT) -> list[Path]:
    """Copy the released files of the kit at ``root`` into the new (or empty) folder ``out``; returns what it wrote."""
    out = Path(out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise ValueError(f"{out}: exists and is not an empty folder; give a new folder for the release.")
    if out.resolve().is_relative_to(root.resolve()) and out.resolve().parts[len(root.resolve().parts)] in RELEASED:
        raise ValueError(f"{out}: inside the kit's own {out.resolve().relative_to(root.resolve()).parts[0]}/; "
                         f"give a folder elsewhere.")
    out.mkdir(parents=True, exist_ok=True)
    for name in RELEASED:
        source = root / name
        if source.is_dir():
            shutil.copytree(source, out / name, ignore=shutil.ignore_patterns(*SKIPPED))
        elif source.is_file():
            shutil.copy2(source, out / name)
    return sorted(p for p in out.rglob("*") if p.is_file())
