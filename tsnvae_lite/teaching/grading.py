"""Grading without nbgrader: every exercise of every submitted notebook, run alone, scored from the catalogue.

``python -m tsnvae_lite grade SUBMISSIONS/ --csv grades.csv`` reads each notebook in SUBMISSIONS
(a notebook there is its file name's student; one in a folder, the folder's), finds its lesson and,
for each of the lesson's exercises, the cell that defines the function. That cell's imports and
definitions alone (never the lesson's other cells, so no training) run in a fresh subprocess with
a time limit, and the function is checked on the student's cases and on held-out ones
(:data:`~tsnvae_lite.teaching.catalogue.HIDDEN_SEED`): both pass, the exercise's points; else 0 and
the reason. A broken submission scores 0 on what it breaks and grading goes on. It writes the CSV
and ``feedback/<student>.md`` beside it, nothing else.
"""

from __future__ import annotations

import ast
import csv
import io
import json
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from tsnvae_lite import files
from tsnvae_lite.teaching.catalogue import EXERCISES, HIDDEN_SEED, VISIBLE_SEED, Exercise

TIMEOUT_S = 180.0  # s for one exercise's subprocess: imports, definitions and both checks (an outcome check trains twice)
MARK = "@@tsnvae-lite-grade@@"  # prefixes the subprocess's answer among whatever the student's code prints
LESSONS = sorted({e.lesson for e in EXERCISES})


@dataclass
class Score:
    """One exercise of one notebook: points earned of ``points``, and why."""

    exercise: str
    points: int
    earned: int
    outcome: str


@dataclass
class Graded:
    """One submitted notebook: its student, lesson (None if none was found) and scores."""

    student: str
    notebook: Path
    lesson: str | None
    scores: list[Score] = field(default_factory=list)
    problem: str = ""

    @property
    def total(self) -> int:
        return sum(s.earned for s in self.scores)

    @property
    def out_of(self) -> int:
        return sum(e.points for e in EXERCISES if e.lesson == self.lesson)


def submissions(folder: Path) -> list[tuple[str, Path]]:
    """(student, notebook) pairs: a notebook in ``folder`` is its stem's, one anywhere in a subfolder the subfolder's."""
    found = []
    for entry in sorted(folder.iterdir()):
        if entry.is_file() and entry.suffix == ".ipynb":
            found.append((entry.stem, entry))
        elif entry.is_dir():
            found += [(entry.name, nb) for nb in sorted(entry.rglob("*.ipynb")) if ".ipynb_checkpoints" not in nb.parts]
    return found


def _lesson_of(notebook: dict, path: Path) -> str | None:
    """The lesson a notebook says it is, or is named after, or whose exercise functions it defines most of."""
    meta = notebook.get("metadata")
    generated = meta.get("tsnvae_lite", {}).get("generated_from", "") if isinstance(meta, dict) else ""
    for stem in (Path(str(generated)).stem, path.stem):
        if stem in LESSONS:
            return stem
    text = "\n".join(_source(c) for c in notebook["cells"] if isinstance(c, dict))
    defined = {e.lesson: sum(f"def {f.function_name}(" in text for f in EXERCISES if f.lesson == e.lesson) for e in EXERCISES}
    best = max(defined, key=defined.get)
    return best if defined[best] else None


def _source(cell: dict) -> str:
    source = cell.get("source", "")
    return "".join(source) if isinstance(source, list) else str(source)


def _exercise_code(cells: list[dict], exercise: Exercise) -> tuple[str | None, str]:
    """The code to run for ``exercise``: the imports and definitions of the cell that defines it; or (None, why)."""
    code_cells = [c for c in cells if isinstance(c, dict) and c.get("cell_type") == "code"]
    tagged = [c for c in code_cells if c.get("metadata", {}).get("nbgrader", {}).get("grade_id") == exercise.function_name]
    for cell in tagged + code_cells:
        try:
            tree = ast.parse(_source(cell))
        except SyntaxError as err:
            if cell in tagged:
                return None, f"a syntax error in its cell, line {err.lineno}: {err.msg}"
            continue
        if any(isinstance(n, ast.FunctionDef) and n.name == exercise.function_name for n in tree.body):
            kept = [n for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom, ast.FunctionDef, ast.ClassDef))]
            return ast.unparse(ast.Module(body=kept, type_ignores=[])), ""
    return None, f"no function named {exercise.function_name}: its cell was deleted, or the function renamed"


def _run(code: str, exercise: Exercise, timeout_s: float) -> tuple[bool, str]:
    """Define and check the function in a fresh interpreter, in an empty temporary folder."""
    request = json.dumps({"code": code, "name": exercise.name, "function": exercise.function_name})
    with tempfile.TemporaryDirectory() as empty:
        try:
            done = subprocess.run([sys.executable, "-c", "from tsnvae_lite.teaching import grading; grading.answer()"],
                                  input=request, capture_output=True, text=True, timeout=timeout_s, cwd=empty)
        except subprocess.TimeoutExpired:
            return False, f"did not finish in {timeout_s:g} s (an endless loop?)"
    answers = [line[len(MARK):] for line in done.stdout.splitlines() if line.startswith(MARK)]
    if not answers:
        last = (done.stderr.strip().splitlines() or ["no output"])[-1]
        return False, f"its code stopped the interpreter ({last[:200]})"
    result = json.loads(answers[-1])
    return result["passed"], result["outcome"]


def answer() -> None:
    """The subprocess's side of :func:`_run`: read the request on stdin, print the outcome after :data:`MARK`."""
    from tsnvae_lite.teaching import exercises

    request = json.loads(sys.stdin.read())
    namespace: dict = {"__name__": "__submission__"}
    try:
        exec(compile(request["code"], "<submission>", "exec"), namespace)  # noqa: S102 (the point of grading)
        outcome = exercises.evaluate(namespace[request["function"]], request["name"], VISIBLE_SEED)
        line = outcome.line
        if outcome.passed:
            hidden = exercises.evaluate(namespace[request["function"]], request["name"], HIDDEN_SEED)
            line = line.replace("cases (seed", "cases and on held-out ones (seed") if hidden.passed else hidden.line
            outcome = hidden
        result = {"passed": outcome.passed, "outcome": line.split(" The rest of this notebook")[0]}
    except Exception as err:  # the student's code: any failure is an outcome
        result = {"passed": False, "outcome": f"its cell raised {type(err).__name__}: {err}"}
    print(MARK + json.dumps(result), flush=True)


def grade_notebook(student: str, path: Path, timeout_s: float = TIMEOUT_S) -> Graded:
    """Score one submitted notebook; a notebook that cannot be read or is no lesson scores nothing, with the reason."""
    try:
        notebook = json.loads(path.read_text())
        cells = notebook["cells"]
        if not isinstance(cells, list):
            raise TypeError("cells is not a list")
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError) as err:
        return Graded(student, path, None, problem=f"not a readable notebook ({type(err).__name__})")
    lesson = _lesson_of(notebook, path)
    if lesson is None:
        return Graded(student, path, None, problem="not one of the kit's lessons with exercises")
    graded = Graded(student, path, lesson)
    for exercise in (e for e in EXERCISES if e.lesson == lesson):
        code, why = _exercise_code(cells, exercise)
        passed, why = _run(code, exercise, timeout_s) if code is not None else (False, why)
        graded.scores.append(Score(exercise.name, exercise.points, exercise.points if passed else 0, why))
    return graded


def _table(results: list[Graded]) -> str:
    lessons = {g.lesson for g in results}
    columns = [e for e in EXERCISES if e.lesson in lessons]
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(["student", "notebook", "lesson"] + [f"{e.name} ({e.points})" for e in columns]
                    + ["total", "out_of", "problem"])
    for g in results:
        earned = {s.exercise: s.earned for s in g.scores}
        writer.writerow([g.student, g.notebook.name, g.lesson or ""] + [earned.get(e.name, "") for e in columns]
                        + [g.total, g.out_of, g.problem])
    return buffer.getvalue()


def _feedback(student: str, results: list[Graded]) -> str:
    lines = [f"# {student}", ""]
    for g in results:
        lines += [f"## {g.notebook.name}: {g.total} of {g.out_of} points", ""]
        lines += [f"- {g.problem}"] if g.problem else []
        lines += [f"- {s.exercise} ({s.earned} of {s.points}): {s.outcome}" for s in g.scores]
        lines.append("")
    return "\n".join(lines)


def grade(folder: str | Path, csv_path: str | Path, timeout_s: float = TIMEOUT_S,
          progress: bool = True) -> list[Graded]:
    """Grade every notebook in ``folder``; write ``csv_path`` and ``feedback/<student>.md`` beside it."""
    folder, csv_path = Path(folder), Path(csv_path)
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: no such folder of submissions.")
    found = submissions(folder)
    if not found:
        raise ValueError(f"{folder}: no .ipynb notebook in it or in its subfolders.")
    results = []
    for student, path in found:
        results.append(grade_notebook(student, path, timeout_s))
        if progress:
            print(f"{student}: {path.name}: {results[-1].total} of {results[-1].out_of} points", flush=True)
    files.write_text(csv_path, _table(results))
    for student in dict.fromkeys(g.student for g in results):
        files.write_text(csv_path.parent / "feedback" / f"{student}.md",
                         _feedback(student, [g for g in results if g.student == student]))
    return results
