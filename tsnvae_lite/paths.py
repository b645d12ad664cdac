"""Where the kit's folders are, computed once from this file's place in the repository."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]  # the repository: tsnvae_lite/, assets/, notebooks/, ...
LIBRARY = ROOT / "tsnvae_lite"  # this package
ASSETS = ROOT / "assets"  # MuJoCo scene files
SOLUTIONS = ROOT / "solutions"  # the complete notebooks, the single source
NOTEBOOKS = ROOT / "notebooks"  # the student notebooks generated from them
BENCH = ROOT / "bench"  # benchmarks printing `name: value unit` lines
RECORD = ROOT / "record"  # the scripts behind the entries of docs/experiments.md
DOCS = ROOT / "docs"
REFERENCE_RESULTS = DOCS / "results"  # the committed Table I the README shows
LESSON_RUNS = ROOT / "runs" / "lessons"  # trained runs the lessons reuse
