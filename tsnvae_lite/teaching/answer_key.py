"""The lessons' answer key: the figures each lesson's training and trials give, with their tolerances.

The lessons train on fixed step budgets (``lessons.BUDGETS``) with fixed seeds and threads, and lessons
01 and 02 measure seeded physics and a deterministic sensor, so their figures are the same on every run
of the same kit. ``python -m tsnvae_lite lessons key`` measures them
(in the mode the environment sets) into answer_key.json; a lesson prints its own figures beside the key's
with :func:`show`, which in test mode raises when one is outside its tolerance, so CI notices a change.
"""

from __future__ import annotations

from pathlib import Path

from tsnvae_lite import files, runmode

KEY = Path(__file__).with_name("answer_key.json")
# figure -> (absolute, relative) tolerance: another CPU or BLAS rounds sums otherwise, and training grows that
TOLERANCES = {
    "r": (0.01, 0.0),  # Pearson r of the latent against the true position, per axis
    "slope": (0.02, 0.05),  # latent units per metre, per axis (nvae's has no scale of its own)
    "xg_error_mm": (0.1, 0.05),  # mean insertion-position error on the validation episodes, mm
    "successes": (2, 0.0),  # inserted trials
    "error_mm_mean": (0.15, 0.05),  # mean positioning error of the trials, mm
    "yaw_error_deg_mean": (0.3, 0.05),  # mean yaw error of the full-pose trials, deg
    "xg_yaw_error_deg": (0.3, 0.05),  # the insertion yaw's mean error on the validation episodes, deg (full pose)
    "success_rate": (0.1, 0.0),  # inserted share of the physics trials at one offset (lesson 01)
    "corner_darkening": (0.005, 0.0),  # the no-contact tactile image's corners against its centre (lesson 02)
}


class AnswerKeyMismatch(AssertionError):
    """A lesson's figure is outside the answer key's tolerance (raised in test mode)."""


def world_model_figures(runs: dict[str, tuple]) -> dict[str, float]:
    """The key's figures of trained world models, ``{label: (model, Evaluation, metrics)}``: r and slope per
    axis (X, Y and, in full pose, yaw), and the insertion-position error where the model has a tactile branch."""
    figures = {}
    for label, (_, evaluation, metrics) in runs.items():
        for axis, name in enumerate(("X", "Y", "yaw")[:len(evaluation.r)]):
            figures[f"{label}: r {name}"] = float(evaluation.r[axis])
            figures[f"{label}: slope {name}"] = float(evaluation.slope[axis])
        if metrics.get("xg_error_mm") is not None:
            figures[f"{label}: xg_error_mm"] = float(metrics["xg_error_mm"])
        if len(metrics.get("xg_error_axes") or ()) == 3:
            figures[f"{label}: xg_yaw_error_deg"] = float(metrics["xg_error_axes"][2])
    return figures


def trial_figures(reports: dict[str, dict]) -> dict[str, float]:
    """The key's figures of insertion trials, ``{estimator: run_trials report}``."""
    return {f"{name}: {kind}": float(report["summary"][kind]) for name, report in reports.items()
            for kind in ("successes", "error_mm_mean", "yaw_error_deg_mean") if kind in report["summary"]}


def curve_figures(rows: list[dict]) -> dict[str, float]:
    """The key's figures of an insertion success curve (``insertion.success_curve``)."""
    return {f"offset {row['offset_mm']:g} mm: success_rate": float(row["success_rate"]) for row in rows}


def tolerance(figure: str, expected: float) -> float:
    absolute, relative = TOLERANCES[figure.rsplit(": ", 1)[1].split(" ")[0]]
    return max(absolute, relative * abs(expected))


def mode() -> str:
    return runmode.pick(full="full", test="test")


def load() -> dict:
    """The whole key: {mode: {"budgets": ..., "lessons": {lesson: {figure: value}}}}."""
    return files.read_json(KEY, "run `python -m tsnvae_lite lessons key` to measure it again") if KEY.exists() else {}


def compare(lesson: str, figures: dict[str, float],
            key: dict | None = None) -> list[tuple[str, float, float | None, float | None]]:
    """(figure, this run's value, the key's value, tolerance) for each figure; None where the key has none."""
    expected = (load() if key is None else key).get(mode(), {}).get("lessons", {}).get(lesson, {})
    return [(name, value, expected.get(name), None if name not in expected else tolerance(name, expected[name]))
            for name, value in figures.items()]


def other_machines(key: dict) -> list[dict]:
    """This mode's keys measured on other machines (``lessons key --another-machine``): [{"machine", "lessons"}]."""
    return key.get(f"{mode()} on other machines", [])


def _outside(rows: list[tuple[str, float, float | None, float | None]]) -> list[str]:
    """The figures of :func:`compare`'s rows that the key lacks or that lie outside its tolerance."""
    return [name for name, value, expected, tol in rows if expected is None or abs(value - expected) > tol]


def show(lesson: str, figures: dict[str, float], key: dict | None = None) -> list[str]:
    """Print this run's figures beside the key's; returns those outside the tolerance (test mode: raises).

    Training rounds otherwise on another CPU, so a run whose figures all lie within a key measured on another
    machine (the machine's arithmetic, not a change of the kit) passes too, and says which."""
    key = load() if key is None else key
    rows = compare(lesson, figures, key)
    width = max(len(name) for name, *_ in rows)
    print(f"{'':{width}s} {'this run':>10s} {'answer key':>11s}  ({mode()} mode)")
    off = _outside(rows)
    for name, value, expected, tol in rows:
        if expected is None:
            print(f"{name:{width}s} {value:10.4f} {'none':>11s}")
            continue
        print(f"{name:{width}s} {value:10.4f} {expected:11.4f}  ± {tol:g}{'  <- outside' if name in off else ''}")
    matched = next((other["machine"] for other in other_machines(key)
                    if off and not _outside(compare(lesson, figures, {mode(): other}))), None)
    if matched:
        print(f"every figure is within the key measured on {matched}: this machine's arithmetic is that one's")
        return []
    if off and runmode.is_test_mode():
        raise AnswerKeyMismatch(f"{lesson}: {', '.join(off)} differ from the answer key ({KEY.name}) by more than its "
                                f"tolerance; if the kit changed on purpose, run `TSNVAE_LITE_TEST=1 python -m "
                                f"tsnvae_lite lessons key` to measure the key again.")
    if off:
        print(f"{len(off)} figure(s) outside the key's tolerance: expected where a machine's arithmetic differs from "
              f"the one that measured the key (another CPU or torch build), or where the library was changed.")
    return off


def record(lesson_figures: dict[str, dict[str, float]], budgets: dict[str, dict], machine: str, keep: bool = False,
           another_machine: bool = False) -> dict:
    """Write this mode's figures into the key, keeping the other mode's (and, with ``keep``, this mode's other
    lessons); returns the whole key. With ``another_machine`` they are kept beside this mode's key, as the
    figures of this machine's arithmetic, which :func:`show` accepts too; the key itself stays."""
    key = load()
    if another_machine:
        if key.get(mode(), {}).get("budgets") != budgets:
            raise ValueError(f"the {mode()} key was measured on other budgets: measure it again first "
                             f"(`python -m tsnvae_lite lessons key`), then on the other machines.")
        others = [other for other in other_machines(key) if other["machine"] != machine]
        key[f"{mode()} on other machines"] = others + [{"machine": machine, "lessons": lesson_figures}]
        files.write_json(KEY, key)
        return key
    if keep:
        lesson_figures = {**key.get(mode(), {}).get("lessons", {}), **lesson_figures}
    key[mode()] = {"machine": machine, "budgets": budgets, "lessons": lesson_figures}
    files.write_json(KEY, key)
    return key


def table(key: dict) -> str:
    """The lecturers' guide's answer key: each figure in each mode, with its tolerance."""
    modes = [m for m in ("full", "test") if m in key]
    rows = ["| lesson | figure | " + " | ".join(f"{m} mode" for m in modes) + " | tolerance |",
            "|---|---|" + "---|" * len(modes) + "---|"]
    lessons = dict.fromkeys(lesson for m in modes for lesson in key[m]["lessons"])
    for lesson in lessons:
        names = dict.fromkeys(name for m in modes for name in key[m]["lessons"].get(lesson, {}))
        for name in names:
            values = [key[m]["lessons"].get(lesson, {}).get(name) for m in modes]
            absolute, relative = TOLERANCES[name.rsplit(": ", 1)[1].split(" ")[0]]
            tol = f"± {absolute:g}" + (f" or {relative:.0%}" if relative else "")
            rows.append(f"| `{lesson}` | {name} | " + " | ".join("–" if v is None else f"{v:.4g}" for v in values)
                        + f" | {tol} |")
    return "\n".join(rows)
