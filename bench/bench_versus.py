"""Time to the latent goals (r >= 0.999 and a slope within 2% on both axes), this checkout against an
earlier commit, side by side in one sitting: the same data seed, the same threads, each kit in a
process of its own on its own core, each trained and judged by its own commands.

The earlier kit is unpacked from git (``git archive REF``). Each kit collects the data seed's episodes
with its own ``collect`` (training seed 2k, validation seed 2k + 1, as ``study`` draws them; the two
data files are compared), then trains ts-nvae with its own defaults through its own ``train``, in
chunks of ``--every`` steps (running ``train`` again resumes), with no tactile phase: the camera's
figures do not depend on it. After each chunk it prints r, slope and the joint steps' seconds from
the run's metrics.json; at the end, the step and seconds from which the goals hold, and the ratio.

    python bench/bench_versus.py REF [--steps 1000] [--ref-steps 2437] [--data-seed 0] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from tsnvae_lite import paths

R_GOAL, SLOPE_GOAL = 0.999, 0.02


def meets_goals(row: dict) -> bool:
    return all(r >= R_GOAL for r in row["r"]) and all(abs(s - 1) <= SLOPE_GOAL for s in row["slope"])


def unpack(ref: str, where: Path) -> Path:
    """The library of commit ``ref``, unpacked once into ``where``."""
    if not (where / "tsnvae_lite").is_dir():
        where.mkdir(parents=True, exist_ok=True)
        archive = subprocess.run(["git", "-C", str(paths.ROOT), "archive", ref], check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(where)], input=archive, check=True)
    return where


def converge(name: str, kit: Path, out: Path, steps: int, every: int, seed: int, threads: int) -> list[dict]:
    """Train ts-nvae with ``kit``'s own CLI in chunks of ``every`` steps; a row of figures a chunk."""
    cli, env = [sys.executable, "-m", "tsnvae_lite"], {**os.environ, "PYTHONPATH": str(kit)}
    def kit_run(*args: str) -> None:  # cwd=kit: `-m tsnvae_lite` imports that kit's library
        subprocess.run(cli + list(args), cwd=kit, env=env, check=True, stdout=subprocess.DEVNULL)
    for split, episodes, data_seed in (("train", 30, 2 * seed), ("val", 70, 2 * seed + 1)):
        if not (out / f"{split}.npz").exists():
            kit_run("collect", "--episodes", str(episodes), "--seed", str(data_seed),
                    "--out", str(out / f"{split}.npz"), "--quiet")
    rows = []
    for target in sorted({*range(every, steps, every), steps}):
        kit_run("train", "--variant", "ts-nvae", "--data", str(out / "train.npz"), "--val", str(out / "val.npz"),
                "--out", str(out / "run"), "--steps", str(target), "--tactile-phase-steps", "0", "--minutes", "0",
                "--threads", str(threads), "--quiet")  # no time cap: earlier kits stopped Table I's runs at 10 min
        metrics = json.loads((out / "run" / "metrics.json").read_text())
        if metrics["steps"] != target:
            raise RuntimeError(f"{name} stopped at step {metrics['steps']}, not {target}: {out / 'run'} was trained "
                               f"further before; delete it to measure again.")
        rows.append({"step": metrics["steps"], "seconds": metrics["train_seconds"], "r": metrics["r"],
                     "slope": metrics["slope"]})
        row = rows[-1]
        print(f"{name} step {row['step']}: r {row['r'][0]:.4f} / {row['r'][1]:.4f}, slope {row['slope'][0]:.3f} / "
              f"{row['slope'][1]:.3f} X / Y, {row['seconds']:.0f} s", flush=True)
    return rows


def goals_held_from(rows: list[dict]) -> dict | None:
    return next((row for k, row in enumerate(rows) if all(meets_goals(later) for later in rows[k:])), None)


def same_data(a: Path, b: Path) -> bool:
    with np.load(a, allow_pickle=False) as x, np.load(b, allow_pickle=False) as y:
        shared = {k for k in set(x.files) & set(y.files) if x[k].dtype.kind in "fiub"}  # the arrays, not the labels
        return {"camera", "action"} <= shared and all(np.array_equal(x[k], y[k]) for k in shared)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("ref", help="the earlier commit (any name git knows)")
    p.add_argument("--steps", type=int, default=1000, help="this kit's joint steps (Table I's)")
    p.add_argument("--ref-steps", type=int, default=2437, help="the earlier kit's joint steps (its Table I's)")
    p.add_argument("--every", type=int, default=100, help="steps between evaluations")
    p.add_argument("--data-seed", type=int, default=0, help="data seed k (0 is Table I's data)")
    p.add_argument("--threads", type=int, default=1, help="torch threads of each kit (two kits run at once)")
    p.add_argument("--out", default=str(paths.ROOT / "runs" / "bench" / "versus"),
                   help="where kits, data and runs are kept")
    args = p.parse_args()
    out = Path(args.out) / f"data-seed-{args.data_seed}"
    ref = subprocess.run(["git", "-C", str(paths.ROOT), "rev-parse", "--short", args.ref], check=True,
                         capture_output=True, text=True).stdout.strip()
    kits = {"kit": (paths.ROOT, out / "kit", args.steps),
            f"ref {ref}": (unpack(ref, Path(args.out) / f"kit-{ref}"), out / f"ref-{ref}", args.ref_steps)}
    with ThreadPoolExecutor(len(kits)) as pool:  # each waits on its kit's process, one a core
        futures = {name: pool.submit(converge, name, kit, run, steps, args.every, args.data_seed, args.threads)
                   for name, (kit, run, steps) in kits.items()}
        results = {name: future.result() for name, future in futures.items()}
    kit_dir, ref_dir = kits["kit"][1], kits[f"ref {ref}"][1]
    print(f"same data: {all(same_data(kit_dir / f, ref_dir / f) for f in ('train.npz', 'val.npz'))}")
    held = {name: goals_held_from(rows) for name, rows in results.items()}
    for name, row in held.items():
        print(f"{name} meets_goals_from: "
              + ("never" if row is None else f"step {row['step']}, {row['seconds']:.0f} s"))
    if all(held.values()):
        print(f"time_to_goals_ratio: {held['kit']['seconds'] / held[f'ref {ref}']['seconds']:.2f} (kit / ref {ref})")


if __name__ == "__main__":
    main()
