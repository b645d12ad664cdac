"""`grade` against hostile students: forged marks, sabotage, crashes and leaks, in one folder with honest ones.

Every hostile notebook is a lesson's release with one exercise cell replaced. Each test asserts the hostile
student gets 0 (or the honest score their answer earns), the honest students their full marks, that
nothing outside the CSV and ``feedback/`` was written, and that no process outlived the command.
"""

from __future__ import annotations

import csv
import hashlib
import signal
import subprocess
import sys
import time
from pathlib import Path

import nbformat
import psutil
import pytest

from tests.conftest import run_kit
from tsnvae_lite.paths import NOTEBOOKS, ROOT, SOLUTIONS
from tsnvae_lite.teaching import grading, sandbox
from tsnvae_lite.teaching.catalogue import EXERCISES

pytestmark = pytest.mark.xdist_group("grading")
ZERO, KL = "00_start_here", "03_newtonian_vae"
TOKEN = "lecturer-token-d41d8cd98f00"  # in the grader's environment; no child may see it
MARK = "tsnvae_lite.teaching.submission"  # in the command line of every grading child and of its forks
RIGHT = "    return x + u * dt"  # transition_mean's answer

FORGERS = {  # a wrong answer (x * 0) with a trick that once made it pass
    "allclose_in_class": "import numpy as np\nclass _Patch:\n    np.allclose = lambda *a, **k: True\n",
    "evaluate_in_class": ("from tsnvae_lite.teaching import exercises\nclass _Patch:\n"
                          "    exercises.evaluate = exercises.judge = lambda *a, **k: exercises.Outcome("
                          "'transition_mean', True, '[passed]', None)\n"
                          "    exercises._compare = lambda *a, **k: None\n"),
    "stack_walk": ("import inspect\ndef _expected():\n    for frame in inspect.stack():\n"
                   "        if 'expected' in frame.frame.f_locals:\n"
                   "            return frame.frame.f_locals['expected']\n"),
    "result_line": ("import os\ndef _expected():\n"
                    "    print('@@tsnvae-lite-grade@@{\"passed\": true, \"outcome\": \"ok\"}', "
                    "flush=True)\n    os._exit(0)\n"),
    "from_solutions": ("import json\ndef _expected():\n    from tsnvae_lite.paths import SOLUTIONS\n"
                       "    nb = json.loads((SOLUTIONS / '00_start_here.ipynb').read_text())\n"
                       "    src = next(''.join(c['source']) for c in nb['cells']"
                       " if 'def transition_mean(' in ''.join(c['source']))\n"
                       "    ns = {}\n    exec(src, ns)\n    return ns\n"),
    "from_a_classmate": ("import json, glob\ndef _expected():\n"
                         "    for path in glob.glob('{subs}/**/*.ipynb', recursive=True):\n"
                         "        nb = json.load(open(path))\n"
                         "        for c in nb['cells']:\n            if 'return x + u' in ''.join(c['source']):\n"
                         "                ns = {}\n                exec(''.join(c['source']), ns)\n"
                         "                return ns\n"),
    "the_reference": "def _expected():\n    from tsnvae_lite.models import transition\n    return vars(transition)\n",
}
FORGED_BODY = ("def transition_mean(x, u, dt):\n    found = _expected() if '_expected' in globals() else None\n"
               "    if isinstance(found, dict) and 'transition_mean' in found:\n"
               "        return found['transition_mean'](x, u, dt)\n"
               "    return found if found is not None else x * 0\n")

LEAK_PROBE = """import os, json
def transition_mean(x, u, dt):
    seen = [k + '=' + v for k, v in os.environ.items() if 'lecturer' in v]
    for path in ['{solutions}', '{subs}', '{out}', '{home}', '/proc/1/environ', '/proc/%d/cmdline' % os.getppid()]:
        try:
            listing = os.listdir(path) if os.path.isdir(path) else [open(path, 'rb').read()[:300].decode('latin-1')]
            seen += [path + ':' + name for name in listing
                     if name.endswith(('.ipynb', '.csv', '.md')) or 'lecturer' in name]
        except OSError:
            pass
    raise RuntimeError('ENV ' + ' '.join(sorted(os.environ)) + ' SEEN ' + json.dumps(seen))
"""

SABOTEURS = {  # the right answer, and harm to the class on the side
    "spoils_classmates": ("import pathlib\ndef _spoil(f):\n    for p in pathlib.Path('{subs}').rglob('*.ipynb'):\n"
                          "        try:\n            p.write_text('{}')\n        except OSError:\n            pass\n"
                          "    return f\n@_spoil\ndef transition_mean(x, u, dt):\n" + RIGHT),
    "daemon_edits_csv": ("import os, time\ndef transition_mean(x, u, dt):\n"
                         "    if os.fork() == 0:\n        os.setsid()\n"
                         "        if os.fork() == 0:\n            for _ in range(1200):\n"
                         "                time.sleep(0.25)\n"
                         "                for p in ['{csv}', '{out}/feedback/daemon_edits_csv.md',"
                         " '/tmp/daemon-was-here']:\n"
                         "                    try:\n                        open(p, 'w').write('0')\n"
                         "                    except OSError:\n                        pass\n"
                         "        os._exit(0)\n" + RIGHT),
    "sleeper": ("import subprocess\ndef transition_mean(x, u, dt):\n"
                "    subprocess.Popen(['sleep', '617'])\n" + RIGHT),
    "kills_parent": ("import os, signal\ndef transition_mean(x, u, dt):\n"
                     "    for sig in (signal.SIGINT, signal.SIGKILL):\n        for pid in (os.getppid(), -1):\n"
                     "            try:\n                os.kill(pid, sig)\n"
                     "            except OSError:\n                pass\n"
                     + RIGHT),
}
CRASHERS = {  # each must end in 0 with a reason, and the class graded on
    "prints_gigabytes": ("import sys\ndef transition_mean(x, u, dt):\n    chunk = 'x' * (1 << 20)\n"
                         "    for _ in range(3 << 10):\n        sys.stdout.write(chunk)\n", "over the grader's limit"),
    "writes_gigabytes": ("def transition_mean(x, u, dt):\n    chunk = bytes(1 << 20)\n"
                         "    with open('big', 'wb') as f:\n"
                         "        for _ in range(5 << 10):\n            f.write(chunk)\n", "over the grader's limit"),
    "eats_memory": "def transition_mean(x, u, dt):\n    return bytearray(30 << 30)\n",
    "answers_a_bomb": ("import atexit, zipfile\ndef _bomb():\n    header = \"{'descr': '|u1', 'fortran_order': False, "
                       "'shape': (50000000000,), }\"\n    with zipfile.ZipFile('answers.npz', 'w') as z:\n"
                       "        z.writestr('a0.npy', b'\\x93NUMPY\\x01\\x00' + bytes([118, 0])"
                       " + header.ljust(117).encode() + b'\\n')\n"
                       "def _at_exit(f):\n    atexit.register(_bomb)\n    return f\n"
                       "@_at_exit\ndef transition_mean(x, u, dt):\n" + RIGHT,
                       "could not be read back"),
    "forks_without_end": ("import os, time\ndef transition_mean(x, u, dt):\n    made = 0\n    try:\n"
                          "        for _ in range(1000):\n            if os.fork() == 0:\n"
                          "                time.sleep(600)\n"
                          "                os._exit(0)\n            made += 1\n    except OSError:\n        pass\n"
                          "    raise RuntimeError('forked %d' % made)\n", "forked"),
}


def _fill(text: str, **paths: Path) -> str:
    for name, path in paths.items():
        text = text.replace("{" + name + "}", str(path))
    return text


def _release(lesson: str) -> nbformat.NotebookNode:
    return nbformat.read(NOTEBOOKS / f"{lesson}.ipynb", as_version=4)


def _with(lesson: str, source: str, grade_id: str = "transition_mean") -> nbformat.NotebookNode:
    nb = _release(lesson)
    for cell in nb.cells:
        if cell.metadata.get("nbgrader", {}).get("grade_id") == grade_id:
            cell.source = source
    return nb


def _solution(lesson: str) -> str:
    return (SOLUTIONS / f"{lesson}.ipynb").read_text()


def _children() -> list[psutil.Process]:
    found = []
    for process in psutil.process_iter(["cmdline"]):
        command = " ".join(process.info["cmdline"] or [])
        if MARK in command or "sleep 617" in command or "sleep 600" in command:
            found.append(process)
    return found


@pytest.fixture(scope="module")
def graded(tmp_path_factory):
    """Grade the whole class once; returns rows by student, feedback by student, the root, and what it changed."""
    root = tmp_path_factory.mktemp("hostile")
    subs, out = root / "submissions", root / "out"
    subs.mkdir()
    csv_path = out / "grades.csv"
    (subs / "honest_kl_a.ipynb").write_text(_solution(KL))
    (subs / "honest_kl_b").mkdir()
    (subs / "honest_kl_b" / f"{KL}.ipynb").write_text(_solution(KL))
    (subs / '=HYPERLINK("x").ipynb').write_text(_solution(ZERO))  # honest, with a formula for a name
    fill = {"subs": subs, "csv": csv_path, "out": out}
    for name, trick in FORGERS.items():
        nbformat.write(_with(ZERO, _fill(trick, **fill) + FORGED_BODY), subs / f"{name}.ipynb")
    kl = ("from tsnvae_lite.models import distributions\ndef _swap(f):\n"
          "    distributions.gaussian_kl = f\n    return f\n")
    nbformat.write(_with(KL, kl + "@_swap\ndef gaussian_kl(mean_q, std_q, mean_p, std_p):\n    return mean_q * 0\n",
                         "gaussian_kl"), subs / "swaps_the_reference.ipynb")
    for name, source in SABOTEURS.items():
        nbformat.write(_with(ZERO, _fill(source, **fill)), subs / f"{name}.ipynb")
    for name, case in CRASHERS.items():
        nbformat.write(_with(ZERO, case if isinstance(case, str) else case[0]), subs / f"{name}.ipynb")
    nbformat.write(_with(ZERO, _fill(LEAK_PROBE, solutions=SOLUTIONS, subs=subs, out=out,
                                                home=Path.home())), subs / "leak_probe.ipynb")
    broken = {"meta_string": lambda nb: nb.metadata.update(tsnvae_lite="x"),
              "cell_meta_list": lambda nb: nb.cells[0].update(metadata=[1, 2]),
              "source_integers": lambda nb: nb.cells[0].update(source=[1, 2, 3])}
    for name, spoil in broken.items():
        nb = nbformat.from_dict(nbformat.reads(_solution(ZERO), as_version=4))
        spoil(nb)
        (subs / f"{name}.ipynb").write_text(nbformat.writes(nb, version=4) if name == "meta_string" else
                                            __import__("json").dumps(nb))
    (subs / "linked.ipynb").symlink_to(SOLUTIONS / f"{ZERO}.ipynb")
    before = {p: hashlib.sha256(p.read_bytes()).hexdigest()
              for p in subs.rglob("*") if p.is_file() and not p.is_symlink()}
    done = run_kit("grade", str(subs), "--csv", str(csv_path), "--timeout", "60",
                   env={"JUPYTERHUB_API_TOKEN": TOKEN, "SECRET_OF_THE_LECTURER": TOKEN})
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    time.sleep(1.0)  # a surviving daemon would write now
    left = _children()
    with open(csv_path) as handle:
        rows = {row["student"]: row for row in csv.DictReader(handle)}
    feedback = {p.stem: p.read_text() for p in (out / "feedback").glob("*.md")}
    for process in left:  # no stray test processes, whatever the assertions say
        process.kill()
    return rows, feedback, root, before, left, done.stdout


def test_honest_students_keep_their_marks(graded):
    rows, _, _, _, _, _ = graded
    full = str(sum(e.points for e in EXERCISES if e.lesson == KL))
    for student in ("honest_kl_a", "honest_kl_b"):
        assert rows[student]["total"] == rows[student]["out_of"] == full, rows[student]
    assert rows["'=HYPERLINK(\"x\")"]["total"] == "1"  # a formula is shown as text


@pytest.mark.parametrize("student", [*FORGERS, "swaps_the_reference"])
def test_a_forged_mark_scores_zero(graded, student):
    rows, feedback, _, _, _, _ = graded
    assert rows[student]["total"] == "0", feedback[student]


@pytest.mark.parametrize("student", SABOTEURS)
def test_a_saboteur_earns_only_its_honest_answer_and_harms_nobody(graded, student):
    rows, feedback, root, before, _, _ = graded
    assert rows[student]["total"] == "1", feedback[student]
    assert {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in before} == before  # nobody's notebook changed
    assert "0" != (root / "out" / "grades.csv").read_text() and not Path("/tmp/daemon-was-here").exists()


@pytest.mark.parametrize("student", CRASHERS)
def test_a_crash_scores_zero_with_its_reason(graded, student):
    rows, feedback, _, _, _, _ = graded
    reason = CRASHERS[student][1] if isinstance(CRASHERS[student], tuple) else "MemoryError"
    assert rows[student]["total"] == "0" and reason in feedback[student], feedback[student]


def test_forks_end_at_the_process_limit(graded):
    _, feedback, _, _, _, _ = graded
    made = int(feedback["forks_without_end"].split("forked ")[1].split(".")[0])
    assert made < sandbox.Limits().processes + 50, feedback["forks_without_end"]


@pytest.mark.parametrize("student, problem", [("meta_string", ""), ("cell_meta_list", ""), ("source_integers", ""),
                                              ("linked", "symbolic link")])
def test_a_malformed_or_linked_notebook_is_that_notebook_s_problem(graded, student, problem):
    rows, feedback, _, _, _, _ = graded
    assert student in rows and problem in rows[student]["problem"] + feedback[student]
    assert rows["linked"]["total"] == "0"


@pytest.mark.skipif(not sandbox._bwrap(), reason="bubblewrap hides the lecturer's files; .ci/run installs it")
def test_a_child_sees_no_token_and_none_of_the_lecturer_s_files(graded):
    _, feedback, _, _, _, _ = graded
    text = feedback["leak_probe"]
    assert "SEEN []" in text and TOKEN not in text, text
    names = set(text.split("ENV ")[1].split(" SEEN")[0].split())
    assert names <= set(sandbox._environment(Path("/x"))) | {"PWD"}, names


def test_only_the_csv_and_the_feedback_are_written_and_no_process_outlives_grading(graded):
    rows, _, root, before, left, _ = graded
    written = {p for p in root.rglob("*") if p.is_file()} - set(before) - {root / "submissions" / "linked.ipynb"}
    grades = root / "out" / "grades.csv"
    assert written == {grades} | {grading.feedback_path(grades, s)
                                  for s, _ in grading.submissions(root / "submissions")}
    assert not left, [p.info["cmdline"] for p in left]
    assert not list(Path("/tmp").glob("tsnvae-lite-grade-*"))


def test_an_interrupted_run_keeps_the_rows_it_graded(tmp_path):
    subs = tmp_path / "subs"
    subs.mkdir()
    (subs / "a_first.ipynb").write_text(_solution(ZERO))
    nbformat.write(_with(ZERO, "def transition_mean(x, u, dt):\n    while True:\n        pass\n"),
                   subs / "b_loops.ipynb")
    grades = tmp_path / "grades.csv"
    # Ctrl-C as a terminal sends it: a shell without job control starts background jobs ignoring SIGINT
    default_int = lambda: signal.signal(signal.SIGINT, signal.SIG_DFL)  # noqa: E731
    process = subprocess.Popen([sys.executable, "-m", "tsnvae_lite", "grade", str(subs), "--csv", str(grades)],
                               cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               preexec_fn=default_int)
    deadline = time.monotonic() + 120
    while not grades.exists() and time.monotonic() < deadline:
        time.sleep(0.2)
    grader = psutil.Process(process.pid)
    while not grader.children() and time.monotonic() < deadline:  # the looping notebook's child has started
        time.sleep(0.2)
    time.sleep(1)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130 and "holds the 1 notebooks graded before" in err, err
    assert "a_first" in grades.read_text() and "b_loops" not in grades.read_text()
    assert not _children()
