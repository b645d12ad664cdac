"""`python -m tsnvae_lite reproduce --pose`: beyond the paper, the full-pose table (x, y and yaw).

The paper's protocol on the full-pose cell (``CellConfig.full_pose()``: grasps turned by up to ±θ_g,
yaw-rate actions), and the methods that can act on it, each judged by 40 physics trials:

    OUT/pose/data/{train,val}.npz      30 training and 70 validation episodes, full pose
    OUT/pose/runs/<method>/            ts-nvae-pose and the three CFIL baselines, trained on them
    OUT/pose/trials/<method>.json      their insertion trials in the full-pose cell
    OUT/pose/pose_table.md, .json      success, XY error (mm) and yaw error (deg), mean ± std

Sizes and seeds are :class:`~tsnvae_lite.experiments.reproduce.ReproduceConfig`'s, so ``--fast`` works
as for Table I; every stage is kept and a second run resumes.
"""

from __future__ import annotations

import time
from dataclasses import asdict
from pathlib import Path

from tsnvae_lite import files, methods
from tsnvae_lite.experiments.common import cached_trials, timing, took, train_method
from tsnvae_lite.experiments.reproduce import ReproduceConfig, datasets, machine

POSE_METHODS = ("ts-nvae-pose", *methods.CFIL_METHODS)  # every method that estimates (x, y, yaw)


def table_markdown(summaries: dict[str, dict], times: dict | None = None) -> str:
    """The full-pose table: successes, the XY positioning error and the yaw error of each method (and, given
    ``times`` (common.timing), the pipeline's time)."""
    lines = ["| Method | success | XY error [mm] | yaw error [deg] | converged, time [s] |", "|---|---|---|---|---|"]
    for name in POSE_METHODS:
        s = summaries[name]
        converged = f"{s['converged']}/{s['trials']}" + ("" if s["seconds_mean"] is None
                                                         else f", {s['seconds_mean']:.2f}")
        lines.append(f"| `{name}` | {100 * s['successes'] / s['trials']:.0f}% ({s['successes']}/{s['trials']}) | "
                     f"{s['error_mm_mean']:.2f} ± {s['error_mm_std']:.2f} | "
                     f"{s['yaw_error_deg_mean']:.2f} ± {s['yaw_error_deg_std']:.2f} | {converged} |")
    lines += ["", "XY error: plug axis to socket axis when the controller stops; yaw error: the plug's turn against "
                  "the socket's, absolute; mean ± std over the trials. Success: contact physics of the descent."
                  + ("" if times is None else f" {took('pipeline', times)}")]
    return "\n".join(lines) + "\n"


def run(out: Path, config: ReproduceConfig = ReproduceConfig(), threads: int = 0, progress: bool = True) -> str:
    """The full-pose pipeline into OUT/pose; returns its table as markdown (also OUT/pose/pose_table.md)."""
    from tsnvae_lite.sim import Cell, CellConfig
    from tsnvae_lite.sim.config import FULL_POSE

    started = time.perf_counter()
    out = Path(out) / "pose"
    train_data, val_data = datasets(out / "data", config.train_episodes, config.val_episodes, config.seed, progress,
                                    FULL_POSE)
    for method in POSE_METHODS:
        train_method(method, out / "runs" / method, train_data, val_data, config.seed, config.world_model_steps,
                     config.tactile_phase_steps, config.cfil_steps, config.tactile_steps, threads, progress,
                     minutes=config.world_model_minutes)
    cell = Cell(CellConfig.full_pose())
    try:
        summaries = {method: cached_trials(method, out / "runs" / method, out / "trials" / f"{method}.json",
                                           config.trials_main, config.seed, out / "data" / "train.npz", cell,
                                           progress)["summary"] for method in POSE_METHODS}
    finally:
        cell.close()
    times = timing(out / "pose.json", asdict(config), time.perf_counter() - started)
    files.write_json(out / "pose_table.json", summaries)
    table = table_markdown(summaries, times)
    files.write_text(out / "pose_table.md", table)
    files.write_json(out / "pose.json", {"config": asdict(config), **times, "threads": threads})
    return table


def publish(results: Path, reference: Path) -> Path:
    """Make ``results``' full-pose table the kit's reference, ``reference``: the table, the command, the machine,
    the date."""
    import datetime

    record = files.read_json(results / "pose" / "pose.json",
                             f"run `python -m tsnvae_lite reproduce --pose --out {results}` first")
    if record.get("config") != asdict(ReproduceConfig(**{**record.get("config", {}),
                                                         "world_model_minutes": ReproduceConfig.world_model_minutes})):
        raise ValueError(f"{results / 'pose'} was made with other sizes than the defaults; "
                         "the reference is the paper's protocol.")
    threads = f" --threads {record['threads']}" if record.get("threads") else ""
    table = (results / "pose" / "pose_table.md").read_text().strip()
    return files.write_text(reference, f"# The full-pose table (beyond the paper)\n\nMade by "
                            f"`python -m tsnvae_lite reproduce --pose --out {results.name}{threads}` "
                            f"(seed {record['config']['seed']}) on {machine()}, "
                            f"{datetime.date.today().isoformat()}; copied here by "
                            f"`python -m tsnvae_lite reference {results.name}`.\n\n{table}\n")
