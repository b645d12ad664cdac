"""Student notebooks and nbgrader's source notebooks, generated from the complete ones in ``solutions/``.

``solutions/`` is the single source. Each region between ``### BEGIN SOLUTION`` and
``### END SOLUTION`` becomes ``# YOUR CODE HERE`` + ``raise NotImplementedError()`` (nbgrader's
convention); in a markdown cell it becomes ``YOUR ANSWER HERE``. Regions must sit inside a
function body, so the unsolved notebook still runs: the function raises only when called, and
:func:`tsnvae_lite.teaching.check` catches it. ``### BEGIN HIDDEN TESTS`` regions are removed.
A debugging exercise keeps its fix between ``### BEGIN FIX`` and ``### PLANTED BUG``, and the bug, commented
out, from there to ``### END FIX``: both generated versions carry the bug instead, in an ordinary cell.
Both versions carry nbgrader's cell metadata (:func:`grading_metadata`), points from the catalogue.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from pathlib import Path

import nbformat

from tsnvae_lite import files, paths
from tsnvae_lite.teaching.catalogue import EXERCISES, QUESTIONS

BEGIN = "### BEGIN SOLUTION"
END = "### END SOLUTION"
BEGIN_HIDDEN, END_HIDDEN = "### BEGIN HIDDEN TESTS", "### END HIDDEN TESTS"
BEGIN_FIX, PLANTED, END_FIX = "### BEGIN FIX", "### PLANTED BUG", "### END FIX"
CODE_STUB = ("# YOUR CODE HERE", "raise NotImplementedError()")
MARKDOWN_STUB = "YOUR ANSWER HERE"
QUESTION = re.compile(r"<!--\s*question:\s*([\w-]+)\s*-->")  # names an answer cell's question in the catalogue
NBGRADER_SCHEMA = 3  # the version of nbgrader's cell metadata written here


class NotebookError(ValueError):
    """A solution notebook that cannot be turned into a student notebook."""


def _strip_region(source: str, where: str, code: bool) -> str:
    out: list[str] = []
    inside_since: int | None = None
    for number, line in enumerate(source.splitlines(), start=1):
        stripped = line.strip()
        if stripped.startswith(BEGIN):
            if inside_since is not None:
                raise NotebookError(f"{where}, line {number}: {BEGIN!r} inside the region opened at line "
                                    f"{inside_since}.")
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


def _plant_bugs(source: str, where: str) -> str:
    """A debugging exercise's cell as students get it: each fix replaced by its planted bug, uncommented."""
    out, part = [], None  # part: None outside a region, "fix" or "bug" inside one
    for number, line in enumerate(source.splitlines(), start=1):
        marker = line.strip()
        if marker.startswith(BEGIN_FIX) and part is None:
            part = "fix"
        elif marker.startswith(PLANTED) and part == "fix":
            part = "bug"
        elif marker.startswith(END_FIX) and part == "bug":
            part = None
        elif marker.startswith((BEGIN_FIX, PLANTED, END_FIX)):
            raise NotebookError(f"{where}, line {number}: {marker!r} out of order; a region reads {BEGIN_FIX!r}, "
                                f"the fix, {PLANTED!r}, the bug commented out with '# ', {END_FIX!r}.")
        elif part == "bug":
            indent = line[: len(line) - len(line.lstrip())]
            if not line.lstrip().startswith("# "):
                raise NotebookError(f"{where}, line {number}: a planted bug's lines are commented out with '# '.")
            out.append(indent + line.lstrip()[2:])
        elif part is None:
            out.append(line)
    if part is not None:
        raise NotebookError(f"{where}: {BEGIN_FIX!r} is never closed by {END_FIX!r}.")
    return "\n".join(out)


def _strip_hidden(source: str, where: str) -> str:
    out, inside = [], False
    for line in source.splitlines():
        if line.strip().startswith(BEGIN_HIDDEN):
            if inside:
                raise NotebookError(f"{where}: {BEGIN_HIDDEN!r} inside another hidden region.")
            inside = True
        elif line.strip().startswith(END_HIDDEN):
            inside = False
        elif not inside:
            out.append(line)
    if inside:
        raise NotebookError(f"{where}: {BEGIN_HIDDEN!r} is never closed by {END_HIDDEN!r}.")
    return "\n".join(out)


def _metadata(grade_id: str, solution: bool = False, points: int | None = None) -> dict:
    """nbgrader's cell metadata: a solution cell, an autograded test cell (locked), or a manually graded answer."""
    meta = {"grade": points is not None, "grade_id": grade_id, "locked": points is not None and not solution,
            "schema_version": NBGRADER_SCHEMA, "solution": solution, "task": False}
    return meta | ({"points": points} if points is not None else {})


def grading_metadata(cell: nbformat.NotebookNode, where: str) -> dict | None:
    """nbgrader's metadata for a cell of a solution notebook; None for a cell nbgrader ignores.

    An exercise cell defines the catalogue's function around a solution region; a check cell calls
    ``check(NAME)`` and scores the exercise's points; an answer cell (markdown with a solution region)
    names its question with ``<!-- question: NAME -->`` and scores the question's points.
    """
    exercises = {e.name: e for e in EXERCISES}
    if cell.cell_type == "markdown" and BEGIN in cell.source:
        found = QUESTION.search(cell.source)
        questions = {q.name: q for q in QUESTIONS}
        if not found or found.group(1) not in questions:
            raise NotebookError(f"{where}: an answer cell needs <!-- question: NAME --> with NAME one of "
                                f"{sorted(questions)} (teaching/catalogue.py).")
        question = questions[found.group(1)]
        return _metadata(question.name, solution=True, points=question.points)
    if cell.cell_type != "code":
        return None
    tree = ast.parse(cell.source)
    functions = {e.function_name for e in EXERCISES}
    if BEGIN in cell.source:
        defined = [node.name for node in tree.body if isinstance(node, ast.FunctionDef) and node.name in functions]
        if len(defined) != 1:
            raise NotebookError(f"{where}: a solution cell must define exactly one exercise of the catalogue, "
                                f"it defines {defined or 'none'}.")
        return _metadata(defined[0], solution=True)
    checked = {_checked_exercise(node) for node in ast.walk(tree) if isinstance(node, ast.Call)
               and isinstance(node.func, ast.Name) and node.func.id == "check" and node.args
               and isinstance(node.args[0], ast.Name)}
    if not checked:
        return None
    if len(checked) != 1 or next(iter(checked)) not in exercises:
        raise NotebookError(f"{where}: a check cell checks one exercise of the catalogue, this one {sorted(checked)}.")
    name = checked.pop()
    return _metadata(f"check_{name}", points=exercises[name].points)


def _checked_exercise(call: ast.Call) -> str:
    """The exercise a ``check(function)`` or ``check(function, "name")`` call checks."""
    if len(call.args) > 1 and isinstance(call.args[1], ast.Constant) and isinstance(call.args[1].value, str):
        return call.args[1].value
    return call.args[0].id


def clean(nb: nbformat.NotebookNode) -> nbformat.NotebookNode:
    """The notebook without outputs, execution counts or per-run metadata."""
    for cell in nb.cells:
        cell.metadata.pop("execution", None)
        if cell.cell_type == "code":
            cell.outputs = []
            cell.execution_count = None
    return nb


def nbgrader_source(solution_path: Path) -> nbformat.NotebookNode:
    """The solution notebook with nbgrader's cell metadata: what nbgrader's source folder holds."""
    nb = nbformat.read(solution_path, as_version=4)
    for index, cell in enumerate(nb.cells):
        where = f"{solution_path.name}, cell {index}"
        if cell.cell_type in ("code", "markdown"):
            _strip_region(cell.source, where, code=cell.cell_type == "code")  # its regions first: clearer errors
        if cell.cell_type == "code" and BEGIN_FIX in cell.source:
            cell.source = _plant_bugs(cell.source, where)
        meta = grading_metadata(cell, where)
        cell.metadata.pop("nbgrader", None)
        if meta is not None:
            cell.metadata["nbgrader"] = meta
    nb.metadata["tsnvae_lite"] = {"generated_from": f"solutions/{solution_path.name}"}
    return clean(nb)


def student_version(solution_path: Path) -> str:
    """The text of the student notebook made from ``solution_path``."""
    nb = nbgrader_source(solution_path)
    for index, cell in enumerate(nb.cells):
        if cell.cell_type in ("code", "markdown"):
            where = f"{solution_path.name}, cell {index}"
            cell.source = _strip_hidden(_strip_region(cell.source, where, code=cell.cell_type == "code"), where)
    return nbformat.writes(nb) + "\n"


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
