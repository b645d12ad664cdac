"""What `reproduce` and `study` share: printing progress, training a method, cached insertion trials, and the
time a pipeline took."""

from __future__ import annotations

import json
from pathlib import Path

from tsnvae_lite import files, methods


def say(message: str, progress: bool) -> None:
    if progress:
        print(message, flush=True)


def train_method(method: str, folder: Path, train_data, val_data, seed: int, world_model_steps: int,
                 tactile_phase_steps: int, cfil_steps: int, cfil_tactile_steps: int, threads: int, progress: bool,
                 minutes: float = 0.0, tag: str = "train") -> dict:
    """Train (or resume, or pick up) one of Table I's methods into ``folder``; returns its metrics.

    World models train for ``world_model_steps`` (capped at ``minutes`` of wall time if given) and
    resume from their checkpoint; a CFIL baseline with a metrics.json is already trained.
    """
    from tsnvae_lite import compute, models, train
    from tsnvae_lite.baselines import cfil

    with files.one_at_a_time(folder):  # a `train` command into this run folder: wait for it, then pick its run up
        if methods.get(method).kind == methods.CFIL:
            kept = folder / cfil.METRICS
            measured = files.read_json(kept, f"delete {folder} to train it again") if kept.exists() else {}
            if "stale" not in measured and measured:
                say(f"[{tag}] {folder.name}: already trained", progress)
                return measured
            say(f"[{tag}] {folder.name}: {train_data.episodes} episodes, seed {seed}", progress)
            compute.use_cpu(threads)
            cfil_config = cfil.CFILConfig(coarse_steps=cfil_steps, tactile_steps=cfil_tactile_steps)
            return cfil.train(method, train_data, folder, seconds=3600.0, seed=seed, progress=progress,
                              validation=val_data, config=cfil_config)
        cap = f", at most {minutes:g} min" if minutes else ""
        say(f"[{tag}] {folder.name}: {train_data.episodes} episodes, seed {seed}, {world_model_steps} steps{cap}",
            progress)
        train_config = train.TrainConfig(steps=world_model_steps, time_budget_s=60 * minutes,
                                         tactile_phase_steps=tactile_phase_steps, seed=seed, threads=threads,
                                         **methods.get(method).training)
        return train.train(models.variant(method), train_config, train_data, folder, val_data, progress=progress)


def cached_trials(method: str, run: Path, path: Path, trials: int, seed: int, goal_data: Path, cell,
                  progress: bool) -> dict:
    """The insertion trials of the model in ``run``, kept in ``path`` (run unless that holds as many)."""
    from tsnvae_lite import insertion_trials

    if path.exists():
        report = files.read_json(path, "delete it to run the trials again")
        if report.get("summary", {}).get("trials") == trials:
            say(f"[trials] {path.stem}: already run", progress)
            return report
    estimator = methods.load(method, run, goal_data)
    report = insertion_trials.run_trials(estimator, insertion_trials.TrialConfig(trials=trials, seed=seed), cell,
                                         progress=progress)
    report["method"] = method
    insertion_trials.write(report, path)
    return report


def timing(record: Path, config: dict, seconds: float) -> dict:
    """What a pipeline's record keeps of its time: ``seconds``, this run's wall time from start to end, and
    ``earlier_seconds``, each earlier run's, when ``record`` (the JSON an earlier run wrote) has the same
    ``config``: this run resumed what they made. The command holds its folder for the whole run
    (``files.one_at_a_time``), so no two runs overlap and no wait for the folder is in a run's time; each
    figure is one run's, and none is a sum."""
    earlier = []
    if record.is_file():
        before = files.read_json(record, "delete it; the run's stages are kept beside it")
        # An older kit's record has no earlier_seconds, and its seconds summed runs that could overlap: not kept.
        if before.get("config") == json.loads(json.dumps(config)) and "earlier_seconds" in before:
            earlier = before["earlier_seconds"] + [before["seconds"]]
    return {"seconds": round(seconds, 1), "earlier_seconds": earlier}


def took(what: str, times: dict) -> str:
    """The sentence that says how long the ``what`` (pipeline, study) took, from :func:`timing`'s figures."""
    earlier = times["earlier_seconds"]
    if not earlier:
        return f"The whole {what} took {times['seconds'] / 60:.1f} min."
    runs = f"{len(earlier)} earlier run" + ("s" if len(earlier) > 1 else "")
    return (f"This run of the {what} took {times['seconds'] / 60:.1f} min, its own wall time; it resumed what {runs} "
            f"into this folder had made, which took " + ", ".join(f"{s / 60:.1f}" for s in earlier) + " min.")
