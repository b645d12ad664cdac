"""docs/experiments.md#step-budget: a short run of every stage, and a digest of each JSON it wrote with
wall times left out, so two checkouts (before and after a change) can be compared to the last digit.

``python record/same_result.py OUT`` runs `reproduce --fast`, `study --fast`, and a `collect` / `train` /
`evaluate` chain (ts-nvae, nvae-tactile, cfil-tactilecnn) into OUT, one thread, then prints one
``digest FILE: SHA256`` line a JSON file; ``--digest-only OUT`` prints the digests of a finished OUT.
Run it from each checkout (or with PYTHONPATH set to it), into a new OUT each, and diff the two outputs.
About 5 minutes.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

WALL_TIMES = {"train_seconds", "tactile_phase_seconds", "seconds", "last_run_seconds", "wall_seconds",
              "collect_seconds", "seconds_mean"}  # what a machine's speed changes
PLACES = {"run", "checkpoint"}  # where OUT happens to be


def stripped(value):
    if isinstance(value, dict):
        return {k: stripped(v) for k, v in value.items() if k not in WALL_TIMES | PLACES}
    if isinstance(value, list):
        return [stripped(v) for v in value]
    return value


def run(out: Path) -> None:
    if out.exists() and any(out.iterdir()):  # every stage must run afresh, and kits before `collect --force` too
        raise SystemExit(f"{out} is not empty: give a new folder, or --digest-only {out} for its digests.")
    kit = [sys.executable, "-m", "tsnvae_lite"]
    d, r = out / "d", out / "r"
    steps = [["reproduce", "--fast", "--out", str(out / "fast"), "--threads", "1", "--quiet"],
             ["study", "--fast", "--out", str(out / "fast"), "--threads", "1", "--quiet"],
             ["collect", "--episodes", "6", "--seed", "3", "--out", str(d / "train.npz"), "--quiet"],
             ["collect", "--episodes", "4", "--seed", "4", "--out", str(d / "val.npz"), "--quiet"]]
    for variant, more in (("ts-nvae", ["--steps", "60", "--tactile-phase-steps", "40"]),
                          ("nvae-tactile", ["--steps", "40", "--tactile-phase-steps", "30"]), ("cfil-tactilecnn", [])):
        steps.append(["train", "--variant", variant, "--data", str(d / "train.npz"), "--val", str(d / "val.npz"),
                      "--out", str(r / variant), "--threads", "1", "--quiet", *more])
    steps.append(["evaluate", "--method", "ts-nvae", "--checkpoint", str(r / "ts-nvae"), "--trials", "3", "--seed", "5",
                  "--json", str(r / "trials.json"), "--quiet"])
    for step in steps:
        subprocess.run(kit + step, check=True, stdout=subprocess.DEVNULL)


def digests(out: Path) -> None:
    for path in sorted(out.rglob("*.json")):
        text = json.dumps(stripped(json.loads(path.read_text())), sort_keys=True)
        print(f"digest {path.relative_to(out)}: {hashlib.sha256(text.encode()).hexdigest()}")


def main() -> None:
    if sys.argv[1] != "--digest-only":
        run(Path(sys.argv[1]))
    digests(Path(sys.argv[-1]))


if __name__ == "__main__":
    main()
