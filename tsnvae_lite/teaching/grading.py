"""Grading without nbgrader: every exercise of every submitted notebook, run alone and fenced, scored here.

``python -m tsnvae_lite grade SUBMISSIONS/ --csv grades.csv`` reads each notebook in SUBMISSIONS
(a notebook there is its file name's student; one in a folder, the folder's), finds its lesson and,
for each of the lesson's exercises, the cell that defines the function. That cell's imports and
definitions alone (never the lesson's other cells, so no training) run in a child process fenced by
:mod:`~tsnvae_lite.teaching.sandbox`, which calls the function on the student's cases and on held-out
ones (:data:`~tsnvae_lite.teaching.catalogue.HIDDEN_SEED`) and hands back only the values it returned
(:mod:`~tsnvae_lite.teaching.submission`). This process never runs a line of the student's: it computes
the reference itself and compares. Both seeds match, the exercise's points; else 0 and the reason.

One submission never stops the class: whatever one notebook does or holds scores that notebook 0 with
the reason, and the CSV is rewritten after each notebook, so an interrupted run keeps what it graded.
It writes the CSV and ``feedback/<student>.md`` beside it, nothing else.
"""

from __future__ import annotations

import ast
import contextlib
import csv
import io
import json
import os
import shutil
import stat
import sys
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tsnvae_lite import archives, files
from tsnvae_lite.teaching import exercises, sandbox, submission
from tsnvae_lite.teaching.catalogue import EXERCISES, HIDDEN_SEED, VISIBLE_SEED, Exercise

TIMEOUT_S = 180.0  # s for one exercise's child: imports, definitions and both seeds (an outcome check trains twice)
MAX_NOTEBOOK_BYTES = 200 << 20  # a submission larger than this is not read (outputs of 50 MB are fine)
LESSONS = sorted({e.lesson for e in EXERCISES})
SEEDS = (VISIBLE_SEED, HIDDEN_SEED)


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
    """(student, notebook) pairs: a notebook in ``folder`` is its stem's, one anywhere in a subfolder the subfolder's.

    Symbolic links are listed, not followed (:func:`grade_notebook` refuses them).
    """
    found = []
    for entry in sorted(folder.iterdir()):
        if entry.is_symlink():
            found.append((entry.stem if entry.suffix == ".ipynb" else entry.name, entry))
        elif entry.is_file() and entry.suffix == ".ipynb":
            found.append((entry.stem, entry))
        elif entry.is_dir():
            for top, folders, names in os.walk(entry):  # never into a linked folder
                folders[:] = sorted(f for f in folders if f != ".ipynb_checkpoints")
                linked = [f for f in folders if (Path(top) / f).is_symlink()]
                found += [(entry.name, Path(top) / f) for f in linked]
                found += [(entry.name, Path(top) / n) for n in sorted(names) if n.endswith(".ipynb")]
    return found


def _mapping(value: Any) -> dict:
    return value if isinstance(value, dict) else {}


def _source(cell: dict) -> str:
    source = cell.get("source", "")
    return "".join(s for s in source if isinstance(s, str)) if isinstance(source, list) else \
        source if isinstance(source, str) else ""


def _lesson_of(notebook: dict, path: Path) -> str | None:
    """The lesson a notebook says it is, or is named after, or whose exercise functions it defines most of."""
    generated = _mapping(_mapping(notebook.get("metadata")).get("tsnvae_lite")).get("generated_from", "")
    for stem in (Path(str(generated)).stem, path.stem):
        if stem in LESSONS:
            return stem
    text = "\n".join(_source(c) for c in notebook["cells"] if isinstance(c, dict))
    defined = {e.lesson: sum(f"def {f.function_name}(" in text for f in EXERCISES if f.lesson == e.lesson)
               for e in EXERCISES}
    best = max(defined, key=defined.get)
    return best if defined[best] else None


def _grade_id(cell: dict) -> Any:
    return _mapping(_mapping(cell.get("metadata")).get("nbgrader")).get("grade_id")


def _exercise_code(cells: list, exercise: Exercise) -> tuple[str | None, str]:
    """The code to run for ``exercise``: the imports and definitions of the cell that defines it; or (None, why)."""
    code_cells = [c for c in cells if isinstance(c, dict) and c.get("cell_type") == "code"]
    tagged = [c for c in code_cells if _grade_id(c) == exercise.function_name]
    for cell in tagged + code_cells:
        try:
            tree = ast.parse(_source(cell))
        except (SyntaxError, ValueError, RecursionError, MemoryError) as err:  # ValueError: a NUL byte
            if cell in tagged:
                where = (f", line {err.lineno}: {err.msg}" if isinstance(err, SyntaxError)
                         else f" ({type(err).__name__})")
                return None, f"a syntax error in its cell{where}"
            continue
        if any(isinstance(n, ast.FunctionDef) and n.name == exercise.function_name for n in tree.body):
            kept = [n for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom, ast.FunctionDef, ast.ClassDef))]
            return ast.unparse(ast.Module(body=kept, type_ignores=[])), ""
    return None, f"no function named {exercise.function_name}: its cell was deleted, or the function renamed"


def _read_regular(path: Path, limit: int) -> bytes:
    """The bytes of a regular file, never through a link, at most ``limit`` of them (else ValueError)."""
    fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
    with os.fdopen(fd, "rb") as handle:
        info = os.fstat(handle.fileno())
        if not stat.S_ISREG(info.st_mode):
            raise ValueError("not a regular file")
        if info.st_size > limit:
            raise ValueError(f"{info.st_size >> 20} MB, over the {limit >> 20} MB the grader reads")
        return handle.read(limit + 1)[:limit]


def _answers(folder: Path) -> dict:
    """The child's report, its arrays loaded without pickle, each member's declared size checked before it is read."""
    report = json.loads(_read_regular(folder / submission.ANSWERS, submission.MAX_ANSWER_BYTES))
    raw = io.BytesIO(_read_regular(folder / submission.ARRAYS, submission.MAX_ANSWER_BYTES))
    declared = sum(m.nbytes for m in archives.npy_members(raw).values())
    if max(declared, archives.inflated_size(raw)) > submission.MAX_ANSWER_BYTES:
        raise ValueError(f"its arrays declare {archives.size(declared)}, past what the grader reads")
    raw.seek(0)
    with np.load(raw, allow_pickle=False) as npz:
        arrays = {key: npz[key] for key in npz.files}
    return {"defined": str(report.get("defined", "")), "answers": _mapping(report.get("answers")), "arrays": arrays}


def _judged(report: dict, exercise: Exercise) -> tuple[bool, str]:
    """The verdict on the child's answers, seed by seed, against the reference computed here."""
    if report["defined"]:
        return False, report["defined"]
    line = ""
    for seed in SEEDS:
        given = report["answers"].get(str(seed))
        if not isinstance(given, list) or len(given) != exercises.case_count(exercise, seed):
            return False, "its answers are incomplete (the grader's files in its folder were changed)"
        answers = [exercises.Answer(submission.decode(_mapping(a).get("value"), report["arrays"]),
                                    str(_mapping(a).get("raised", ""))[:500], bool(_mapping(a).get("not_done")))
                   for a in given]
        with contextlib.redirect_stdout(io.StringIO()):  # a measure may print its figures for the student
            outcome = exercises.judge(exercise, seed, answers)
        if not outcome.passed:
            return False, _listed(outcome.line.split(" The rest of this notebook")[0], outcome.edges)
        line = line or outcome.line
    return True, _listed(line.replace("cases (seed", "cases and on held-out ones (seed"), outcome.edges)


def _listed(line: str, edges: tuple[str, ...]) -> str:
    """The outcome, then a line for each edge case tried (feedback is markdown: a list under the exercise's line)."""
    return "\n".join([line, *(f"  - {edge}" for edge in edges)])


def _run(code: str, exercise: Exercise, timeout_s: float, hidden: tuple[Path, ...]) -> tuple[bool, str]:
    """Run the student's definitions and function in a fenced child; judge what it hands back here."""
    request = {"code": code, "name": exercise.name, "seeds": list(SEEDS)}
    work = Path(tempfile.mkdtemp(prefix="tsnvae-lite-grade-"))
    try:
        box = work / "box"
        box.mkdir()
        (box / "request.json").write_text(json.dumps(request))
        os.chmod(box / "request.json", 0o644)  # the child may run as another user
        ran = sandbox.run([sys.executable, "-m", "tsnvae_lite.teaching.submission", "request.json"],
                          box, timeout_s, hidden)
        if ran.timed_out or ran.returncode != 0:
            return False, ran.why(timeout_s, sandbox.Limits())
        try:
            report = _answers(box)
        except (OSError, ValueError, zipfile.BadZipFile, json.JSONDecodeError, EOFError) as err:
            return False, f"its answers could not be read back ({type(err).__name__}: {str(err)[:200]})"
        return _judged(report, exercise)
    finally:
        shutil.rmtree(work, ignore_errors=True)


def grade_notebook(student: str, path: Path, timeout_s: float = TIMEOUT_S, hidden: tuple[Path, ...] = ()) -> Graded:
    """Score one submitted notebook; one that cannot be read, or is no lesson, scores nothing, with the reason."""
    try:
        notebook = json.loads(_read_regular(path, MAX_NOTEBOOK_BYTES))
        if not isinstance(notebook, dict) or not isinstance(notebook.get("cells"), list):
            raise TypeError("no list of cells")
    except OSError as err:
        why = "a symbolic link, not followed: submit the notebook itself" if path.is_symlink() else err.strerror
        return Graded(student, path, None, problem=f"not a readable notebook ({why})")
    except (ValueError, UnicodeDecodeError, TypeError, RecursionError) as err:
        return Graded(student, path, None, problem=f"not a readable notebook ({type(err).__name__}: {str(err)[:120]})")
    lesson = _lesson_of(notebook, path)
    if lesson is None:
        return Graded(student, path, None, problem="not one of the kit's lessons with exercises")
    graded = Graded(student, path, lesson)
    for exercise in (e for e in EXERCISES if e.lesson == lesson):
        try:
            code, why = _exercise_code(notebook["cells"], exercise)
            passed, why = _run(code, exercise, timeout_s, hidden) if code is not None else (False, why)
        except Exception as err:  # noqa: BLE001 — whatever this notebook holds, the class goes on
            passed, why = False, f"could not be graded ({type(err).__name__}: {str(err)[:200]})"
        graded.scores.append(Score(exercise.name, exercise.points, exercise.points if passed else 0, why))
    return graded


def _cell(value: Any) -> Any:
    """A CSV cell a spreadsheet shows as text: one starting = + - @ (a formula) or a control character is quoted."""
    text = str(value)
    return "'" + text if text[:1] in ("=", "+", "-", "@", "\t", "\r", "\n") else value


def _table(results: list[Graded]) -> str:
    lessons = {g.lesson for g in results}
    columns = [e for e in EXERCISES if e.lesson in lessons]
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(["student", "notebook", "lesson"] + [f"{e.name} ({e.points})" for e in columns]
                    + ["total", "out_of", "problem"])
    for g in results:
        earned = {s.exercise: s.earned for s in g.scores}
        writer.writerow([_cell(g.student), _cell(g.notebook.name), g.lesson or ""]
                        + [earned.get(e.name, "") for e in columns] + [g.total, g.out_of, _cell(g.problem)])
    return buffer.getvalue()


def _feedback(student: str, results: list[Graded]) -> str:
    lines = [f"# {student}", ""]
    for g in results:
        lines += [f"## {g.notebook.name}: {g.total} of {g.out_of} points", ""]
        lines += [f"- {g.problem}"] if g.problem else []
        lines += [f"- {s.exercise} ({s.earned} of {s.points}): {s.outcome}" for s in g.scores]
        lines.append("")
    return "\n".join(lines)


def feedback_path(csv_path: Path, student: str) -> Path:
    """Where a student's feedback goes: a file name of its own even for a name with a slash or a leading dot."""
    name = "".join(c if c not in "/\0" else "_" for c in student).lstrip(".") or "_"
    return csv_path.parent / "feedback" / f"{name[:200]}.md"


def grade(folder: str | Path, csv_path: str | Path, timeout_s: float = TIMEOUT_S,
          progress: bool = True) -> list[Graded]:
    """Grade every notebook in ``folder``; write ``csv_path`` and ``feedback/<student>.md`` beside it."""
    folder, csv_path = Path(folder), Path(csv_path)
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: no such folder of submissions.")
    found = submissions(folder)
    if not found:
        raise ValueError(f"{folder}: no .ipynb notebook in it or in its subfolders.")
    hidden = (folder.resolve(), csv_path.resolve().parent)  # no child reads the class's work or the grades
    if progress:
        print(f"each exercise runs fenced: {sandbox.isolation()}", flush=True)
    results: list[Graded] = []
    for student, path in found:
        try:
            results.append(grade_notebook(student, path, timeout_s, hidden))
        except KeyboardInterrupt:
            raise KeyboardInterrupt(f"{csv_path} holds the {len(results)} notebooks graded before; "
                                    f"run the command again for all") from None
        files.write_text(csv_path, _table(results))  # after each notebook: an interrupted run keeps what it graded
        files.write_text(feedback_path(csv_path, student),
                         _feedback(student, [g for g in results if g.student == student]))
        if progress:
            print(f"{student}: {path.name}: {results[-1].total} of {results[-1].out_of} points", flush=True)
    return results
