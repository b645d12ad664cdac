"""The kit's lessons, in the order they are taught, and what they train: data and runs kept for reuse.

:data:`LESSONS` declares each lesson once (its notebook, what it trains and runs); :func:`prepare` trains them all once
(``python -m tsnvae_lite lessons prepare``), so a class does not wait for training.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np

from tsnvae_lite import files, limits, methods, paths, runmode
from tsnvae_lite.experiments.reproduce import ReproduceConfig
from tsnvae_lite.teaching import answer_key, mine

if TYPE_CHECKING:
    from tsnvae_lite import train

SIGMA_SWEEP = (1.0, 1e-2, 1e-4)  # σ_x, m: lesson 04's sweep, from NewtonianVAE's 1 to the paper's 1e-4
# The lessons teach the paper's objective and networks: without the moved walks and the wider, border-repeating
# camera that Table I's runs add (departures of the kit's, docs/departures.md); the tactile phase likewise without
# its weight decay (lessons.train_config).
PAPER_SETTINGS = {"camera_warp": 0.0, **methods.PAPER_CAMERA}
YOURS_FILE = "yours.json"  # in a run the student's functions trained: in which lesson, and which functions


@dataclass(frozen=True)
class Budget:
    """A lesson's training, in steps rather than minutes, so a seed gives the same figures on any machine."""

    steps: int  # joint optimiser steps of each world model (paper: 200 000)
    tactile_phase_steps: int  # of the closing tactile phase (train.tactile_phase); 0 for a model without the branch


TEST_BUDGET = Budget(150, 150)  # test mode: a short run that still shows the trend
TABLE_ONE = ReproduceConfig()  # Table I's budget, which lesson 07 trains on


@dataclass(frozen=True)
class Lesson:
    """One lesson, declared once: its notebook and what it teaches (README's table), what it trains and runs (its
    code, `lessons prepare`) and what the answer key measures of it (`lessons key`)."""

    stem: str  # its notebook's name in notebooks/ and solutions/
    title: str
    teaches: str
    runs: tuple[tuple[str, str, dict], ...] = ()  # (the label it shows, the variant, its settings): train_lesson's
    budget: Budget | None = None  # of each run in the full setting (test mode: TEST_BUDGET): its own training stays
    #                               within 10 minutes on a 2-core CPU (docs/experiments.md#lesson-budgets)
    full_pose: bool = False  # trains and runs on the full-pose protocol (x, y, yaw)
    trials: str = ""  # the run beside the three CFIL baselines in its insertion trials
    earlier: str = ""  # the earlier lesson whose runs (the same models, budget and data) it goes on with: the
    #                    student's, where their functions trained one there (students_run)
    figures: Callable[[], dict[str, float]] | None = None  # its answer-key figures that are not of runs or trials

    def path(self, folder: str = "notebooks") -> Path:
        return paths.ROOT / folder / f"{self.stem}.ipynb"

    @property
    def available(self) -> bool:
        return self.path("notebooks").exists()


def _corner_darkening() -> dict[str, float]:
    from tsnvae_lite.sim import gelsight

    return {"no contact: corner_darkening": gelsight.TactileSensor().corner_darkening()}


_TS_NVAE = (("ts-nvae", "ts-nvae", PAPER_SETTINGS),)
LESSONS = (
    Lesson("00_start_here", "Start here", "what the kit teaches, the environment check, how exercises work"),
    Lesson("01_the_cell", "The simulated cell", "UR5e, gripper, GelSight finger, USB plug and hub; the data protocol; "
           "insertion by physics", figures=lambda: answer_key.curve_figures(insertion_curve())),
    Lesson("02_gelsight_sensor_model", "The GelSight sensor model", "from the plug pressed into the gel to a tactile "
           "image", figures=_corner_darkening),
    Lesson("03_newtonian_vae", "The NewtonianVAE baseline", "a latent space with Newtonian dynamics, and what goes "
           "wrong on this task",
           runs=(("nvae", "nvae", PAPER_SETTINGS), ("nvae-trainabc", "nvae-trainabc", PAPER_SETTINGS)),
           budget=Budget(1200, 0)),
    Lesson("04_sigma_x_failure", "Why sigma_x = 1 fails", "the transition uncertainty pins the latent to metres",
           runs=tuple((f"sigma_x = {s:g} m", "ts-nvae-sigma1" if s == 1.0 else "ts-nvae",
                       {"sigma_x": s, **PAPER_SETTINGS}) for s in SIGMA_SWEEP),
           budget=Budget(800, 800)),  # three runs; the latent's scale shows long before the paper's budget
    Lesson("05_ts_nvae", "TS-NVAE", "the tactile branch and the domain-knowledge KLs",
           runs=_TS_NVAE + (("ts-nvae-noaddkl", "ts-nvae-noaddkl", PAPER_SETTINGS),), budget=Budget(1200, 1750)),
    Lesson("06_control_vs_cfil", "Proportional control versus CFIL", "positioning in the latent space, judged by "
           "insertion; Table I regenerated", runs=_TS_NVAE, budget=Budget(1200, 1750), trials="ts-nvae",
           earlier="05_ts_nvae"),
    Lesson("07_beyond_full_pose", "Beyond the paper: full pose", "the grasp's yaw, a 3-D latent (x, y, θ), P-control "
           "and CFIL in full pose", runs=(("ts-nvae-pose", "ts-nvae-pose", {}),),
           budget=Budget(TABLE_ONE.world_model_steps, TABLE_ONE.tactile_phase_steps),  # docs/experiments.md#full-pose
           full_pose=True, trials="ts-nvae-pose"),
)
# Views of LESSONS, by stem
WORLD_MODELS = {lesson.stem: lesson.runs for lesson in LESSONS if lesson.runs}
BUDGETS = {lesson.stem: lesson.budget for lesson in LESSONS if lesson.runs}
FULL_POSE_LESSONS = tuple(lesson.stem for lesson in LESSONS if lesson.full_pose)
TRIAL_LESSONS = {lesson.stem: lesson.trials for lesson in LESSONS if lesson.trials}
EARLIER = {lesson.stem: lesson.earlier for lesson in LESSONS if lesson.earlier}


def table() -> str:
    """A markdown table of the lessons, marking those not yet in this copy of the kit."""
    rows = ["| notebook | lesson | what it teaches |", "|---|---|---|"]
    for lesson in LESSONS:
        name = f"`{lesson.stem}`" if lesson.available else f"`{lesson.stem}` (not in this version yet)"
        rows.append(f"| {name} | {lesson.title} | {lesson.teaches} |")
    return "\n".join(rows)


def datasets(train_episodes: int = 30, val_episodes: int = 70, full_pose: bool = False):
    """The lessons' training (seed 0) and validation (seed 1) episodes; ``full_pose``: on the full-pose protocol
    (``CellConfig.full_pose()``). Collected once (seconds) into runs/lessons/data/, in a folder named by the
    code that collects them, then read from there by every lesson."""
    from tsnvae_lite.experiments import reproduce
    from tsnvae_lite.sim.config import FULL_POSE

    # a changed sensor, arm or walk collects again
    digest = source_digest(paths.LIBRARY / "data.py", paths.LIBRARY / "sim")
    folder = paths.LESSON_RUNS / "data" / f"{'pose-' if full_pose else ''}{train_episodes}-{val_episodes}-{digest}"
    with files.one_at_a_time(folder):
        return reproduce.datasets(folder, train_episodes, val_episodes, seed=0, progress=False,
                                  cell_settings=FULL_POSE if full_pose else None)


def source_digest(*sources: Path) -> str:
    """sha1 of the files in ``sources`` (files, or folders read whole), bytecode aside: what a kept result
    was computed by, so that changed code never serves it."""
    digest = hashlib.sha1()
    for source in sources:
        for path in sorted(source.rglob("*")) if source.is_dir() else [source]:
            if path.is_file() and path.suffix != ".pyc":
                digest.update(path.read_bytes())
    return digest.hexdigest()[:8]


def lesson_datasets(lesson: str):
    """The data ``lesson`` trains on: the paper's protocol, or the full pose for :data:`FULL_POSE_LESSONS`."""
    return datasets(full_pose=lesson in FULL_POSE_LESSONS)


def budget(lesson: str) -> Budget:
    """The training budget of ``lesson`` in this mode."""
    if lesson not in BUDGETS:
        raise KeyError(f"lesson {lesson!r} trains no world model; these do: {', '.join(BUDGETS)}.")
    return runmode.pick(full=BUDGETS[lesson], test=TEST_BUDGET)


def threads() -> int:
    """Torch threads of every lesson run, fixed because sums split over another count round otherwise and the
    answer key holds for one count: two in the full setting (one on a single core); one in test mode, where
    CI runs two notebooks at once and two threads each would fight over the cores
    (docs/experiments.md#thread-choice)."""
    return runmode.pick(full=min(2, limits.cores()), test=1)


def warn_if_cores_busy() -> None:
    """Say so when another process keeps a core busy: two training threads then wait on it, several times slower."""
    from tsnvae_lite import compute

    if threads() >= 2 and compute.busy_cores_of_others() >= 0.5:
        print("Another process keeps a core busy (another notebook's kernel?): the two training threads will wait on "
              "it and train several times slower. Stop it, or shut the other kernels down, before training.")


def pipeline(lesson: str, stage: str) -> tuple[str, ...]:
    """The functions of ``lesson``'s exercises that its ``stage`` (training, trials or rendering) runs: the
    student's, where their checks passed, else the library's."""
    from tsnvae_lite.teaching.catalogue import EXERCISES, STAGES

    if stage not in STAGES:
        raise ValueError(f"stage={stage!r}: one of {', '.join(STAGES)}.")
    return tuple(dict.fromkeys(e.function_name for e in EXERCISES if e.lesson == lesson and e.pipeline == stage))


def train_lesson(lesson: str, datasets, progress: bool = True, live: bool = True,
                 earlier: bool = True) -> dict[str, tuple]:
    """Train (or pick up) the world models of ``lesson``: {label: (model, Evaluation, metrics)}, with the
    student's passed functions of :func:`pipeline` in place of the library's. ``live``: in a notebook, one
    figure of their loss terms and r as they train (a picked-up run's from its history). ``earlier``: a lesson
    of :data:`EARLIER` goes on with the run the student's functions trained in that lesson, where there is one
    (:func:`students_run`); off, the library's (the answer key's, `lessons prepare`'s)."""
    from tsnvae_lite import models
    from tsnvae_lite.viz.training_plot import TrainingPlot

    names = pipeline(lesson, "training")
    plot = TrainingPlot(f"{lesson}: what the training recorded") if live else None
    runs = {}
    with mine.installed(names) as students:
        for label, variant, settings in WORLD_MODELS[lesson]:
            config, yours = models.variant(variant, **settings), mine.fingerprint(names)
            if not yours and earlier and lesson in EARLIER:
                yours = students_run(EARLIER[lesson], config, datasets[0], budget(lesson))
            runs[label] = run(config, datasets, budget(lesson), progress=progress, yours=yours,
                              report=None if plot is None else plot.reporter(label))
            if students:
                files.write_json(run_folder(config, datasets[0], budget(lesson), yours=yours) / YOURS_FILE,
                                 {"lesson": lesson, "functions": students})
    return runs


def students_run(lesson: str, config, train_data, budget: Budget) -> str:
    """The :func:`mine.fingerprint` of the newest finished run of ``config`` on this budget and data that a
    student's functions trained in ``lesson`` (``-yours-`` in runs/lessons/), "" when there is none."""
    from tsnvae_lite import train

    def trained_in_lesson(run: Path) -> bool:
        kept = run / YOURS_FILE
        return (run / train.METRICS).is_file() and kept.is_file() and \
            files.read_json(kept, f"delete {run} and train it again").get("lesson") == lesson

    head, _, digest = run_folder(config, train_data, budget).name.rpartition("-")
    finished = [run for run in paths.LESSON_RUNS.glob(f"{head}-yours-*-{digest}") if trained_in_lesson(run)]
    if not finished:
        return ""
    newest = max(finished, key=lambda run: (run / train.METRICS).stat().st_mtime)
    return newest.name[len(f"{head}-yours-"):-len(f"-{digest}")]


def earlier_line(lesson: str, datasets) -> str:
    """Which run a lesson of :data:`EARLIER` goes on with: the student's from the earlier lesson, trained with their
    functions, or the library's (and how to make it theirs)."""
    from tsnvae_lite import models

    if lesson not in EARLIER:
        raise KeyError(f"{lesson!r} trains its own runs; these go on with an earlier lesson's: {', '.join(EARLIER)}.")
    lines = []
    for label, variant, settings in WORLD_MODELS[lesson]:
        config = models.variant(variant, **settings)
        yours = students_run(EARLIER[lesson], config, datasets[0], budget(lesson))
        if yours:
            kept = run_folder(config, datasets[0], budget(lesson), yours=yours) / YOURS_FILE
            functions = files.read_json(kept, "run that lesson's training cell again")["functions"]
            lines.append(f"{label}: your run of lesson {EARLIER[lesson][:2]}, trained with your {', '.join(functions)}")
        else:
            lines.append(f"{label}: the library's run of lesson {EARLIER[lesson][:2]}; pass that lesson's checks and "
                         f"run its training, and this lesson goes on with your model")
    return "; ".join(lines)


def outcome_line(lesson: str, runs: dict[str, tuple]) -> str:
    """One line on the student's own pipeline in ``lesson``: whose functions trained its runs, and what each learnt
    (r and slope per axis; the mean insertion-position error where the run predicts one)."""
    names = pipeline(lesson, "training")
    whose = "Your pipeline" if any(mine.is_yours(name) for name in names) else "The library's pipeline"
    learnt = []
    for label, (_, e, _) in runs.items():
        errors = e.xg_errors_mm
        learnt.append(f"{label}: r {' / '.join(f'{r:.3f}' for r in e.r)}, "
                      f"slope {' / '.join(f'{s:.2f}' for s in e.slope)}"
                      + ("" if errors is None else f", insertion error {errors.mean():.2f} mm"))
    return f"{whose} ({mine.line(names)}) trained {'; '.join(learnt)}."


def history(lesson: str, label: str, datasets) -> "train.History":
    """What ``lesson``'s run ``label`` recorded as it trained (``train.History``), read from its checkpoint: the
    run :func:`train_lesson` trained with the functions of the student's it uses now."""
    from tsnvae_lite import models, train

    found = {name: (variant, settings) for name, variant, settings in WORLD_MODELS[lesson]}
    if label not in found:
        raise KeyError(f"{lesson} has no run {label!r}; its runs are {', '.join(map(repr, found))}.")
    variant, settings = found[label]
    return train.read_history(run_folder(models.variant(variant, **settings), datasets[0], budget(lesson),
                                         yours=mine.fingerprint(pipeline(lesson, "training"))))


def cfil_config():
    """Lesson 06's CFIL settings: the kit's, or a few steps in test mode."""
    from tsnvae_lite.baselines import cfil

    return runmode.pick(full=cfil.CFILConfig(), test=cfil.CFILConfig(coarse_steps=30, tactile_steps=20))


def train_cfil(datasets, cell=None, progress: bool = True) -> dict[str, Path]:
    """Train (or pick up) the three CFIL baselines on a lesson's data (06's, or 07's full pose): {variant: run
    folder}."""
    from tsnvae_lite import compute
    from tsnvae_lite.baselines import cfil

    compute.use_cpu(threads())  # as the world models train: the answer key holds for one thread count
    config = cfil_config()
    key = hashlib.sha1(json.dumps(config.to_dict(), sort_keys=True).encode())
    for array in (datasets[0].camera, datasets[0].tactile, datasets[1].camera):
        key.update(np.ascontiguousarray(array).data)
    pose = "-pose" if np.shape(datasets[0].eval_position)[-1] == 3 else ""
    folders = {variant: paths.LESSON_RUNS / f"{variant}{pose}-{key.hexdigest()[:8]}" for variant in cfil.VARIANTS}
    for variant, folder in folders.items():
        metrics = folder / cfil.METRICS
        with files.one_at_a_time(folder):
            if not metrics.exists() or "stale" in json.loads(metrics.read_text()):  # else trained with these settings
                cfil.train(variant, datasets[0], folder, seconds=3600, validation=datasets[1], config=config,
                           cell=cell, progress=progress)
    return folders


def trials(estimators: dict, cell, progress: bool = True, yours: tuple[str, ...] = ()) -> dict[str, dict]:
    """Lesson 06's and 07's insertion trials: the same seeded grasps and starts for each estimator (40, as the
    paper ran for its main rows; 4 in test mode). ``yours``: the student's functions (:mod:`~tsnvae_lite.teaching.mine`)
    that drive the world models' trials in place of the library's; the CFIL baselines keep the library's controller."""
    from tsnvae_lite import insertion_trials
    from tsnvae_lite.baselines import cfil

    trials = runmode.pick(full=insertion_trials.TrialConfig().trials, test=4)
    config = insertion_trials.TrialConfig(trials=trials, seed=0)
    reports = {}
    for name, estimator in estimators.items():
        with mine.installed(() if name in cfil.VARIANTS else yours):
            reports[name] = insertion_trials.run_trials(estimator, config, cell, progress=progress)
    return reports


INSERTION_OFFSETS_MM = (0, 0.25, 0.5, 0.75, 1, 1.25, 1.5, 2, 3)  # lesson 01's success curve


def insertion_curve() -> list[dict]:
    """Lesson 01's success curve: physics trials at each offset, 100 an offset (8 in test mode), seeded."""
    from tsnvae_lite.sim import insertion

    return insertion.success_curve(list(INSERTION_OFFSETS_MM), trials=runmode.pick(full=100, test=8), seed=0)


def lesson_trials(lesson: str, datasets, progress: bool = True) -> dict[str, dict]:
    """The trials of a lesson of :data:`TRIAL_LESSONS`: its world model and the three CFIL baselines, trained on
    ``datasets`` (or picked up), each run on the same seeded trials in the lesson's cell."""
    from tsnvae_lite import insertion_trials
    from tsnvae_lite.baselines import cfil
    from tsnvae_lite.sim import Cell, CellConfig

    label = TRIAL_LESSONS[lesson]
    with Cell(CellConfig.full_pose() if lesson in FULL_POSE_LESSONS else CellConfig()) as cell:
        estimators = {label: insertion_trials.WorldModelEstimator(train_lesson(lesson, datasets, progress,
                                                                               earlier=False)[label][0]),
                      **{variant: cfil.load(folder)
                         for variant, folder in train_cfil(datasets, cell, progress).items()}}
        return trials(estimators, cell, progress, yours=pipeline(lesson, "trials"))


def measure_key(progress: bool = True, only: tuple[str, ...] = (), another_machine: bool = False) -> dict:
    """Measure every figure the lessons print beside the answer key (training or picking up the runs, and
    running the lessons' trials), and record them in the key; ``only``: just these lessons, the others kept;
    ``another_machine``: as this machine's figures beside the key (:func:`answer_key.record`)."""
    from tsnvae_lite.experiments.reproduce import machine

    chosen = only or tuple(lesson.stem for lesson in LESSONS)
    unknown = [stem for stem in chosen if stem not in {lesson.stem for lesson in LESSONS}]
    if unknown:
        raise ValueError(f"lessons {unknown}: name them by their notebook's stem, e.g. 07_beyond_full_pose.")
    figures = {}
    for lesson in (lesson for lesson in LESSONS if lesson.stem in chosen):
        if lesson.figures is not None:
            figures[lesson.stem] = lesson.figures()
        if lesson.runs:
            data = lesson_datasets(lesson.stem)
            runs = train_lesson(lesson.stem, data, progress, earlier=False)
            figures[lesson.stem] = answer_key.world_model_figures(runs)
        if lesson.trials:
            figures[lesson.stem].update(answer_key.trial_figures(lesson_trials(lesson.stem, data, progress)))
    if another_machine and only:
        raise ValueError("--another-machine measures every lesson: leave out --lesson.")
    budgets = {lesson: asdict(budget(lesson)) for lesson in BUDGETS}
    return answer_key.record(figures, budgets, machine(), keep=bool(only),
                             another_machine=another_machine)


def table_one(out: Path, run: bool = False) -> tuple[str, Path] | None:
    """Lesson 06's Table I: (markdown, error figure) of the finished ``reproduce`` in ``out``, or, with
    ``run``, of one run now (tens of minutes on a 2-core CPU). In test mode, a short run, kept in runs/lessons/
    for this code's version (seconds; the next test-mode run picks it up). None, with what to do printed, when
    there is none and ``run`` is off."""
    from tsnvae_lite.experiments import reproduce

    if runmode.is_test_mode():
        out = paths.LESSON_RUNS / f"table1-test-{source_digest(paths.LIBRARY, paths.ASSETS)}"
        with files.one_at_a_time(out):
            return reproduce.run(out, reproduce.ReproduceConfig.fast(), progress=False), out / "errors.png"
    if run:
        with files.one_at_a_time(out):  # a `make reproduce` into the same folder: wait for it, then resume
            return reproduce.run(out), out / "errors.png"
    if (out / "reproduce.json").is_file() and (out / "table1.md").is_file():
        return (out / "table1.md").read_text(), out / "errors.png"
    print(f"No finished reproduce run in {out}. In a terminal, run `make reproduce` (tens of minutes on a "
          f"2-core CPU; it resumes if stopped), then run this cell again, or set RUN_REPRODUCE = True to run it "
          f"here. The kit's reference table, measured the same way and with the time it took, is "
          f"docs/results/table1.md.")
    return None


def prepare(progress: bool = True) -> list[str]:
    """Train every run the lessons reuse, once: each lesson's world models and lessons 06's and 07's CFIL baselines.

    Runs already there are picked up, and an interrupted one resumes. Returns what was prepared.
    """
    done = []
    for lesson in WORLD_MODELS:
        data = lesson_datasets(lesson)
        for label in train_lesson(lesson, data, progress, earlier=False):
            done.append(f"{lesson}: {label}")
        if lesson in TRIAL_LESSONS:
            done += [f"{lesson}: {variant}" for variant in train_cfil(data, progress=progress)]
    return done


def run_folder(config, train_data, budget: Budget, seed: int = 0, yours: str = "") -> Path:
    """Where a lesson's run of ``config`` lives in runs/lessons/.

    Its name holds a digest of everything the run depends on: the model's and the training's settings,
    the checkpoint format and the training data's content (so a changed simulator, model or
    optimiser never serves an old run); ``yours``, the :func:`mine.fingerprint` of the student's functions it
    trains with, names a run of its own (``-yours-`` in the name).
    """
    from tsnvae_lite import train

    digest = hashlib.sha1(json.dumps([config.to_dict(), asdict(train_config(budget, seed)), train.FORMAT_VERSION],
                                     sort_keys=True).encode())
    for array in (train_data.camera, train_data.tactile, train_data.action):
        digest.update(np.ascontiguousarray(array).data)
    yours_part = f"yours-{yours}-" if yours else ""
    return paths.LESSON_RUNS / f"{config.variant}-sigma_x{config.sigma_x:g}-{yours_part}{digest.hexdigest()[:8]}"


def train_config(budget: Budget, seed: int = 0):
    """The training settings of a lesson's run: the kit's, on the lesson's budget and thread count, the tactile
    phase without its weight decay (the paper's objective, as :data:`PAPER_SETTINGS`)."""
    from tsnvae_lite import train

    return train.TrainConfig(steps=budget.steps, tactile_phase_steps=budget.tactile_phase_steps, seed=seed,
                             tactile_weight_decay=0.0, threads=threads())


def run(config, datasets, budget: Budget, seed: int = 0, progress: bool = True, yours: str = "",
        report: "train.Report | None" = None):
    """Train ``config`` (or pick up its finished run) for a lesson; returns (model, Evaluation, metrics).

    Runs live in runs/lessons/, one folder per settings and budget, so a notebook run again, or
    another lesson with the same model, reuses the checkpoint instead of training again. Each records
    r on the validation episodes about a dozen times (three in test mode; r is measured on a copy, so the
    figures do not depend on it); ``report``: ``train.train``'s, e.g. a live plot.
    """
    from tsnvae_lite import latent_metrics, train

    train_data, val_data = datasets
    out = run_folder(config, train_data, budget, seed, yours)
    settings = train_config(budget, seed)
    with files.one_at_a_time(out):  # another notebook training this run: wait for it, then pick its run up
        if not (out / train.METRICS).is_file():
            warn_if_cores_busy()
        result = train.train(config, settings, train_data, out, val_data, progress=progress,
                             r_every=train.r_every_for(budget.steps, runmode.pick(full=12, test=3)), report=report)
    model = train.load_model(out)
    return model, latent_metrics.evaluate(model, val_data), result


def rendering_difference(sensor, depths: list[np.ndarray]) -> int:
    """The largest difference, in grey levels, between ``sensor``'s tactile images of ``depths`` rendered with the
    student's passed shading functions (lesson 02's rendering :func:`pipeline`) and with the library's (the same
    noise for both): 0 when alike."""
    def images() -> list[np.ndarray]:
        return [sensor.render(depth, rng=np.random.default_rng(0)).astype(int) for depth in depths]

    library = images()
    with mine.installed(pipeline("02_gelsight_sensor_model", "rendering")):
        yours = images()
    return max(int(np.abs(a - b).max()) for a, b in zip(yours, library, strict=True))


def rendering_line(sensor, depths: list[np.ndarray]) -> str:
    """Lesson 02's closing line: whose shading rendered the lesson's tactile images, and how far from the library's."""
    shading = pipeline("02_gelsight_sensor_model", "rendering")
    if not any(mine.is_yours(name) for name in shading):
        return (f"the library's surface_normals and shade rendered these {len(depths)} tactile images: pass their "
                f"checks above and your own will")
    return (f"{mine.line(shading)} rendered these {len(depths)} tactile images: largest difference from the "
            f"library's rendering {rendering_difference(sensor, depths)} grey levels")


def controller_line(report: dict, method: str, names: tuple[str, ...]) -> str:
    """A trial lesson's closing line: whose controller (the functions ``names``, :mod:`~tsnvae_lite.teaching.mine`)
    drove ``method``'s trials (:func:`insertion_trials.run_trials`'s ``report``), and how they ended."""
    s = report["summary"]
    whose = "your" if any(mine.is_yours(name) for name in names) else "the library's"
    yaw = (f", yaw error {s['yaw_error_deg_mean']:.2f} ± {s['yaw_error_deg_std']:.2f} deg"
           if "yaw_error_deg_mean" in s else "")
    return (f"{whose} controller ({mine.line(names)}) inserted {s['successes']}/{s['trials']} with {method}, "
            f"positioning error {s['error_mm_mean']:.2f} ± {s['error_mm_std']:.2f} mm{yaw}")
