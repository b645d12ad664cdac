"""`python -m tsnvae_lite <command>`: the kit's one command-line entry.

Each command imports what it needs when it runs, so `--help` answers at once.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from tsnvae_lite import limits, methods, paths, settings
from tsnvae_lite.limits import number

TRAIN_MINUTES = 10.0  # the `train` command's time cap by default: the paper's 200 k steps would take a CPU a day
INTERRUPTED = 130  # the exit status of a command stopped by Ctrl-C, as shells report it


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, not the usage block
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _declared(p: argparse.ArgumentParser, module: str, cls: str, name: str, flag: str, scale: float = 1.0,
              help: str | None = None, **kwargs) -> None:
    """An option for field ``name`` of config ``cls``: its declared default (÷ ``scale``) and comment as help."""
    field = settings.declared(module, cls)[name]
    default = field.default / scale if scale != 1.0 else field.default
    kind = kwargs.pop("type", float if scale != 1.0 else type(field.default))
    p.add_argument(flag, type=kind, default=kwargs.pop("default", default), help=help or field.comment, **kwargs)


def _check_outputs(outputs: list[tuple[str, str]], inputs: list[str] = (), force: bool = False) -> None:
    from tsnvae_lite import files

    files.check_outputs(outputs, inputs, force)


def _run_outputs(out: str) -> list[tuple[str, str]]:
    """What training writes into a run folder."""
    from tsnvae_lite import checkpoints

    return [(out, "run"), (str(Path(out) / checkpoints.CHECKPOINT), "checkpoint"),
            (str(Path(out) / checkpoints.METRICS), "json")]


def _training_into(out: str):
    """Hold the run folder ``out`` for this training alone: a second training into it is refused at once, not
    queued behind the first, since it would replace the first's checkpoint or resume from a half-made one."""
    from tsnvae_lite import files

    return files.one_at_a_time(out, refusal="wait for it to finish, or pass another --out")


def _doctor(args: argparse.Namespace) -> int:
    from tsnvae_lite import doctor

    result = doctor.report()
    print(result)
    return 0 if result.ok else 1


def _notebooks(args: argparse.Namespace) -> int:
    from tsnvae_lite.teaching import catalogue, guide, lessons, notebooks

    layout = notebooks.Layout(Path(args.solutions), Path(args.notebooks))
    try:
        if args.action == "build":
            changed = notebooks.build(layout)
            print(f"{len(changed)} student notebook(s) written" + "".join(f"\n  {p}" for p in changed))
            guide.write_section("exercises", catalogue.exercise_table())
            guide.write_section("lessons", lessons.table(), paths.ROOT / "README.md")
            print(f"{guide.GUIDE.name}: the exercises' table written; README.md: the lessons' table")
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


def _course(args: argparse.Namespace) -> int:
    from tsnvae_lite.teaching import course

    _check_outputs([(args.out, "run")])
    written = course.write(args.out)
    print(f"wrote {args.out}/nbgrader_config.py and {len(written)} source notebooks; in {args.out}, run "
          f"`nbgrader generate_assignment <lesson>` (LECTURERS.md has the whole workflow).")
    return 0


def _grade(args: argparse.Namespace) -> int:
    from tsnvae_lite.teaching import grading

    folder = Path(args.submissions)
    found = grading.submissions(folder) if folder.is_dir() else []
    feedback = [(str(grading.feedback_path(Path(args.csv), student)), "md") for student, _ in found]
    _check_outputs([(args.csv, "csv")] + feedback, [str(path) for _, path in found])
    results = grading.grade(folder, args.csv, timeout_s=args.timeout or grading.TIMEOUT_S, progress=not args.quiet)
    print(f"graded {len(results)} notebooks; wrote {args.csv} and {Path(args.csv).parent / 'feedback'}/")
    return 0


def _lessons(args: argparse.Namespace) -> int:
    import time

    from tsnvae_lite import runmode
    from tsnvae_lite.teaching import lessons

    started = time.perf_counter()
    if args.action == "key":
        from tsnvae_lite.teaching import answer_key, guide

        key = lessons.measure_key(progress=not args.quiet, only=tuple(args.lesson),
                                  another_machine=args.another_machine)
        guide.write_section("answer-key", answer_key.table(key))
        print(f"wrote {answer_key.KEY} and LECTURERS.md's answer key after {time.perf_counter() - started:.0f} s "
              f"({runmode.describe()})")
        return 0
    prepared = lessons.prepare(progress=not args.quiet)
    print(f"{len(prepared)} runs ready in {paths.LESSON_RUNS} after {time.perf_counter() - started:.0f} s "
          f"({runmode.describe()})" + "".join(f"\n  {line}" for line in prepared))
    return 0


def _release(args: argparse.Namespace) -> int:
    from tsnvae_lite.teaching import release

    _check_outputs([(args.out, "run")])
    written = release.build(args.out)
    print(f"wrote {len(written)} files into {args.out}: the student notebooks, the library and its set-up, "
          f"no solutions; students run `make lab` there.")
    return 0


def _hub(args: argparse.Namespace) -> int:
    from tsnvae_lite import classhub

    return classhub.main(args.port)


def _lab(args: argparse.Namespace) -> int:
    import os
    import platform

    from tsnvae_lite.viz import jupyter

    headless = not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or platform.system() == "Darwin")
    # Without a desktop, Python's webbrowser may start a text browser in this terminal.
    command = jupyter.lab_command(args.port, paths.ROOT, open_browser=not (headless or args.no_browser),
                                  as_root=hasattr(os, "getuid") and os.getuid() == 0, lecturer=args.lecturer)
    print("Starting JupyterLab on 127.0.0.1; open the URL with the token that it prints below.", flush=True)
    os.execv(sys.executable, command)
    return 0  # not reached


def _bench(args: argparse.Namespace) -> int:
    scripts = sorted(paths.BENCH.glob("bench_*.py"))
    if args.only:
        scripts = [s for s in scripts if args.only in s.stem]
    if not scripts:
        print(f"error: no benchmark in {paths.BENCH} matches {args.only!r}", file=sys.stderr)
        return 2
    failed = 0
    for script in scripts:
        failed += subprocess.call([sys.executable, str(script)]) != 0
    return 1 if failed else 0


def _collect(args: argparse.Namespace) -> int:
    from tsnvae_lite import data
    from tsnvae_lite.sim import CellConfig

    config = (CellConfig.full_pose if args.full_pose else CellConfig)(
        episodes=args.episodes, steps=args.steps, seed=args.seed, camera_resolution=args.resolution,
        collect_period=args.period)
    data.check_fits_memory(config)
    _check_outputs([(args.out, "npz")], force=args.force)
    dataset = data.collect(config, progress=not args.quiet)
    path = data.save(dataset, args.out)
    print(f"wrote {path}: {dataset.episodes} episodes x {dataset.steps} steps, camera {dataset.camera.shape[2]}px, "
          f"seed {config.seed}, {dataset.meta['collect_seconds']:.1f} s")
    return 0


def _insertion_curve(args: argparse.Namespace) -> int:
    from tsnvae_lite.sim import insertion

    try:
        offsets = [float(v) for v in args.offsets.split(",") if v.strip()]
        yaws = [float(v) for v in args.yaw_offsets.split(",") if v.strip()]
    except ValueError:
        print(f"error: --offsets {args.offsets!r} and --yaw-offsets {args.yaw_offsets!r} must be comma-separated "
              f"numbers (mm, deg), e.g. 0,0.5,1,2", file=sys.stderr)
        return 2
    if not offsets:
        raise ValueError(f"--offsets {args.offsets!r}: give at least one offset, in mm")
    if args.json:
        _check_outputs([(args.json, "json"), (str(Path(args.json).with_suffix(".png")), "png")])
    if yaws:
        rows = insertion.yaw_curve(yaws, offsets, args.trials, seed=args.seed)
        for row in rows:
            print(f"offset {row['offset_mm']:5.2f} mm, yaw {row['yaw_deg']:5.2f} deg: "
                  f"success {row['success_rate']:6.1%} of {row['trials']}")
        for offset in offsets:
            caught = insertion.yaw_catch_deg(rows, offset)
            print(f"catch range at {offset:g} mm: " + ("no yaw given inserted every time" if caught is None
                                                       else f"every trial inserted up to {caught:g} deg"))
    else:
        rows = insertion.success_curve(offsets, args.trials, seed=args.seed)
        for row in rows:
            print(f"offset {row['offset_mm']:5.2f} mm: success {row['success_rate']:6.1%} of {row['trials']}")
    if args.json:
        from tsnvae_lite import files

        out = files.write_json(args.json, rows)
        png = out.with_suffix(".png")
        (insertion.plot_yaw_curve if yaws else insertion.plot_curve)(rows, png)
        print(f"wrote {out} and {png}")
    return 0


def _view(args: argparse.Namespace) -> int:
    from tsnvae_lite.sim import Cell

    _check_outputs([(args.html, "html")], [args.data] if args.data else [])
    if args.data is None:
        from tsnvae_lite.viz import CellView

        cell = Cell()
        view = CellView(cell.model, cell.data)
        what = "the cell at the insertion position"
    else:
        from tsnvae_lite import data
        from tsnvae_lite.viz import replay

        try:
            dataset = data.load(args.data)
            view = replay.episode(dataset, args.episode)
        except (data.DatasetError, IndexError) as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
        what = f"episode {args.episode} of {args.data} ({dataset.steps} steps; press play under Animations)"
    path = view.save(args.html)
    print(f"wrote {path}: {what}. Open it in any browser; it needs no server.")
    return 0


def _train_cfil(args: argparse.Namespace) -> int:
    from tsnvae_lite import compute, data
    from tsnvae_lite.baselines import cfil

    out = args.out or f"runs/{args.variant}"
    _check_outputs(_run_outputs(out), [args.data, args.val])
    compute.use_cpu(args.threads)
    with _training_into(out):
        result = cfil.train(args.variant, data.load(args.data), out, seconds=args.minutes * 60 or 3600.0,
                            seed=args.seed, progress=not args.quiet,
                            validation=data.load(args.val) if args.val else None)
    print(f"trained {args.variant} in {result['train_seconds']:.0f} s; checkpoint {Path(out) / cfil.CHECKPOINT}")
    if "goal_rmse_mm" in result:
        print(f"validation: goal error RMS X {result['goal_rmse_mm'][0]:.2f}, Y {result['goal_rmse_mm'][1]:.2f} mm; "
              f"wrote {Path(out) / cfil.METRICS}")
    return 0


def _train(args: argparse.Namespace) -> int:
    if args.variant.startswith("cfil"):
        return _train_cfil(args)
    from tsnvae_lite import data, models, train

    model_config = models.variant(args.variant)
    chosen = {} if args.tactile_weight_decay is None else {"tactile_weight_decay": args.tactile_weight_decay}
    train_config = train.TrainConfig(batch_size=args.batch, steps=args.steps, time_budget_s=args.minutes * 60,
                                     tactile_phase_steps=args.tactile_phase_steps, seed=args.seed, threads=args.threads,
                                     device=args.device, **{**methods.get(args.variant).training, **chosen})
    out = args.out or f"runs/{args.variant}"
    _check_outputs(_run_outputs(out), [args.data, args.val])
    with _training_into(out):
        dataset = data.load(args.data)
        validation = data.load(args.val) if args.val else None
        result = train.train(model_config, train_config, dataset, out, validation, progress=not args.quiet)
    print(f"trained {args.variant}: {result['steps']} steps in {result['train_seconds']:.0f} s on {result['device']}; "
          f"checkpoint {Path(out) / train.CHECKPOINT}")
    if validation is not None:
        r = ", ".join(f"{v:.4f}" for v in result["r"])
        slope = ", ".join(f"{v:.4f}" for v in result["slope"])
        xg = "n/a (no tactile branch)" if result["xg_error_mm"] is None else f"{result['xg_error_mm']:.3f} mm"
        print(f"validation ({result['episodes']} episodes): r = [{r}], slope = [{slope}], insertion error {xg}; "
              f"wrote {Path(out) / train.METRICS}")
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    from tsnvae_lite import insertion_trials
    from tsnvae_lite.control import ControlConfig

    if args.json:
        from tsnvae_lite import checkpoints

        _check_outputs([(args.json, "json")], [str(checkpoints.locate(args.checkpoint)), args.goal_data])
    estimator = methods.load(args.method, args.checkpoint, args.goal_data or None)
    config = insertion_trials.TrialConfig(trials=args.trials, seed=args.seed, start_range=args.start_range / 1000,
                                          control=ControlConfig(alpha=args.alpha))
    report = insertion_trials.run_trials(estimator, config, progress=not args.quiet)
    report["method"], report["checkpoint"] = args.method, str(args.checkpoint)
    s = report["summary"]
    yaw = (f", yaw error {s['yaw_error_deg_mean']:.3f} ± {s['yaw_error_deg_std']:.3f} deg"
           if "yaw_error_deg_mean" in s else "")
    print(f"{args.method}: {s['successes']}/{s['trials']} inserted, positioning error "
          f"{s['error_mm_mean']:.3f} ± {s['error_mm_std']:.3f} mm{yaw}")
    if args.json:
        print(f"wrote {insertion_trials.write(report, args.json)}")
    return 0


def _pipeline(args: argparse.Namespace) -> int:
    """`reproduce` and `study`: a pipeline into --out that resumes, with --fast for CI; prints its tables."""
    from tsnvae_lite import files
    from tsnvae_lite.experiments import pose, reproduce, study

    module, config = {"reproduce": (reproduce, reproduce.ReproduceConfig),
                      "study": (study, study.StudyConfig)}[args.command]
    if getattr(args, "pose", False):
        module = pose
    sizes = {"config": config.fast()} if args.fast else {}
    _check_outputs([(args.out, "run")])
    # A second pipeline into OUT waits its turn, then resumes or reuses what the first made: both want its results.
    with files.one_at_a_time(args.out):
        text = module.run(Path(args.out), threads=args.threads, progress=not args.quiet, **sizes)
    print(text)
    return 0


def _reference(args: argparse.Namespace) -> int:
    from tsnvae_lite.experiments import reproduce

    path = reproduce.publish(Path(args.results), paths.REFERENCE_RESULTS / "table1.md", paths.ROOT / "README.md")
    print(f"wrote {path} and the README's copy of the table; commit both.")
    if (Path(args.results) / "pose" / "pose.json").is_file():
        from tsnvae_lite.experiments import pose

        print(f"wrote {pose.publish(Path(args.results), paths.REFERENCE_RESULTS / 'pose_table.md')}; commit it too.")
    return 0


def parser() -> argparse.ArgumentParser:
    top = _Parser(prog="python -m tsnvae_lite", description=__doc__.splitlines()[0])
    commands = top.add_subparsers(dest="command", required=True, metavar="command")

    p = commands.add_parser("doctor", help="check versions, headless rendering and torch; exit 1 with the fix")
    p.set_defaults(run=_doctor)

    p = commands.add_parser("notebooks", help="generate the student notebooks from solutions/, or check they are fresh")
    p.add_argument("action", choices=("build", "check"), help="build: write notebooks/; check: exit 1 if stale")
    p.add_argument("--solutions", default=str(paths.SOLUTIONS), help="folder of complete notebooks")
    p.add_argument("--notebooks", default=str(paths.NOTEBOOKS), help="folder of student notebooks")
    p.set_defaults(run=_notebooks)

    p = commands.add_parser("lab", help="start JupyterLab on 127.0.0.1 with a token, at notebooks/00_start_here.ipynb")
    p.add_argument("--port", type=number(int, 1024, 65535), default=8888,
                   help="first port to try (Jupyter moves up if it is taken)")
    p.add_argument("--no-browser", action="store_true", help="only print the URL, even with a desktop")
    p.add_argument("--lecturer", action="store_true",
                   help="with nbgrader's instructor tools (create assignment, formgrader); students get Validate only")
    p.set_defaults(run=_lab)

    p = commands.add_parser("hub", help="for lecturers, as root: JupyterHub for a class on this machine (make hub)",
                            description="Installs the pinned proxy if missing, lays out .hub/state (the handout, "
                                        "the prepared runs shared read-only) and runs hub/jupyterhub_config.py "
                                        "until Ctrl-C.")
    p.add_argument("--port", type=number(int, 1024, 65533), default=8000,
                   help="the hub's port on 127.0.0.1 (its proxy's API and its own take the two above)")
    p.set_defaults(run=_hub)

    p = commands.add_parser("course", help="for lecturers: an nbgrader course folder with the lessons as its source",
                            description="Writes OUT/nbgrader_config.py and OUT/source/<lesson>/<lesson>.ipynb: the "
                                        "solutions with nbgrader's cell metadata, points from the catalogue.")
    p.add_argument("--out", default="course", help="the course folder (nbgrader's root)")
    p.set_defaults(run=_course)

    p = commands.add_parser("grade", help="for lecturers: score submitted notebooks without nbgrader (CSV, feedback)",
                            description="Each exercise of each submitted notebook runs alone in a subprocess with a "
                                        "time limit, on the student's cases and held-out ones. Writes --csv and "
                                        "feedback/<student>.md beside it.")
    p.add_argument("submissions", help="a folder of notebooks (student = file name) or of folders (student = folder)")
    p.add_argument("--csv", default="grades.csv", help="the table to write: one row a notebook")
    p.add_argument("--timeout", type=number(float, 1, 3600, "s"), default=None,
                   help="s for one exercise's run (default: grading.TIMEOUT_S in tsnvae_lite/teaching/grading.py)")
    p.add_argument("--quiet", action="store_true", help="no line a notebook")
    p.set_defaults(run=_grade)

    p = commands.add_parser("lessons", help="for lecturers: train, once, every run the lessons reuse (before a class)",
                            description="Trains each lesson's world models and lessons 06's and 07's CFIL baselines "
                                        "into runs/lessons/, where the notebooks pick them up; run again, it resumes.")
    p.add_argument("action", choices=("prepare", "key"),
                   help="prepare: train what is not there yet; key: that, then lessons 06's and 07's trials, and write "
                        "the answer key of this mode (TSNVAE_LITE_TEST=1: test mode) into the library and LECTURERS.md")
    p.add_argument("--lesson", action="append", default=[], metavar="STEM",
                   help="key: measure only this lesson (repeatable), keeping the key's other figures")
    p.add_argument("--another-machine", action="store_true",
                   help="key: keep this machine's figures beside the key (another CPU rounds otherwise), "
                        "not in its place")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(run=_lessons)

    p = commands.add_parser("release", help="for lecturers: the students' handout, without solutions or tests")
    p.add_argument("--out", required=True, help="a new folder")
    p.set_defaults(run=_release)

    p = commands.add_parser("bench", help="run the benchmarks in bench/ and print 'name: value unit' lines")
    p.add_argument("--only", default="", help="run only benchmarks whose file name contains this")
    p.set_defaults(run=_bench)

    p = commands.add_parser("collect", help="run the paper's data protocol in the simulated cell and write a .npz",
                            description="Grasp with a random pose, observe I_0 and I_z at the insertion position, then "
                                        "random-walk (uniform +-0.01 m/s at 2 Hz). Writes camera, tactile and action "
                                        "arrays plus eval_* ground truth and metadata, atomically.")
    cell = "tsnvae_lite.sim.config", "CellConfig"
    declared = settings.declared(*cell)
    _declared(p, *cell, "episodes", "--episodes", type=number(int, 1, 100_000))
    _declared(p, *cell, "steps", "--steps", type=number(int, 1, 1000))
    _declared(p, *cell, "seed", "--seed", type=limits.seed())
    _declared(p, *cell, "camera_resolution", "--resolution", choices=(64, 128, 224))
    longest = declared["workspace_half_width"].default / declared["action_range"].default  # walks that stay inside
    _declared(p, *cell, "collect_period", "--period", type=number(float, 0, longest, "s", above_low=True))
    p.add_argument("--full-pose", action="store_true", help="beyond the paper: the grasp turned in ±θ_g about the "
                   "plug's axis and yaw-rate actions beside X and Y (CellConfig.full_pose)")
    p.add_argument("--out", default="data/train.npz", help="the .npz file to write")
    p.add_argument("--force", action="store_true", help="replace --out if a data file is there")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=_collect)

    p = commands.add_parser("view", help="write the cell's 3D view (meshcat) as a self-contained HTML file",
                            description="Without --data: the cell at the insertion position. With --data: a replay "
                                        "of one recorded episode as a meshcat animation.")
    p.add_argument("--html", required=True, help="the HTML file to write")
    p.add_argument("--data", default=None, help="a data file from `collect`, to replay one of its episodes")
    p.add_argument("--episode", type=number(int, 0, 100_000), default=0,
                   help="which episode of --data to replay (from 0)")
    p.set_defaults(run=_view)

    p = commands.add_parser("insertion-curve",
                            help="success rate of the physical insertion against positioning (and yaw) error",
                            description="For each offset, insert --trials times with the plug's axis that far from "
                                        "the socket's axis in a random direction (with --yaw-offsets, also turned "
                                        "that far about its axis, either way); contact physics decides success.")
    p.add_argument("--offsets", default="0,0.25,0.5,0.75,1,1.25,1.5,2,3", help="comma-separated offsets, mm")
    p.add_argument("--yaw-offsets", default="", help="comma-separated yaw errors, deg (e.g. 0,2,4,6,8,10,12): the plug "
                   "also turned about its axis, each yaw at each offset; empty: the paper's 2-D insertion")
    p.add_argument("--trials", type=number(int, 1, 10_000), default=20, help="insertions per offset (and yaw)")
    p.add_argument("--seed", type=limits.seed(), default=0, help="seeds the directions (and the yaws' signs)")
    p.add_argument("--json", default="", help="write the rows here as JSON, and the plot beside it (.png)")
    p.set_defaults(run=_insertion_curve)

    p = commands.add_parser("train",
                            help="train a world model (one of the paper's six) or a CFIL baseline, and measure it",
                            description="Adam on mini-batches of full sequences, seeded; an atomic checkpoint "
                                        "every 200 steps in --out, and running the same command again resumes from it. "
                                        "With --val, ends by writing OUT/metrics.json (r, slope, xg_error_mm, ...). "
                                        "The CFIL baselines (cfil, cfil-template, cfil-tactilecnn) train their CNNs "
                                        "for a fixed number of steps, --minutes only caps them.")
    p.add_argument("--variant", default="ts-nvae", choices=methods.TRAINABLE,
                   help="Table I row, or ts-nvae-pose (beyond the paper: data of `collect --full-pose`)")
    p.add_argument("--data", default="data/train.npz", help="training episodes (python -m tsnvae_lite collect)")
    p.add_argument("--val", default="", help="validation episodes for metrics.json (paper: 70, another seed)")
    p.add_argument("--out", default="", help="run folder for checkpoint.pt and metrics.json (default runs/VARIANT)")
    training = "tsnvae_lite.train", "TrainConfig"
    _declared(p, *training, "steps", "--steps", type=number(int, 1, 10_000_000))
    _declared(p, *training, "time_budget_s", "--minutes", scale=60.0, default=TRAIN_MINUTES,
              type=number(float, 0, 10_080, "min"),
              help="min of the joint steps' wall time, summed over resumed runs (0: no limit); "
                   "the tactile phase follows")
    _declared(p, *training, "tactile_phase_steps", "--tactile-phase-steps", type=number(int, 0, 1_000_000))
    decay = settings.declared(*training)["tactile_weight_decay"]
    own = "".join(f"; {m.name}: {m.training['tactile_weight_decay']:g}" for m in methods.METHODS + methods.BEYOND_PAPER
                  if "tactile_weight_decay" in m.training)
    _declared(p, *training, "tactile_weight_decay", "--tactile-weight-decay", type=number(float, 0, 100), default=None,
              help=f"{decay.comment} (default: the variant's, {decay.default:g}{own})")
    _declared(p, *training, "batch_size", "--batch", type=number(int, 1, 1024))
    _declared(p, *training, "seed", "--seed", type=limits.seed())
    _declared(p, *training, "threads", "--threads", type=number(int, 0, limits.cores()))
    _declared(p, *training, "device", "--device")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=_train)

    p = commands.add_parser("evaluate", help="insertion trials of a trained method, judged by physics (Experiment 2)",
                            description="Each trial: a fresh random grasp (±3 mm) and start, "
                                        "P-control u = α(x_g - x_t) at 20 Hz from images only, then a straight "
                                        "descent; contact physics decides. Writes every trial and a summary "
                                        "(trials, successes, error_mm_mean, error_mm_std).")
    p.add_argument("--method", required=True, choices=methods.TRAINABLE,
                   help="Table I row, or ts-nvae-pose (trials in the full-pose cell)")
    p.add_argument("--checkpoint", required=True, help="the run folder (or checkpoint file) of that method")
    trials = "tsnvae_lite.insertion_trials", "TrialConfig"
    _declared(p, *trials, "trials", "--trials", type=number(int, 1, 10_000))
    _declared(p, *trials, "seed", "--seed", type=limits.seed())
    control = "tsnvae_lite.control", "ControlConfig"
    fastest = 1 / settings.declared(*control)["period"].default  # α Δt above 1 overshoots the goal every step
    _declared(p, *control, "alpha", "--alpha", type=number(float, 0, fastest, "1/s", above_low=True))
    _declared(p, *trials, "start_range", "--start-range", scale=1e-3,
              type=number(float, 0, limits.START_RANGE * 1000, "mm"),
              help="mm: starts uniform in ± this of the insertion position in X and Y")
    p.add_argument("--goal-data", default="data/train.npz",
                   help="for nvae and nvae-trainabc (no tactile branch): the goal image is this file's first frame")
    p.add_argument("--json", default="", help="write the trials and the summary here")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=_evaluate)

    pipelines = {
        "reproduce": ("the paper's Table I from nothing: collect, train nine methods, evaluate",
                      "Collects the data, trains the six world models and the three CFIL baselines, runs the insertion "
                      "trials and writes OUT/table1.md, OUT/table1.json and the figures.",
                      "folder for the data, runs, trials, table and figures",
                      "a short run of the whole pipeline (minutes), for CI"),
        "study": ("beyond the paper: error against training episodes, over seeds and data seeds, and against the grasp",
                  "On a finished `reproduce` folder: trains ts-nvae on 5, 10 and 20 episodes, the 40-trial methods "
                  "with seeds 1 and 2, and ts-nvae on the new episodes of data seeds 1 and 2, runs their trials and "
                  "writes OUT/study/study.md and its JSON and figure.",
                  "the reproduce folder (its data and Table I runs are reused)",
                  "tiny sizes, for CI, on a `reproduce --fast` folder"),
    }
    for name, (summary, description, out_help, fast_help) in pipelines.items():
        p = commands.add_parser(name, help=summary,
                                description=description + " Every stage is kept in OUT; running it again resumes.")
        p.add_argument("--out", default="results", help=out_help)
        p.add_argument("--fast", action="store_true", help=fast_help)
        if name == "reproduce":
            p.add_argument("--pose", action="store_true",
                           help="beyond the paper: the full-pose table instead (ts-nvae-pose and the CFILs in x, y and "
                                "yaw), into OUT/pose")
        _declared(p, "tsnvae_lite.train", "TrainConfig", "threads", "--threads", type=number(int, 0, limits.cores()))
        p.add_argument("--quiet", action="store_true", help="no progress bars")
        p.set_defaults(run=_pipeline)
    p = commands.add_parser("reference", help="make a finished reproduce folder's Table I the kit's reference",
                            description="Writes docs/results/table1.md (the table, the command, the machine, the date) "
                                        "and the README's copy of the table.")
    p.add_argument("results", nargs="?", default="results", help="a finished `reproduce` folder")
    p.set_defaults(run=_reference)
    return top


def main(argv: list[str] | None = None) -> int:
    from tsnvae_lite.gl import RenderError

    args = parser().parse_args(argv)
    try:
        return args.run(args)
    except RenderError as err:  # no GL backend: say what to install, not a traceback
        print(f"error: {err}", file=sys.stderr)
        return 2
    except (ValueError, FileNotFoundError) as err:  # bad input: one line that names it and the fix
        print(f"error: {err}", file=sys.stderr)
        return 2
    except OSError as err:  # the system refused a path that no check had named: still one line, with the errno
        from tsnvae_lite import files

        print(f"error: {files.describe(err, err.filename or 'a file', 'refused', 'check that path and its disk')}.",
              file=sys.stderr)
        return 2
    except KeyboardInterrupt as err:  # training says where it saved; every other output is written whole or not at all
        print(f"\ninterrupted: {err or 'nothing half-written was kept; run the same command again'}", file=sys.stderr)
        return INTERRUPTED
