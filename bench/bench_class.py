"""What one student costs a class server: each lesson's memory, CPU and disk, run as the class image runs it.

A student's copy is the handout (``release``) with the prepared runs the lessons use, imported through
PYTHONPATH as ``hub/Dockerfile`` sets it up. Every student notebook runs there headless (nbclient), in
the mode this environment sets, and is saved with its outputs, as a student's would be. Per lesson it
prints the kernel's peak memory (the peak resident sets of the kernel and its children, the meshcat
server among them), its CPU time and the cores that makes on average, and the disk the lesson added.
Then the memory of the student's JupyterLab server, and one short training at lesson 05's settings:
the peak memory of a lesson whose run is not prepared.
``--guide`` writes docs/results/class_resources.json and LECTURERS.md's table of per-student resources.
``--hub N`` (as root) measures a class instead: lesson 03 for one student alone through the local hub
(tsnvae_lite/classhub.py), then for N at once, each a system user with their own server.

    python -m tsnvae_lite lessons prepare && python bench/bench_class.py --guide
    TSNVAE_LITE_TEST=1 python bench/bench_class.py --hub 4 --guide
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import pwd
import secrets
import shutil
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import nbformat
import psutil
from nbclient import NotebookClient

from tsnvae_lite import classhub, files, paths, runmode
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


def own_peak_memory(process: psutil.Process) -> int:
    """Peak resident set (VmHWM) of one process, without its children (bytes)."""
    status = Path(f"/proc/{process.pid}/status").read_text()
    return int(next(line.split()[1] for line in status.splitlines() if line.startswith("VmHWM"))) * 1024


def peak_memory(process: psutil.Process) -> int:
    """Peak resident set (VmHWM) of a process and of each of its living children, added up (bytes)."""
    return sum(own_peak_memory(p) for p in [process, *process.children(recursive=True)])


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


HUB_RESOURCES = paths.REFERENCE_RESULTS / "class_hub.json"
HUB_LESSON = "03_newtonian_vae"


async def run_through_hub(url: str, name: str, password: str, notebook: Path) -> dict:
    """Student ``name`` logs into the hub, starts their server and runs ``notebook`` (their copy's) in a kernel
    of it, cell by cell over the kernel's websocket, as JupyterLab does; their wall times and peak memory."""
    import asyncio

    from tornado.httpclient import HTTPRequest
    from tornado.websocket import websocket_connect

    session = await asyncio.to_thread(classhub.login, url, name, password)
    started = time.perf_counter()
    await asyncio.to_thread(classhub.start_server, session, url, name)
    spawn_s = time.perf_counter() - started
    token = {"Authorization": f"token {await asyncio.to_thread(classhub.api_token, session, url, name)}"}
    nb = nbformat.read(notebook, as_version=4)
    path = f"tsnvae-lite/notebooks/{notebook.name}"
    wanted = {"path": path, "type": "notebook", "kernel": {"name": nb.metadata.kernelspec.name}}
    answer = await asyncio.to_thread(session.post, f"{url}/user/{name}/api/sessions", headers=token, timeout=120,
                                     json=wanted)
    answer.raise_for_status()
    kernel = answer.json()["kernel"]["id"]
    socket_url = f"{url.replace('http', 'ws', 1)}/user/{name}/api/kernels/{kernel}/channels"
    channels = await websocket_connect(HTTPRequest(socket_url, headers=token), max_message_size=2**30)

    async def call(kind: str, content: dict) -> dict:
        msg_id = uuid.uuid4().hex
        channels.write_message(json.dumps({"header": {"msg_id": msg_id, "msg_type": kind, "username": name,
                                                    "session": uuid.uuid4().hex, "version": "5.3"},
                                         "parent_header": {}, "metadata": {}, "content": content, "channel": "shell"}))
        while True:
            message = json.loads(await channels.read_message())
            if message["channel"] == "shell" and message["parent_header"].get("msg_id") == msg_id:
                return message["content"]

    await call("kernel_info_request", {})
    started = time.perf_counter()
    for cell in nb.cells:
        if cell.cell_type == "code":
            reply = await call("execute_request", {"code": cell.source, "silent": False, "store_history": True,
                                                   "allow_stdin": False, "stop_on_error": True})
            if reply["status"] != "ok":
                raise RuntimeError(f"{name}'s {notebook.stem} stopped: {reply.get('ename')}: {reply.get('evalue')}")
    lesson_s = time.perf_counter() - started
    uid = pwd.getpwnam(name).pw_uid
    servers = [p for p in psutil.process_iter(["uids", "cmdline"])
               if p.info["uids"] and p.info["uids"].real == uid
               and "jupyterhub-singleuser" in " ".join(p.info["cmdline"] or ())]
    memory = sum(peak_memory(p) for p in servers)  # the server, the kernel and its children (the meshcat server)
    channels.close()
    return {"spawn_s": spawn_s, "lesson_s": lesson_s, "peak_memory_mib": memory / MiB}


def measure_hub(students: int) -> dict:
    """One student alone through the hub, then ``students`` at once (new users each, so nobody picks up
    another's runs), lesson 03 in the mode this environment sets: wall times, memory per student, the hub's."""
    import asyncio

    if os.geteuid() != 0:
        raise SystemExit("--hub starts each student's server as that student: run it as root.")
    classhub.install()
    state = Path(tempfile.mkdtemp(prefix="tsnvae-hub-bench-"))
    names = {"alone": ["tsnvae-bench0"], "class": [f"tsnvae-bench{i}" for i in range(1, students + 1)]}
    passwords = {name: secrets.token_urlsafe(12) for group in names.values() for name in group}
    classhub.prepare(state)
    port, hub, added = classhub.free_port(), None, []
    url = f"http://127.0.0.1:{port}"
    notebook = state / "handout" / "notebooks" / f"{HUB_LESSON}.ipynb"
    try:
        for name in passwords:
            classhub.add_student(name, passwords[name])
            added.append(name)
        hub = classhub.start(state, port, state / "private" / "hub.log", test_mode=runmode.is_test_mode())
        figures = {"mode": "test" if runmode.is_test_mode() else "full", "machine": machine(),
                   "date": datetime.date.today().isoformat(), "lesson": HUB_LESSON, "students": students}

        async def together(group: list[str]) -> list[dict]:
            return await asyncio.gather(*(run_through_hub(url, n, passwords[n], notebook) for n in group))

        alone = asyncio.run(together(names["alone"]))[0]
        crowd = asyncio.run(together(names["class"]))
        hub_process = psutil.Process(hub.pid)  # its children are its proxy (root's) and the students' servers
        hub_own = [hub_process, *(p for p in hub_process.children() if p.uids().real == 0)]
        figures.update({
            "alone_s": round(alone["lesson_s"]), "alone_spawn_s": round(alone["spawn_s"], 1),
            "class_s": [round(c["lesson_s"]) for c in crowd], "class_spawn_s": [round(c["spawn_s"], 1) for c in crowd],
            "alone_memory_mib": round(alone["peak_memory_mib"]),
            "class_memory_mib": round(max(c["peak_memory_mib"] for c in crowd)),
            "hub_memory_mib": round(sum(own_peak_memory(p) for p in hub_own) / MiB)})
        mean = sum(figures["class_s"]) / students
        figures["slowdown"] = round(mean / max(figures["alone_s"], 1), 2)
        print(f"hub_alone_{HUB_LESSON}: {figures['alone_s']} s (server started in {figures['alone_spawn_s']} s)")
        print(f"hub_class_{HUB_LESSON}: {round(mean)} s a student, {students} at once "
              f"({min(figures['class_s'])} to {max(figures['class_s'])} s), {figures['slowdown']} times alone's")
        print(f"hub_class_spawn: {max(figures['class_spawn_s'])} s at most")
        print(f"hub_student_peak_memory: {figures['alone_memory_mib']} MiB alone, {figures['class_memory_mib']} MiB "
              f"at most in the class (a student's server, kernel and its children)")
        print(f"hub_memory: {figures['hub_memory_mib']} MiB (JupyterHub and its proxy)")
        return figures
    finally:
        if hub is not None:
            classhub.stop(hub)
        classhub.remove_students(added)
        shutil.rmtree(state, ignore_errors=True)


def hub_table(runs: dict) -> str:
    """LECTURERS.md's table of classes measured through the hub, one row a class size (``runs``: by size)."""
    rows = ["| students at once | wall time a student [s] | one alone, same sitting [s] | ratio | peak memory a "
            "student [MiB] | the hub and its proxy [MiB] | mode, date |", "|---|---|---|---|---|---|---|"]
    for n, f in sorted(runs.items(), key=lambda item: int(item[0])):
        hub_mib = f["hub_memory_mib"] if f.get("hub_memory_mib") is not None else "not measured"
        rows.append(f"| {n} | {round(sum(f['class_s']) / len(f['class_s']))} ({min(f['class_s'])} to "
                    f"{max(f['class_s'])}) | {f['alone_s']} | {f['slowdown']} | {f['class_memory_mib']} | {hub_mib} "
                    f"| {f['mode']}, {f['date']} |")
    last = max(runs.values(), key=lambda f: f["date"])
    return "\n".join(rows) + (
        f"\n\nLesson `{last['lesson']}`. Measured by `python bench/bench_class.py --hub N --guide` as root on "
        f"{last['machine']}: each student a new system user logged in through the local hub "
        f"(hub/jupyterhub_config.py), running the lesson cell by cell in their own server's kernel; one student "
        f"alone first, then N at once. A student's memory is their server's, their kernel's and its children's.")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("lessons", nargs="*", help="lesson stems (default: all)")
    p.add_argument("--guide", action="store_true", help="record the figures and rewrite LECTURERS.md's table")
    p.add_argument("--hub", type=int, metavar="N", help=f"instead: N students at once through the local hub, "
                   f"{HUB_LESSON} (as root)")
    args = p.parse_args()
    if args.hub is not None:
        if args.hub < 1:
            raise SystemExit(f"--hub {args.hub}: give a number of students, 1 or more.")
        figures = measure_hub(args.hub)
        if args.guide:  # the other class sizes keep their recorded figures
            runs = json.loads(HUB_RESOURCES.read_text())["runs"] if HUB_RESOURCES.is_file() else {}
            runs[str(args.hub)] = figures
            files.write_json(HUB_RESOURCES, {"runs": runs})
            guide.write_section("class-hub", hub_table(runs))
        return
    figures = measure(set(args.lessons))
    if args.guide:  # lessons not run this time keep their recorded figures
        kept = json.loads(RESOURCES.read_text())["lessons"] if RESOURCES.is_file() else {}
        figures["lessons"] = {**kept, **figures["lessons"]}
        files.write_json(RESOURCES, figures)
        guide.write_section("class-resources", table(figures))


if __name__ == "__main__":
    main()
