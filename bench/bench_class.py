"""What one student costs a class server: each lesson's memory, CPU and disk, run as the class image runs it.

A student's copy is the handout (``release``) with the prepared runs the lessons use, imported through
PYTHONPATH as ``hub/Dockerfile`` sets it up. Every student notebook runs there headless (nbclient), in
the mode this environment sets, and is saved with its outputs, as a student's would be. Per lesson it
prints the kernel's peak memory (the peak resident sets of the kernel and its children, the meshcat
server among them), its CPU time and the cores that makes on average, and the disk the lesson added.
Then the memory of the student's JupyterLab server, and one short training at lesson 05's settings:
the peak memory of a lesson whose run is not prepared.
``--guide`` writes docs/results/class_resources.json and LECTURERS.md's table of per-student resources.

    python -m tsnvae_lite lessons prepare && python bench/bench_class.py --guide
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import nbformat
import psutil
from nbclient import NotebookClient

from tsnvae_lite import files, paths, runmode
from tsnvae_lite.experiments.reproduce import machine
from tsnvae_lite.teaching import guide, lessons, release

RESOURCES = paths.REFERENCE_RESULTS / "class_resources.json"
MiB = 2**20
# A lesson-05 training cut short: memory is flat after the first steps (fixed batch, fixed model).
TRAINING = """
import resource
from tsnvae_lite import models
from tsnvae_lite.teaching import lessons
lessons.run(models.variant("ts-nvae", **lessons.PAPER_SETTINGS), lessons.datasets(),
            lessons.Budget(steps=60, tactile_phase_steps=60), progress=False)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024)
"""


def size(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())


def prepared_runs() -> list[Path]:
    """The run folders the lessons read, as ``lessons prepare`` leaves them (it must have run)."""
    from tsnvae_lite import models

    data = {pose: lessons.datasets(full_pose=pose) for pose in (False, True)}  # the paper's protocol, the full pose
    folders = []
    for lesson, runs in lessons.WORLD_MODELS.items():
        train = data[lesson in lessons.FULL_POSE_LESSONS]
        folders += [lessons.run_folder(models.variant(variant, **settings), train[0], lessons.budget(lesson))
                    for _, variant, settings in runs]
        if lesson in lessons.TRIAL_LESSONS:
            folders += list(lessons.train_cfil(train, progress=False).values())
    folders = list(dict.fromkeys(folders))  # lessons 05 and 06 share their ts-nvae run
    missing = [f.name for f in folders if not f.is_dir()]
    if missing:
        raise SystemExit(f"runs/lessons/ lacks {', '.join(missing)}: "
                         "run `python -m tsnvae_lite lessons prepare` first.")
    return folders


def student_copy(home: Path) -> Path:
    copy = home / "tsnvae-lite"
    release.build(copy)
    for folder in prepared_runs():
        shutil.copytree(folder, copy / "runs" / "lessons" / folder.name)
    return copy


def peak_memory(process: psutil.Process) -> int:
    """Peak resident set (VmHWM) of a process and of each of its living children, added up (bytes)."""
    total = 0
    for p in [process, *process.children(recursive=True)]:
        status = Path(f"/proc/{p.pid}/status").read_text()
        total += int(next(line.split()[1] for line in status.splitlines() if line.startswith("VmHWM"))) * 1024
    return total


def server_memory(root: Path) -> int:
    """Peak resident set of the kit's JupyterLab server (the `lab` command's settings) once it answers (bytes)."""
    import socket
    import urllib.request

    from tsnvae_lite.viz import jupyter

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    command = jupyter.lab_command(port, root, as_root=os.getuid() == 0) + ["--IdentityProvider.token=bench"]
    server = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              env={**os.environ, "JUPYTER_RUNTIME_DIR": str(root / ".runtime")})
    try:
        for _ in range(240):
            try:
                urllib.request.urlopen(f"http://127.0.0.1:{port}/lab?token=bench", timeout=5).read()
                break
            except OSError:
                time.sleep(0.5)
        return peak_memory(psutil.Process(server.pid))
    finally:
        server.terminate()
        server.wait(timeout=60)


def run_lesson(path: Path) -> dict:
    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(nb, timeout=7200, kernel_name="python3", resources={"metadata": {"path": str(path.parent)}})
    started = time.perf_counter()
    with client.setup_kernel():
        kernel = psutil.Process(client.km.provisioner.process.pid)
        for index, cell in enumerate(nb.cells):
            client.execute_cell(cell, index)
        memory, times = peak_memory(kernel), kernel.cpu_times()
    seconds = time.perf_counter() - started
    nbformat.write(nb, path)  # the student saves the notebook with its outputs
    cpu = times.user + times.system + times.children_user + times.children_system
    return {"peak_memory_mib": round(memory / MiB), "cpu_s": round(cpu), "running_s": round(seconds),
            "cores": round(cpu / seconds, 2)}


def measure(wanted: set[str]) -> dict:
    mode = "test" if runmode.is_test_mode() else "full"
    figures = {"mode": mode, "machine": machine(), "date": datetime.date.today().isoformat(),
               "threads": lessons.threads(), "lessons": {}}
    print(f"mode: {mode}")
    print(f"threads: {figures['threads']} (lessons.threads())")
    with tempfile.TemporaryDirectory() as home:
        copy = student_copy(Path(home))
        figures["copy_mib"] = round(size(copy) / MiB)
        figures["runs_mib"] = round(size(copy / "runs") / MiB)
        print(f"student_copy: {figures['copy_mib']} MiB (prepared runs {figures['runs_mib']} MiB)")
        os.environ["PYTHONPATH"] = str(copy)  # the kernels import the student's copy, as on the class image
        for path in sorted((copy / "notebooks").glob("*.ipynb")):
            if wanted and path.stem not in wanted:
                continue
            before = size(copy)
            entry = run_lesson(path)
            entry["disk_added_mib"] = round((size(copy) - before) / MiB, 1)
            figures["lessons"][path.stem] = entry
            print(f"{path.stem}_peak_memory: {entry['peak_memory_mib']} MiB")
            print(f"{path.stem}_cpu: {entry['cpu_s']} s over {entry['running_s']} s, {entry['cores']} cores")
            print(f"{path.stem}_disk_added: {entry['disk_added_mib']} MiB", flush=True)
        figures["server_memory_mib"] = round(server_memory(copy) / MiB)
        print(f"jupyter_server_memory: {figures['server_memory_mib']} MiB (JupyterLab, the page served)")
        training = subprocess.run([sys.executable, "-c", TRAINING], capture_output=True, text=True, check=True,
                                  env={**os.environ, "TSNVAE_LITE_TEST": "0"})
        figures["training_peak_memory_mib"] = round(int(training.stdout.split()[-1]) / MiB)
        print(f"training_peak_memory: {figures['training_peak_memory_mib']} MiB (lesson 05's ts-nvae, full mode)")
    figures["environment_mib"] = round(size(Path(sys.prefix)) / MiB)
    print(f"environment: {figures['environment_mib']} MiB (shared by every student)")
    return figures


def table(figures: dict) -> str:
    rows = ["| lesson | peak memory [MiB] | CPU [s] | cores used, on average | disk added [MiB] |",
            "|---|---|---|---|---|"]
    for name, e in sorted(figures["lessons"].items()):
        rows.append(f"| `{name}` | {e['peak_memory_mib']} | {e['cpu_s']} | {e['cores']} | {e['disk_added_mib']} |")
    return "\n".join(rows) + (
        f"\n\nEach student's copy of the kit with the prepared runs: {figures['copy_mib']} MiB (runs "
        f"{figures['runs_mib']} MiB). A lesson whose run is not prepared trains in the kernel: "
        f"{figures['training_peak_memory_mib']} MiB at its peak. The student's JupyterLab server: "
        f"{figures['server_memory_mib']} MiB. The environment, shared by all: "
        f"{figures['environment_mib']} MiB. Lessons train on {figures['threads']} threads. Measured by "
        f"`bench/bench_class.py --guide` ({figures['mode']} mode, prepared runs, {figures['date']}, "
        f"{figures['machine']}).")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("lessons", nargs="*", help="lesson stems (default: all)")
    p.add_argument("--guide", action="store_true", help="record the figures and rewrite LECTURERS.md's table")
    args = p.parse_args()
    figures = measure(set(args.lessons))
    if args.guide:  # lessons not run this time keep their recorded figures
        kept = json.loads(RESOURCES.read_text())["lessons"] if RESOURCES.is_file() else {}
        figures["lessons"] = {**kept, **figures["lessons"]}
        files.write_json(RESOURCES, figures)
        guide.write_section("class-resources", table(figures))


if __name__ == "__main__":
    main()
