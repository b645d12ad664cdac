"""How long each lesson takes: executed end to end, and read.

Prints ``name: value unit`` lines: every student notebook run headless (nbclient), in the mode this
environment sets (``TSNVAE_LITE_TEST=1``: test mode), on the runs that ``runs/lessons/`` holds now
(``python -m tsnvae_lite lessons prepare`` first, to time a prepared lab); and its reading time at
150 words a minute, code included. A fixed numpy workload timed in the same run is the reference
for comparing machines. ``--prepare`` first times ``lessons prepare`` (from an empty runs/lessons/ for a
lab's cost from nothing). In the full setting a lesson's time from nothing is its running time on
prepared runs plus the training its runs recorded. With ``--guide`` the figures of this mode go into
docs/results/lesson_times.json and LECTURERS.md's table of lesson times is written from that file
(both modes).

    TSNVAE_LITE_TEST=1 python bench/bench_lessons.py --guide   # test mode, all lessons
    python bench/bench_lessons.py --prepare --guide             # full mode: prepare, then every lesson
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
from tsnvae_lite.teaching import guide, lessons

TIMES = paths.REFERENCE_RESULTS / "lesson_times.json"

WORDS_PER_MINUTE = 150  # a careful reading of text with equations and code


def reference_seconds() -> float:
    """A fixed workload (20 products of 400 x 400 matrices), to put the times beside."""
    a = np.random.default_rng(0).normal(size=(400, 400))
    started = time.perf_counter()
    for _ in range(20):
        a = a @ a / np.linalg.norm(a)
    return time.perf_counter() - started


def training_seconds(wanted: list[str]) -> dict[str, float]:
    """The training of each ``wanted`` lesson that trains, as its runs recorded it (s), CFIL's included: what
    running it from nothing adds. The lessons have just run, so their runs are there to read."""
    from tsnvae_lite.baselines import cfil

    seconds = {}
    for lesson in (stem for stem in lessons.WORLD_MODELS if stem in wanted):
        data = lessons.lesson_datasets(lesson)
        seconds[lesson] = sum(m["train_seconds"] + m["tactile_phase_seconds"]
                              for _, _, m in lessons.train_lesson(lesson, data, progress=False).values())
        if lesson in lessons.TRIAL_LESSONS:
            seconds[lesson] += sum(json.loads((folder / cfil.METRICS).read_text())["train_seconds"]
                                   for folder in lessons.train_cfil(data, progress=False).values())
    return seconds


def measure(wanted: set[str], prepare: bool) -> dict:
    mode = "test" if runmode.is_test_mode() else "full"
    figures = {"mode": mode, "reference_matmul_s": round(reference_seconds(), 3), "machine": machine(),
               "date": datetime.date.today().isoformat(), "lessons": {}}
    print(f"mode: {mode}")
    print(f"reference_matmul: {figures['reference_matmul_s']:.3f} s")
    if prepare:
        empty = not paths.LESSON_RUNS.exists() or not any(paths.LESSON_RUNS.iterdir())
        started = time.perf_counter()
        lessons.prepare(progress=False)
        figures["prepare"] = {"seconds": round(time.perf_counter() - started), "from_empty": empty}
        print(f"lessons_prepare: {figures['prepare']['seconds']} s "
              f"({'from' if empty else 'not from'} an empty runs/lessons/)")
    for path in sorted(paths.NOTEBOOKS.glob("*.ipynb")):
        if wanted and path.stem not in wanted:
            continue
        nb = nbformat.read(path, as_version=4)
        words = sum(len(re.findall(r"\S+", cell.source)) for cell in nb.cells)
        print(f"{path.stem}_reading: {words / WORDS_PER_MINUTE:.0f} min ({words} words)")
        started = time.perf_counter()
        NotebookClient(nb, timeout=7200, kernel_name="python3",
                       resources={"metadata": {"path": str(path.parent)}}).execute()
        seconds = time.perf_counter() - started
        print(f"{path.stem}_running: {seconds:.0f} s", flush=True)
        figures["lessons"][path.stem] = {"reading_min": round(words / WORDS_PER_MINUTE), "running_s": round(seconds)}
    for lesson, trained in (training_seconds(list(figures["lessons"])) if mode == "full" else {}).items():
        entry = figures["lessons"][lesson]
        entry["from_nothing_s"] = entry["running_s"] + round(trained)
        print(f"{lesson}_from_nothing: {entry['from_nothing_s']} s (its own training: {trained:.0f} s)", flush=True)
    return figures


COLUMNS = (("test", "running_s", "running, test mode [s]"),
           ("full", "running_s", "running, full mode, runs prepared [s]"),
           ("full", "from_nothing_s", "full mode, from nothing [s]"))


def _figure(times: dict, lesson: str, key: str):
    entry = times["lessons"].get(lesson, {})
    if key == "from_nothing_s" and lesson not in lessons.WORLD_MODELS and "prepare" in times:
        key = "running_s"  # a lesson that trains nothing runs the same from nothing
    return entry.get(key, "–")


def table(times: dict) -> str:
    """The guide's table: reading time, and running time in each measured mode; then the preparation's time."""
    columns = [c for c in COLUMNS if c[0] in times]
    rows = ["| lesson | reading [min] | " + " | ".join(title for *_, title in columns) + " |",
            "|---|---|" + "---|" * len(columns)]
    for name in sorted({name for m in times for name in times[m]["lessons"]}):
        reading = next(times[m]["lessons"][name]["reading_min"] for m in ("full", "test")
                       if m in times and name in times[m]["lessons"])
        cells = [str(_figure(times[m], name, key)) for m, key, _ in columns]
        rows.append(f"| `{name}` | {reading} | " + " | ".join(cells) + " |")
    notes = [f"{m} mode: {times[m]['date']}, {times[m]['machine']}, "
             f"reference workload {times[m]['reference_matmul_s']} s"
             for m in ("test", "full") if m in times]
    text = "\n".join(rows) + "\n\nMeasured by `bench/bench_lessons.py --guide` (" + "; ".join(notes) + ")."
    prepared = times.get("full", {}).get("prepare")
    if prepared:
        text += (f" `lessons prepare` took {prepared['seconds'] / 60:.1f} min in the full setting"
                 + (" from an empty `runs/lessons/`." if prepared["from_empty"] else "."))
    return text


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("lessons", nargs="*", help="lesson stems (default: all)")
    p.add_argument("--guide", action="store_true", help="record the figures and rewrite LECTURERS.md's table")
    p.add_argument("--prepare", action="store_true", help="time `lessons prepare` first, and each lesson from nothing")
    args = p.parse_args()
    figures = measure(set(args.lessons), args.prepare)
    if args.guide:
        times = json.loads(TIMES.read_text()) if TIMES.exists() else {}
        kept = times.get(figures["mode"], {}).get("lessons", {})
        times[figures["mode"]] = {**times.get(figures["mode"], {}), **figures,
                                  "lessons": {**kept, **figures["lessons"]}}
        files.write_json(TIMES, times)
        guide.write_section("lesson-times", table(times))


if __name__ == "__main__":
    main()
