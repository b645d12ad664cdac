"""Student notebooks, generated from the complete ones in ``solutions/``.

``solutions/`` is the single source. Each region between ``### BEGIN SOLUTION`` and
``### END SOLUTION`` becomes ``# YOUR CODE HERE`` + ``raise NotImplementedError()`` (nbgrader's
convention, so a lecturer can take the notebooks into nbgrader); in a markdown cell it becomes
``YOUR ANSWER HERE``. Regions must sit inside a function body, so the unsolved notebook still
runs: the function raises only when called, and :func:`tsnvae_lite.teaching.check` catches it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import nbformat

from tsnvae_lite import files, paths

BEGIN = "### BEGIN SOLUTION"
END = "### END SOLUTION"
CODE_STUB = ("# YOUR CODE HERE", "raise NotImplementedError()")
MARKDOWN_STUB = "YOUR ANSWER HERE"


class NotebookError(ValueError):
    """A solution notebook that cannot be turned into a student notebook."""


def _strip_region(source: str, where: str, code: bool) -> str:
    out: list[str] = []
    inside_since: int | None = None
    for number, line in enumerate(source.splitlines(), start=1):
        stripped = line.strip()
        if stripped.startswith(BEGIN):
            if inside_since is not None:
                raise NotebookError(f"{where}, line {number}: {BEGIN!r} inside the region opened at line {inside_since}.")
            inside_since = number
            indent = line[: len(line) - len(line.lstrip())]
            if code and not indent:
                raise NotebookError(
                    f"{where}, line {number}: a solution region at the top level would stop the student notebook; "
                    f"put it inside a function body.")
            out.extend([indent + stub for stub in CODE_STUB] if code else [MARKDOWN_STUB])
        elif stripped.startswith(END):
            if inside_since is None:
                raise NotebookError(f"{where}, line {number}: {END!r} with no {BEGIN!r} before it.")
            inside_since = None
        elif inside_since is None:
            out.append(line)
    if inside_since is not None:
        raise NotebookError(f"{where}, line {inside_since}: {BEGIN!r} is never closed by {END!r}.")
    return "\n".join(out)


def clean(nb: nbformat.NotebookNode) -> nbformat.NotebookNode:
    """The notebook without outputs, execution counts or per-run metadata."""
    for cell in nb.cells:
        cell.metadata.pop("execution", None)
        if cell.cell_type == "code":
            cell.outputs = []
            cell.execution_count = None
    return nb


def student_version(solution_path: Path) -> str:
    """The text of the student notebook made from ``solution_path``."""
    nb = nbformat.read(solution_path, as_version=4)
    for index, cell in enumerate(nb.cells):
        if cell.cell_type in ("code", "markdown"):
            where = f"{solution_path.name}, cell {index}"
            cell.source = _strip_region(cell.source, where, code=cell.cell_type == "code")
    nb.metadata["tsnvae_lite"] = {"generated_from": f"solutions/{solution_path.name}"}
    return nbformat.writes(clean(nb)) + "\n"


@dataclass(frozen=True)
class Layout:
    """Where the two sets of notebooks live."""

    solutions: Path = paths.SOLUTIONS
    notebooks: Path = paths.NOTEBOOKS

    def sources(self) -> list[Path]:
        found = sorted(self.solutions.glob("*.ipynb"))
        if not found:
            raise NotebookError(f"No solution notebooks in {self.solutions}.")
        return found


def build(layout: Layout = Layout()) -> list[Path]:
    """Write every student notebook; return the paths that changed."""
    layout.notebooks.mkdir(parents=True, exist_ok=True)
    changed = []
    for source in layout.sources():
        target = layout.notebooks / source.name
        text = student_version(source)
        if not target.exists() or target.read_text() != text:
            files.write_text(target, text)
            changed.append(target)
    return changed


def stale(layout: Layout = Layout()) -> list[str]:
    """Why ``notebooks/`` does not match ``solutions/``, one line a notebook; empty when it does."""
    problems = []
    expected = {s.name: s for s in layout.sources()}
    for name, source in expected.items():
        target = layout.notebooks / name
        if not target.exists():
            problems.append(f"{target} is missing")
        elif target.read_text() != student_version(source):
            problems.append(f"{target} differs from what solutions/{name} generates")
    for target in sorted(layout.notebooks.glob("*.ipynb")):
        if target.name not in expected:
            problems.append(f"{target} has no source in {layout.solutions}")
    return problems


def dirty(path: Path) -> list[str]:
    """The cells of ``path`` that carry outputs or execution counts."""
    nb = nbformat.read(path, as_version=4)
    return [f"{path.name}, cell {i}: has outputs or an execution count"
            for i, cell in enumerate(nb.cells)
            if cell.cell_type == "code" and (cell.outputs or cell.execution_count is not None)]
