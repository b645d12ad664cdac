"""`python -m tsnvae_lite <command>`: the kit's one command-line entry.

Each command imports what it needs when it runs, so `--help` answers at once.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _doctor(args: argparse.Namespace) -> int:
    from tsnvae_lite import doctor

    result = doctor.report()
    print(result)
    return 0 if result.ok else 1


def _notebooks(args: argparse.Namespace) -> int:
    from tsnvae_lite.teaching import notebooks

    layout = notebooks.Layout(Path(args.solutions), Path(args.notebooks))
    try:
        if args.action == "build":
            changed = notebooks.build(layout)
            print(f"{len(changed)} student notebook(s) written" + "".join(f"\n  {p}" for p in changed))
            return 0
        problems = notebooks.stale(layout)
    except notebooks.NotebookError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    for line in problems:
        print(f"stale: {line}", file=sys.stderr)
    if problems:
        print("Run `python -m tsnvae_lite notebooks build` to regenerate notebooks/ from solutions/.", file=sys.stderr)
        return 1
    print(f"notebooks/ is up to date with solutions/ ({len(layout.sources())} notebooks).")
    return 0


def _lab(args: argparse.Namespace) -> int:
    import os
    import platform

    command = [sys.executable, "-m", "jupyterlab", "--ServerApp.ip=127.0.0.1", f"--ServerApp.port={args.port}",
               f"--ServerApp.root_dir={ROOT}", "--LabApp.default_url=/lab/tree/notebooks/00_start_here.ipynb"]
    headless = not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or platform.system() == "Darwin")
    if headless or args.no_browser:  # else Python's webbrowser may start a text browser in this terminal
        command.append("--no-browser")
    if hasattr(os, "getuid") and os.getuid() == 0:  # containers often run as root; Jupyter refuses it otherwise
        command.append("--allow-root")
    print("Starting JupyterLab on 127.0.0.1; open the URL with the token that it prints below.", flush=True)
    os.execv(sys.executable, command)
    return 0  # not reached


def _bench(args: argparse.Namespace) -> int:
    scripts = sorted((ROOT / "bench").glob("bench_*.py"))
    if args.only:
        scripts = [s for s in scripts if args.only in s.stem]
    if not scripts:
        print(f"error: no benchmark in {ROOT / 'bench'} matches {args.only!r}", file=sys.stderr)
        return 2
    failed = 0
    for script in scripts:
        failed += subprocess.call([sys.executable, str(script)]) != 0
    return 1 if failed else 0


def parser() -> argparse.ArgumentParser:
    top = argparse.ArgumentParser(prog="python -m tsnvae_lite", description=__doc__.splitlines()[0])
    commands = top.add_subparsers(dest="command", required=True, metavar="command")

    p = commands.add_parser("doctor", help="check versions, headless rendering and torch; exit 1 with the fix")
    p.set_defaults(run=_doctor)

    p = commands.add_parser("notebooks", help="generate the student notebooks from solutions/, or check they are fresh")
    p.add_argument("action", choices=("build", "check"), help="build: write notebooks/; check: exit 1 if stale")
    p.add_argument("--solutions", default=str(ROOT / "solutions"), help="folder of complete notebooks")
    p.add_argument("--notebooks", default=str(ROOT / "notebooks"), help="folder of student notebooks")
    p.set_defaults(run=_notebooks)

    p = commands.add_parser("lab", help="start JupyterLab on 127.0.0.1 with a token, at notebooks/00_start_here.ipynb")
    p.add_argument("--port", type=int, default=8888, help="first port to try (Jupyter moves up if it is taken)")
    p.add_argument("--no-browser", action="store_true", help="only print the URL, even with a desktop")
    p.set_defaults(run=_lab)

    p = commands.add_parser("bench", help="run the benchmarks in bench/ and print 'name: value unit' lines")
    p.add_argument("--only", default="", help="run only benchmarks whose file name contains this")
    p.set_defaults(run=_bench)
    return top


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    return args.run(args)
