"""How long each lesson takes: executed end to end, and read.

Prints ``name: value unit`` lines: every student notebook run headless (nbclient), in the mode this
environment sets (``TSNVAE_LITE_TEST=1``: test mode), on the runs that ``runs/lessons/`` holds now
(``python -m tsnvae_lite lessons prepare`` first, to time a prepared lab); and its reading time at
150 words a minute, code included. A fixed numpy workload timed in the same run is the reference
for comparing machines. With ``--guide`` the figures of this mode go into docs/results/lesson_times.json
and LECTURERS.md's table of lesson times is written from that file (both modes).

    TSNVAE_LITE_TEST=1 python bench/bench_lessons.py --guide   # test mode, all lessons
    python bench/bench_lessons.py 03_newtonian_vae              # full mode, one lesson
"""

from __future__ import annotations

import argparse
import datetime
import json
import re
import time

import nbformat
import numpy as np
from nbclient import NotebookClient

from tsnvae_lite import files, paths, runmode
from tsnvae_lite.experiments.reproduce import machine

TIMES = paths.REFERENCE_RESULTS / "lesson_times.json"
GUIDE = paths.ROOT / "LECTURERS.md"
BEGIN, END = "<!-- lesson-times: begin -->", "<!-- lesson-times: end -->"

WORDS_PER_MINUTE = 150  # a careful reading of text with equations and code


def reference_seconds() -> float:
    """A fixed workload (20 products of 400 x 400 matrices), to put the times beside."""
    a = np.random.default_rng(0).normal(size=(400, 400))
    started = time.perf_counter()
    for _ in range(20):
        a = a @ a / np.linalg.norm(a)
    return time.perf_counter() - started


def measure(wanted: set[str]) -> dict:
    mode = "test" if runmode.is_test_mode() else "full"
    figures = {"mode": mode, "reference_matmul_s": round(reference_seconds(), 3), "machine": machine(),
               "date": datetime.date.today().isoformat(), "lessons": {}}
    print(f"mode: {mode}")
    print(f"reference_matmul: {figures['reference_matmul_s']:.3f} s")
    for path in sorted(paths.NOTEBOOKS.glob("*.ipynb")):
        if wanted and path.stem not in wanted:
            continue
        nb = nbformat.read(path, as_version=4)
        words = sum(len(re.findall(r"\S+", cell.source)) for cell in nb.cells)
        print(f"{path.stem}_reading: {words / WORDS_PER_MINUTE:.0f} min ({words} words)")
        started = time.perf_counter()
        NotebookClient(nb, timeout=7200, kernel_name="python3", resources={"metadata": {"path": str(path.parent)}}).execute()
        seconds = time.perf_counter() - started
        print(f"{path.stem}_running: {seconds:.0f} s", flush=True)
        figures["lessons"][path.stem] = {"reading_min": round(words / WORDS_PER_MINUTE), "running_s": round(seconds)}
    return figures


def table(times: dict) -> str:
    """The guide's table: reading time, and running time in each measured mode."""
    modes = [m for m in ("test", "full") if m in times]
    rows = ["| lesson | reading [min] | " + " | ".join(f"running, {m} mode [s]" for m in modes) + " |",
            "|---|---|" + "---|" * len(modes)]
    lessons = sorted({name for m in modes for name in times[m]["lessons"]})
    for name in lessons:
        reading = next(times[m]["lessons"][name]["reading_min"] for m in modes if name in times[m]["lessons"])
        running = [str(times[m]["lessons"].get(name, {}).get("running_s", "not measured")) for m in modes]
        rows.append(f"| `{name}` | {reading} | " + " | ".join(running) + " |")
    notes = [f"{m} mode: {times[m]['date']}, {times[m]['machine']}, reference workload {times[m]['reference_matmul_s']} s"
             for m in modes]
    return "\n".join(rows) + "\n\nMeasured by `bench/bench_lessons.py --guide` (" + "; ".join(notes) + ")."


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("lessons", nargs="*", help="lesson stems (default: all)")
    p.add_argument("--guide", action="store_true", help="record the figures and rewrite LECTURERS.md's table")
    args = p.parse_args()
    figures = measure(set(args.lessons))
    if args.guide:
        times = json.loads(TIMES.read_text()) if TIMES.exists() else {}
        kept = times.get(figures["mode"], {}).get("lessons", {})
        times[figures["mode"]] = {**figures, "lessons": {**kept, **figures["lessons"]}}
        files.write_json(TIMES, times)
        text = GUIDE.read_text()
        head, rest = text.split(BEGIN, 1)
        files.write_text(GUIDE, f"{head}{BEGIN}\n{table(times)}\n{END}{rest.split(END, 1)[1]}")


if __name__ == "__main__":
    main()
