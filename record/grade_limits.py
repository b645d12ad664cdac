"""What grading one lesson costs: the script behind docs/experiments.md#grade-limits.

For each lesson it grades the solution notebook as ``grade`` does (each exercise in a fenced child) in a
fresh process, and prints the points, the wall time and the largest child's peak memory, beside the
limit every child runs under (``sandbox.Limits``), as ``name: value unit`` lines.

    python record/grade_limits.py                       # full mode: the outcome checks train as graded
    TSNVAE_LITE_TEST=1 python record/grade_limits.py    # test mode
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

from tsnvae_lite.paths import ROOT, SOLUTIONS
from tsnvae_lite.teaching import grading, sandbox


def graded(path: Path) -> dict:
    """Grade one solution here; its children's peak is this process's RUSAGE_CHILDREN, KiB on Linux."""
    start = time.perf_counter()
    result = grading.grade_notebook("solution", path)
    return {"points": result.total, "out_of": result.out_of, "seconds": time.perf_counter() - start,
            "peak_mib": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--one", type=Path, help="grade this notebook alone and print its figures as JSON")
    args = parser.parse_args()
    if args.one:
        print(json.dumps(graded(args.one)))
        return
    print(f"fence: {sandbox.isolation()}")
    print(f"child_memory_limit: {sandbox.Limits().memory_bytes / 2 ** 20:.0f} MiB")
    for path in sorted(SOLUTIONS.glob("*.ipynb")):
        done = subprocess.run([sys.executable, __file__, "--one", str(path)], cwd=ROOT, capture_output=True,
                              text=True, check=True)
        figures = json.loads(done.stdout.splitlines()[-1])
        print(f"{path.stem}_points: {figures['points']} of {figures['out_of']}")
        print(f"{path.stem}_seconds: {figures['seconds']:.1f} s")
        print(f"{path.stem}_largest_child_peak: {figures['peak_mib']:.0f} MiB")


if __name__ == "__main__":
    main()
