"""Training a world model (the paper's "Training"): Adam on mini-batches of 8 full sequences, seeded.

:func:`train` is the loop. Every random draw of step k (which sequences, and every
reparameterisation noise) comes from generators seeded with (seed, k) alone, so a run resumed from
its last checkpoint replays exactly what one uninterrupted run would have done. The trained model is
a running average of the weights (:class:`WeightAverage`), and training ends with a short phase for
the tactile branch alone, on the camera the joint steps trained (:func:`tactile_phase`). Training
reads the camera images, the tactile images and the actions of a data file, never its ``eval_``
ground truth, which :mod:`tsnvae_lite.latent_metrics` scores afterwards on the validation file.
"""

from __future__ import annotations

import copy
import math
import os
import signal
import threading
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from tsnvae_lite import checkpoints, files, latent_metrics, limits, models, settings
from tsnvae_lite.checkpoints import CHECKPOINT
from tsnvae_lite.compute import CoreWatch, check_device, pick_device, use_cpu
from tsnvae_lite.models import DataShapeError, ModelConfig, WorldModel
from tsnvae_lite.models.tactile import TactileBranch

METRICS = checkpoints.METRICS
FORMAT = "tsnvae-lite/checkpoint"
FORMAT_VERSION = 6  # 2: keypoint camera encoder, pooled tactile encoder; 3: the latent origin parameter;
#                    4: the weight average; 5: the closing tactile phase (tactile_phase); 6: the camera head's width,
#                    the keypoint padding
LOG_EVERY = 10  # steps between rows of the loss history kept in the checkpoint (see history_columns)
RESUME_KEPT = ("seed", "batch_size", "learning_rate", "average_decay")  # a resumed run must keep these


@dataclass(frozen=True)
class TrainConfig:
    """How to train; the defaults are the paper's ("Training") where it says."""

    batch_size: int = 8  # sequences a mini-batch (paper: eight full sequences)
    learning_rate: float = 1e-3  # kit: Adam's step size (paper: 3e-4, 200 k steps; docs/experiments.md#learning-rate)
    steps: int = 200_000  # optimiser steps in all (paper: 200 k, about 50 k epochs); the time budget may stop it first
    time_budget_s: float = 0.0  # s of the joint steps' wall time, summed over resumed runs; 0 = no limit
    tactile_phase_steps: int = 3500  # kit: steps of the closing phase that trains the tactile branch on the frozen
    #                                  camera; 0 = none
    tactile_weight_decay: float = 1.0  # kit: the tactile phase's weight decay (docs/experiments.md#warp-with-decay):
    #                                    decoupled, per unit step size; 0 = none
    seed: int = 0  # seeds the initial weights and, with the step number, every draw of every step
    checkpoint_every: int = 200  # steps between checkpoints (and one at the end)
    average_decay: float = 0.995  # kit: most weight a step keeps in the trained model's running average; 0 = none
    threads: int = 0  # CPU threads for torch; 0 = the cores other processes leave idle, 1 or 2, followed as the
    #                   run goes
    device: str = "auto"  # auto (CUDA when available, else the CPU), cpu or cuda

    def __post_init__(self) -> None:
        limits.check_seed(self.seed)
        if self.threads < 0:
            raise ValueError(f"threads={self.threads!r}: 0 (automatic) or a positive count.")
        for name in ("batch_size", "steps", "checkpoint_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name}={getattr(self, name)!r}: it must be at least 1.")
        if self.tactile_phase_steps < 0:
            raise ValueError(f"tactile_phase_steps={self.tactile_phase_steps!r}: "
                             f"0 (no tactile phase) or a positive count.")
        if not (math.isfinite(self.tactile_weight_decay) and self.tactile_weight_decay >= 0):
            raise ValueError(f"tactile_weight_decay={self.tactile_weight_decay!r}: 0 (none) or a positive decay.")
        if not 0 <= self.average_decay < 1:
            raise ValueError(f"average_decay={self.average_decay!r}: from 0 (no average) up to, not including, 1.")
        if not (math.isfinite(self.learning_rate) and self.learning_rate > 0) or not self.time_budget_s >= 0:
            raise ValueError(f"learning_rate={self.learning_rate!r} must be positive and "
                             f"time_budget_s={self.time_budget_s!r} zero (no limit) or positive.")
        check_device(self.device)


class TrainingError(ValueError):
    """Training cannot go on (a loss that is not a number); the message says where and what to check."""


class TrainingInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped training after a step; the message says where it was saved."""


@dataclass(frozen=True)
class History:
    """What a run recorded as it trained, a row every LOG_EVERY steps: its loss terms (nats a sequence), the
    latent's r per axis on the validation episodes, and the tactile phase's terms. Live during
    :func:`train` (its ``report``), or read back from a checkpoint (:func:`read_history`)."""

    variant: str
    steps: int  # joint steps the training runs in all
    tactile_phase_steps: int  # of the closing tactile phase; 0 for none
    columns: list[str]  # of each row of ``loss``: history_columns
    loss: list[list[float]]
    r: list[list[float]] | None  # rows [step, r per axis]; None: not recorded (a run trained without them)
    tactile_columns: list[str]  # of each row of ``tactile``: tactile_columns
    tactile: list[list[float]]


# report(history, final): every LOG_EVERY steps, and once more (final) at the end
Report = Callable[[History, bool], None]


def train(model_config: ModelConfig, train_config: TrainConfig, dataset, out: str | os.PathLike,
          validation=None, progress: bool = True, max_steps_this_run: int | None = None,
          r_every: int = 0, report: Report | None = None) -> dict:
    """Train (or resume) a model on ``dataset`` into folder ``out``; returns what metrics.json holds.

    ``dataset`` and ``validation`` are :class:`tsnvae_lite.data.Dataset` objects (or anything with
    ``camera``, ``tactile``, ``action`` arrays; validation also needs the ``eval_`` arrays). If
    ``out`` holds a checkpoint of the same settings, training continues from it. ``max_steps_this_run``
    stops this call early (as an interruption would), for tests and notebooks. Ctrl-C (or a notebook's
    interrupt) finishes the step in progress, saves it and raises :class:`TrainingInterrupted`.

    ``r_every``: every so many steps (and at the last), r per axis of the weight average on all of
    ``validation`` joins the run's :class:`History`, measured on a copy of the model, so the training's
    numbers stay as they are without it. ``report`` is shown the history as it grows (a live plot).
    """
    from tqdm.auto import tqdm

    if r_every < 0 or (r_every and validation is None):
        raise ValueError(f"r_every={r_every!r}: 0 (no r rows), or a positive count of steps with validation data.")
    if validation is not None:
        check_validation_arrays(dataset.camera, validation.camera)
        model_config.check_dimensions(np.shape(validation.eval_position)[-1])  # the same protocol as the model's
    run = _Run.start(model_config, train_config, dataset, Path(out), keep_r=r_every > 0)
    model, optimizer, average = run.model, run.optimizer, run.average
    latent_r = _LatentR(model, validation) if r_every and run.r_history is not None else None
    camera = torch.as_tensor(dataset.camera).to(run.device)
    action = np.asarray(dataset.action)
    budget = train_config.time_budget_s or float("inf")
    stop_at = (train_config.steps if max_steps_this_run is None
               else min(train_config.steps, run.step + max_steps_this_run))
    bar = tqdm(total=train_config.steps, initial=run.step, desc=f"train {run.config.variant}", unit="step",
               disable=not progress, dynamic_ncols=True)
    model.train()
    # With threads = 0 the count follows the other processes' load as the run goes, not only at its start.
    watch = CoreWatch(run.step) if run.device.type == "cpu" and not train_config.threads else None
    with _Interruption() as interruption:
        while run.step < stop_at and run.train_seconds < budget and not interruption.asked:
            started = time.perf_counter()
            index = batch_indices(train_config.seed, run.step, len(action), train_config.batch_size)
            batch = model.batch(camera[torch.as_tensor(index, device=run.device)], action[index],
                                None if run.tactile is None else run.tactile[index])
            loss, terms = training_step(model, optimizer, batch,
                                        step_generator(train_config.seed, run.step, run.device))
            if not torch.isfinite(loss):  # nothing saved after it: the checkpoint keeps the last good step
                raise TrainingError(f"step {run.step + 1}: the loss is {float(loss)}, not a number; training stopped "
                                    f"and {run.out / CHECKPOINT} keeps step {run.saved_at}. Check the data file's "
                                    f"values, or lower the learning rate.")
            average.update(model)
            run.step += 1
            run.train_seconds += time.perf_counter() - started
            if latent_r is not None and (run.step % r_every == 0 or run.step == train_config.steps):
                run.r_history.append([run.step] + latent_r(average))
            if run.step % LOG_EVERY == 0 or run.step == stop_at:
                values = {k: float(v.detach()) for k, v in terms.items()}
                if run.step % LOG_EVERY == 0:  # on fixed steps, so a resumed run logs what an uninterrupted one does
                    run.history.append([run.step, float(loss.detach())]
                                       + [values[k] for k in history_columns(run.config)[2:]])
                    if report is not None:
                        report(run.recorded(), False)
                bar.set_postfix({k: f"{v:.3g}" for k, v in values.items()}, refresh=False)
            bar.update(1)
            if watch is not None:
                watch.tick(run.step)
            if run.step - run.saved_at >= train_config.checkpoint_every:
                run.save(keep_phase=False)  # a phase trained on an earlier camera is stale now
    bar.close()
    if watch is not None and run.step > watch.changes[0][0]:
        run.thread_changes = watch.changes
    elif (run.out / METRICS).is_file():  # nothing trained in this call: what the training recorded stands
        run.thread_changes = files.read_json(run.out / METRICS,
                                             "delete it, and train again with --val").get("cpu_threads")
    if interruption.asked:
        if run.step != run.saved_at:
            run.save(keep_phase=False)
        raise TrainingInterrupted(f"{run.out / CHECKPOINT} holds step {run.step} of {train_config.steps}; run the same "
                                  f"training again to resume from it.")
    result = run.finish(dataset, validation, joint_done=run.step >= train_config.steps or run.train_seconds >= budget,
                        progress=progress, report=report)
    if report is not None:
        report(run.recorded(), True)
    return result


def r_every_for(steps: int, rows: int = 12) -> int:
    """Steps between r rows for at most ``rows`` of them over ``steps`` (and the last), on the loss history's steps."""
    return LOG_EVERY * max(1, math.ceil(steps / rows / LOG_EVERY))


class _LatentR:
    """r per axis of the weight average on the validation episodes, measured on a copy of the model: the
    training's model, its train/eval mode and every generator stay as they are (the encoder draws nothing)."""

    def __init__(self, model: WorldModel, validation):
        self.model, self.validation = copy.deepcopy(model).eval(), validation

    def __call__(self, average: "WeightAverage") -> list[float]:
        self.model.load_state_dict(average.weights)
        return latent_metrics.fit_axes(self.model.encode(self.validation.camera),
                                       np.asarray(self.validation.eval_position, dtype=np.float64))[0]


def training_step(model: WorldModel, optimizer: torch.optim.Optimizer, batch,
                  generator: torch.Generator | None) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """One optimiser step on ``batch``: its loss (nats a sequence) and terms, the gradient, the update."""
    loss, terms = model.loss(batch, generator)
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    optimizer.step()
    return loss, terms


class _Interruption:
    """Ctrl-C (SIGINT) during the joint steps only asks to stop: the step in progress finishes first,
    so the checkpoint that follows is a step's exact state. A second Ctrl-C stops at once."""

    asked = False

    def __enter__(self) -> "_Interruption":
        self._previous = None
        if threading.current_thread() is threading.main_thread():  # signals reach the main thread only
            self._previous = signal.signal(signal.SIGINT, self._ask) or signal.default_int_handler
        return self

    def _ask(self, signum, frame) -> None:
        if self.asked:
            raise KeyboardInterrupt
        self.asked = True

    def __exit__(self, *exc) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)


def camera_motion(model_config: ModelConfig, dataset) -> np.ndarray | None:
    """What ``camera_warp`` needs of the data's cell (``Cell.camera_motion``); None without it."""
    if not model_config.camera_warp:
        return None
    from tsnvae_lite.sim.cell import Cell  # builds the MuJoCo scene: only when asked for

    with Cell(dataset.cell_config()) as cell:
        return cell.camera_motion()


@dataclass
class _Run:
    """A run folder's state between steps: the model, its optimiser and average, and where it got to."""

    config: ModelConfig
    train_config: TrainConfig
    out: Path
    device: torch.device
    model: WorldModel
    optimizer: torch.optim.Optimizer
    tactile: np.ndarray | None
    average: WeightAverage | None = None
    step: int = 0
    train_seconds: float = 0.0
    history: list[list[float]] = field(default_factory=list)  # rows of history_columns
    r_history: list[list[float]] | None = None  # rows [step, r per axis]; None where the run keeps none
    phase: dict | None = None  # the closing tactile phase: at_step, steps, seconds, weights
    saved_at: int = 0  # the step of the last checkpoint
    # (step, torch threads) of the last call that trained, when the count follows the load
    thread_changes: list | None = None

    @classmethod
    def start(cls, model_config: ModelConfig, train_config: TrainConfig, dataset, out: Path,
              keep_r: bool = False) -> "_Run":
        """A fresh model, or the one the checkpoint in ``out`` holds if it has the same settings; ``keep_r``:
        a fresh run records r rows (a resumed one only if it did from its start)."""
        checkpoints.claim(out, model_config.variant)
        files.remove_stale_temps(out / CHECKPOINT)
        tactile = dataset.tactile if model_config.tactile else None
        model_config = _with_tactile_channels(model_config, dataset.tactile)
        check_training_arrays(model_config, dataset.camera, dataset.action, tactile)
        device = pick_device(train_config.device)
        if device.type == "cpu":
            use_cpu(train_config.threads)
        torch.manual_seed(train_config.seed)
        model = models.build(model_config).to(device)
        model.fit_normaliser(tactile, dataset.camera, camera_motion(model_config, dataset))
        optimizer = torch.optim.Adam(model.parameters(), lr=train_config.learning_rate)
        run = cls(model_config, train_config, out, device, model, optimizer, tactile)
        if (out / CHECKPOINT).exists():
            run._resume()
        if keep_r and run.step == 0:
            run.r_history = []
        if run.average is None:
            run.average = WeightAverage(model, train_config.average_decay)
        return run

    def _resume(self) -> None:
        state = read_checkpoint(self.out / CHECKPOINT, self.device)
        saved_model = ModelConfig.from_dict(state["model_config"], f"{self.out / CHECKPOINT}: model settings")
        if saved_model != self.config:  # a setting the checkpoint predates had its default then
            raise ValueError(f"{self.out / CHECKPOINT} was trained with other model settings "
                             f"({state['model_config']['variant']}); give another --out, "
                             f"or delete the folder to start again.")
        saved = settings.from_dict(TrainConfig, state["train_config"], f"{self.out / CHECKPOINT}: training settings")
        if [getattr(saved, k) for k in RESUME_KEPT] != [getattr(self.train_config, k) for k in RESUME_KEPT]:
            raise ValueError(f"{self.out / CHECKPOINT} was trained with seed {saved.seed}, batch {saved.batch_size}, "
                             f"learning rate {saved.learning_rate}, average decay {saved.average_decay}; "
                             f"resume with the same, or use another --out.")
        self.model.load_state_dict(state["model"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.step, self.train_seconds, self.history = state["step"], state["train_seconds"], state["history"]
        self.r_history = state.get("r_history")  # none in a run trained without r rows
        self.saved_at = self.step
        self.phase = state.get("tactile_phase")
        self.average = WeightAverage(self.model, self.train_config.average_decay, state["average_updates"],
                                     state["average"])

    def save(self, keep_phase: bool = True) -> None:
        save_checkpoint(self.out / CHECKPOINT, self.model, self.optimizer, self.average, self.train_config, self.step,
                        self.train_seconds, self.history, self.phase if keep_phase else None, self.r_history)
        self.saved_at = self.step
        if (self.out / METRICS).is_file():  # measured on the checkpoint this one replaces?
            measured = files.read_json(self.out / METRICS, "delete it, and train again with --val to measure the run")
            phase_steps = self.phase["steps"] if keep_phase and self.phase is not None else 0
            if [measured.get("steps"), measured.get("tactile_phase_steps")] != [self.step, phase_steps]:
                checkpoints.mark_stale(self.out, f"measured on an earlier checkpoint; the checkpoint is at step "
                                                 f"{self.step} now: train again with --val to measure it")

    def recorded(self, tactile: list[list[float]] | None = None) -> History:
        """The run's history so far; ``tactile``: the rows of a tactile phase in progress."""
        if tactile is None:
            tactile = [] if self.phase is None else self.phase.get("history", [])
        return _history(self.config, asdict(self.train_config), self.history, self.r_history, tactile)

    def finish(self, dataset, validation, joint_done: bool, progress: bool, report: Report | None = None) -> dict:
        """The last checkpoint, the tactile phase once the joint steps are done, and metrics.json."""
        wanted = (self.step, self.train_config.tactile_phase_steps, self.train_config.tactile_weight_decay)
        stale = self.phase is not None and (
            self.phase["at_step"], self.phase["steps"], self.phase.get("weight_decay", 0.0)) != wanted
        if stale:
            self.phase = None  # trained on an earlier camera, or for another length or decay: it is run again
        if self.step != self.saved_at or stale or not (self.out / CHECKPOINT).exists():
            self.save()  # also where an interrupted tactile phase restarts
        if (joint_done and self.phase is None and self.model.tactile_branch is not None
                and self.train_config.tactile_phase_steps):
            started, rows = time.perf_counter(), []

            def log(row: list[float]) -> None:
                rows.append(row)
                if report is not None:
                    report(self.recorded(rows), False)

            weights = tactile_phase(self.config, self.average.weights, dataset, self.train_config, self.device,
                                    progress, log=log)
            self.phase = {"at_step": self.step, "steps": self.train_config.tactile_phase_steps,
                          "weight_decay": self.train_config.tactile_weight_decay,
                          "seconds": time.perf_counter() - started, "weights": weights, "history": rows}
            self.save()
        phase_seconds = 0.0 if self.phase is None else self.phase["seconds"]
        result = {"variant": self.config.variant, "steps": self.step,
                  "tactile_phase_steps": 0 if self.phase is None else self.phase["steps"],
                  "train_seconds": round(self.train_seconds + phase_seconds, 3),
                  "tactile_phase_seconds": round(phase_seconds, 3), "device": str(self.device),
                  "history_columns": history_columns(self.config), "seed": self.train_config.seed}
        if self.thread_changes is not None:  # the sums split otherwise with another count: part of the result
            result["cpu_threads"] = [list(change) for change in self.thread_changes]
        if validation is not None:
            _load_trained(self.model, self.average.weights, self.phase)
            result.update(latent_metrics.evaluate(self.model.eval(), validation).summary())
            files.write_json(self.out / METRICS, result)
        return result


class WeightAverage:
    """A running (exponential) average of a model's weights, taken after every optimiser step.

    The trained model that :func:`load_model` returns, and so every evaluation and every controller,
    uses the average, not the last step's weights: the encoder and the decoder agree on where an image
    lies only up to an offset that Adam's noise keeps moving, and p(x_g|z) follows the decoder
    (docs/experiments.md#weight-average). Step k keeps ``min(decay, (1 + k) / (10 + k))`` of the
    average: early on it follows the weights closely, later it averages over roughly the last tenth
    of the steps, at most 1 / (1 - decay) of them.
    """

    def __init__(self, model: torch.nn.Module, decay: float, updates: int = 0,
                 weights: dict[str, torch.Tensor] | None = None):
        self.decay, self.updates = decay, updates
        self.weights = {k: v.detach().clone() for k, v in (weights or model.state_dict()).items()}

    @torch.no_grad()
    def update(self, model: torch.nn.Module) -> None:
        self.updates += 1
        keep = min(self.decay, (1 + self.updates) / (10 + self.updates))
        for key, value in model.state_dict().items():
            if value.dtype.is_floating_point:
                self.weights[key].lerp_(value, 1.0 - keep)
            else:
                self.weights[key].copy_(value)


def tactile_phase(model_config: ModelConfig, trained: dict[str, torch.Tensor], dataset, train_config: TrainConfig,
                  device: torch.device, progress: bool = True,
                  report: Callable[[int, WorldModel], None] | None = None, report_every: int = 0,
                  log: Callable[[list[float]], None] | None = None) -> dict[str, torch.Tensor]:
    """The closing tactile phase: the branch's weights (its state dict), trained afresh on a frozen camera.

    After the joint steps, the tactile branch (q(z|I_z), p(I_z|z), p(x_g|z)) starts again from fresh
    weights and trains for ``tactile_phase_steps`` steps by its own terms of eq:Lz and
    eq:additional_kl, against ``trained`` (the weight average of the joint steps), whose camera stays
    as it is. The objective is the paper's; only the schedule is the kit's: in the joint steps the
    branch's targets, the camera's readings q(x_g|I_g) of the goal images, move until the last step
    and leave the branch behind (docs/experiments.md#tactile-phase). ``tactile_weight_decay`` shrinks the
    branch's weights a little every step, like a ridge read-out's penalty: from 30 grasps the branch fits
    its own goals far closer than it reads new ones (docs/experiments.md#tactile-decay).

    ``report(step, model)``, if given, is called every ``report_every`` steps with the model as it
    would be trained so far (the branch's running average), for `bench/bench_tactile_branch.py`. ``log(row)``,
    if given, is handed a row of :func:`tactile_columns` every LOG_EVERY steps.
    """
    from tqdm.auto import tqdm

    if report is not None and report_every < 1:
        raise ValueError(f"report_every={report_every!r}: give the steps between reports, at least 1.")
    seed = train_config.seed
    model = models.build(model_config).to(device)
    model.load_state_dict(trained)
    model.requires_grad_(False)  # the camera stays as the joint steps left it
    torch.manual_seed(_seed_value([seed, TACTILE_PHASE]))
    model.tactile_branch = branch = TactileBranch(model_config).to(device)
    model.fit_normaliser(dataset.tactile)
    goal = model.camera_tensor(np.asarray(dataset.camera)[:, 0])  # I_g: the first frame of each episode
    tactile = model.tactile_tensor(dataset.tactile)
    with torch.no_grad():
        q_goal = model.camera_posterior_of(goal)  # q(x_g|I_g), fixed targets now
    optimizer = torch.optim.Adam(branch.parameters(), lr=train_config.learning_rate, decoupled_weight_decay=True,
                                 weight_decay=train_config.tactile_weight_decay)
    average = WeightAverage(branch, train_config.average_decay)
    for step in tqdm(range(train_config.tactile_phase_steps), desc=f"tactile phase {model_config.variant}",
                     unit="step", disable=not progress, dynamic_ncols=True):
        index = torch.as_tensor(batch_indices(seed, step, len(goal), train_config.batch_size, TACTILE_PHASE),
                                device=device)
        terms = branch.terms(tactile[index], goal[index], (q_goal[0][index], q_goal[1][index]), model.camera_nll,
                             step_generator(seed, step, device, TACTILE_PHASE))
        loss = sum(terms.values())
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        average.update(branch)
        if log is not None and (step + 1) % LOG_EVERY == 0:
            log([step + 1, float(loss.detach())]
                + [float(terms[k].detach()) for k in tactile_columns(model_config)[2:]])
        if report is not None and (step + 1) % report_every == 0:
            live = {k: v.clone() for k, v in branch.state_dict().items()}
            branch.load_state_dict(average.weights)
            report(step + 1, model)
            branch.load_state_dict(live)
    return average.weights


def history_columns(config: ModelConfig) -> list[str]:
    """What each row of a checkpoint's loss history holds: step, loss, then the variant's terms (nats a sequence)."""
    terms = ["nll", "kl"]  # eq:nvae_elbo / eq:Lx: −log p(I_{t+1}|x_{t+1}) and the transition KL
    terms += ["walk_kl"] if config.walk_kl else []  # the k-step KLs of eq:transition_prior
    terms += ["warp_kl"] if config.warp_kl else []  # the warped walks' moves as steps of eq:transition_prior
    terms += ["n01_kl"] if config.standard_normal_kl else []  # NVAE's KL(q(x|I) ‖ N(0, 1))
    return ["step", "loss"] + terms + tactile_columns(config)[2:]


def tactile_columns(config: ModelConfig) -> list[str]:
    """What each row of the tactile phase's history holds: step, loss, then the branch's terms (nats an episode)."""
    terms = ["z_nll", "g_nll", "g_kl"] if config.tactile else []  # eq:Lz
    terms += ["add_kl"] if config.additional_kl else []  # eq:additional_kl
    return ["step", "loss"] + terms


JOINT, TACTILE_PHASE = 0, 1  # the two phases of training, whose draws come from separate streams


def batch_indices(seed: int, step: int, episodes: int, batch_size: int, phase: int = JOINT) -> np.ndarray:
    """The episodes of step ``step``: without repeats when there are enough, seeded by (seed, step, phase) alone."""
    rng = np.random.default_rng([seed, step] + ([phase] if phase else []))
    return rng.choice(episodes, size=batch_size, replace=batch_size > episodes)


def _seed_value(words: list[int]) -> int:
    return int(np.random.SeedSequence(words).generate_state(1, np.uint64)[0] >> np.uint64(1))


def step_generator(seed: int, step: int, device: torch.device, phase: int = JOINT) -> torch.Generator:
    """The reparameterisation noise of step ``step``, seeded by (seed, step, phase) alone."""
    return torch.Generator(device=device).manual_seed(_seed_value([seed, step, 1] + ([phase] if phase else [])))


# ---------------------------------------------------------------- checkpoints

def save_checkpoint(path: str | os.PathLike, model: WorldModel, optimizer: torch.optim.Optimizer,
                    average: WeightAverage, train_config: TrainConfig, step: int, train_seconds: float,
                    history: list[list[float]], phase: dict | None = None,
                    r_history: list[list[float]] | None = None) -> Path:
    """Write a checkpoint atomically (:func:`tsnvae_lite.checkpoints.write`).

    ``model`` holds the last joint step's weights (training resumes from them), ``average`` the weight
    average, which is the trained model, its tactile branch replaced by the closing tactile phase's
    (``phase``) where there is one. ``history`` and ``r_history`` are the rows of :class:`History`.
    """
    state = {"format": FORMAT, "format_version": FORMAT_VERSION, "model_config": model.config.to_dict(),
             "train_config": asdict(train_config), "step": step, "train_seconds": train_seconds,
             "model": model.state_dict(), "optimizer": optimizer.state_dict(), "history": history,
             "average": average.weights, "average_updates": average.updates}
    if phase is not None:
        state["tactile_phase"] = phase
    if r_history is not None:
        state["r_history"] = r_history
    return checkpoints.write(path, state)


def read_checkpoint(path: str | os.PathLike, device: torch.device | str = "cpu") -> dict:
    """A world model's checkpoint (a file or a run folder), loaded without pickle, its format checked."""
    path = checkpoints.locate(path)
    return checkpoints.read(path, FORMAT, FORMAT_VERSION, device=device,
                            fix=f"train one with `python -m tsnvae_lite train --out {path.parent}`")


def read_history(path: str | os.PathLike) -> History:
    """What the run in ``path`` (a run folder or its checkpoint) recorded as it trained (:class:`History`)."""
    state = read_checkpoint(path)
    config = ModelConfig.from_dict(state["model_config"], f"{checkpoints.locate(path)}: model settings")
    phase = state.get("tactile_phase") or {}
    return _history(config, state["train_config"], state["history"], state.get("r_history"), phase.get("history", []))


def _history(config: ModelConfig, train_config: dict, loss: list, r: list | None, tactile: list) -> History:
    return History(config.variant, train_config["steps"], train_config["tactile_phase_steps"] if config.tactile else 0,
                   history_columns(config), loss, r, tactile_columns(config), tactile)


def load_model(path: str | os.PathLike, device: str = "auto") -> WorldModel:
    """The trained model of a checkpoint (or a run folder holding one), in eval mode: its weight average."""
    dev = pick_device(device)
    state = read_checkpoint(path, dev)
    config = ModelConfig.from_dict(state["model_config"], f"{checkpoints.locate(path)}: model settings")
    model = models.build(config).to(dev)
    _load_trained(model, state["average"], state.get("tactile_phase"))
    return model.eval()


def _load_trained(model: WorldModel, average: dict[str, torch.Tensor], phase: dict | None) -> None:
    """The trained model's weights: the average, with the tactile phase's branch where there is one."""
    model.load_state_dict(average)
    if phase is not None:
        model.tactile_branch.load_state_dict(phase["weights"])


# ---------------------------------------------------------------- the data a model trains on

def check_validation_arrays(camera: np.ndarray, validation_camera: np.ndarray) -> None:
    """Raise :class:`DataShapeError` when the validation images are not of the training images' size."""
    if np.shape(validation_camera)[2:] != np.shape(camera)[2:]:
        raise DataShapeError(f"the validation data's camera images are {np.shape(validation_camera)[2:]}, the training "
                             f"data's {np.shape(camera)[2:]}; collect both with the same --resolution.")


def check_training_arrays(config: ModelConfig, camera: np.ndarray, action: np.ndarray,
                          tactile: np.ndarray | None) -> None:
    """Raise :class:`DataShapeError` naming the array and the fix when the data does not fit ``config``."""
    s, d = config.camera_size, config.latent_dim
    if action.ndim == 3 and action.shape[2] in (2, 3):
        config.check_dimensions(action.shape[2])  # data of the other protocol: say which
    if action.ndim != 3 or action.shape[2] != d:
        raise DataShapeError(f"'action' has shape {action.shape}; expected (episodes, steps, {d}) in m/s.")
    n, h = action.shape[:2]
    if h < 2:
        raise DataShapeError(f"'action' has {h} step(s) an episode; the transition model needs at least 2.")
    if camera.dtype != np.uint8 or camera.shape != (n, h + 1, s, s, 3):
        raise DataShapeError(f"'camera' has shape {camera.shape} and dtype {camera.dtype}; expected ({n}, {h + 1}, "
                             f"{s}, {s}, 3) uint8 for {n} episodes of {h} steps at {s} px "
                             f"(collect with --resolution {s}).")
    if not config.tactile:
        return
    if tactile is None:
        raise DataShapeError(f"variant {config.variant!r} needs tactile images, and the data has none; collect "
                             f"them with `python -m tsnvae_lite collect`, or train nvae / nvae-trainabc.")
    t = config.tactile_size
    expected = (n, t, t) if config.tactile_channels == 1 else (n, t, t, 3)
    dtype = np.float32 if config.tactile_channels == 1 else np.uint8
    if tactile.shape != expected or tactile.dtype != dtype:
        raise DataShapeError(f"'tactile' has shape {tactile.shape} and dtype {tactile.dtype}; expected {expected} "
                             f"{np.dtype(dtype)} (one tactile image an episode).")


def tactile_channels_of(tactile: np.ndarray | None) -> int:
    """1 for raw gel depth (N, S, S), 3 for RGB tactile images (N, S, S, 3)."""
    return 3 if tactile is not None and tactile.ndim == 4 else 1


def _with_tactile_channels(config: ModelConfig, tactile: np.ndarray | None) -> ModelConfig:
    """The config with tactile_channels set from the data: 1 for raw depth, 3 for RGB images."""
    if not config.tactile or tactile is None:
        return config
    return replace(config, tactile_channels=tactile_channels_of(tactile), tactile_size=int(tactile.shape[1]))
