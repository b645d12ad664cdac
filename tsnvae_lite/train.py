"""Training a world model ("Training"): Adam at 3e-4 on mini-batches of 8 full sequences, seeded.

Every random draw of step k (which sequences, and every reparameterisation noise) comes from
generators seeded with (seed, k) and nothing else, so a run resumed from its last checkpoint
replays exactly what one uninterrupted run would have done. Checkpoints hold tensors, numbers and
strings only: they load with ``torch.load(weights_only=True)``, and are written atomically.

Training ends with a short phase for the tactile branch alone, on the camera the joint steps
trained (:func:`tactile_phase`).

Training reads the camera images, the tactile images and the actions of the data file, never its
``eval_`` ground truth; :mod:`tsnvae_lite.metrics` uses that on the validation file afterwards.
"""

from __future__ import annotations

import os
import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from tsnvae_lite import files, models
from tsnvae_lite.models import DataShapeError, ModelConfig, WorldModel

CHECKPOINT = "checkpoint.pt"
METRICS = "metrics.json"
FORMAT = "tsnvae-lite/checkpoint"
FORMAT_VERSION = 5  # 2: keypoint camera encoder, pooled tactile encoder; 3: the latent origin parameter; 4: the weight average;
#                    5: the closing tactile phase (tactile_phase)
LOG_EVERY = 10  # steps between rows of the loss history kept in the checkpoint (see history_columns)


@dataclass(frozen=True)
class TrainConfig:
    """How to train; the defaults are the paper's ("Training") where it says."""

    batch_size: int = 8  # sequences a mini-batch (paper: eight full sequences)
    learning_rate: float = 3e-4  # Adam's step size (paper)
    steps: int = 200_000  # optimiser steps (paper: 200 k, about 50 k epochs); the time budget may stop it first
    time_budget_s: float = 0.0  # s of the joint steps' wall time, summed over resumed runs; 0 = no limit
    tactile_phase_steps: int = 3500  # kit: steps of the closing tactile phase (tactile_phase, about 50 s on one thread); 0 = none
    seed: int = 0  # seeds the initial weights and, with the step number, every draw of every step
    checkpoint_every: int = 200  # steps between checkpoints (and one at the end)
    average_decay: float = 0.995  # kit: most weight a step keeps in the trained model's running average (WeightAverage); 0 = none
    threads: int = 0  # CPU threads for torch; 0 = automatic, see cpu_threads
    device: str = "auto"  # "auto": CUDA when available, else the CPU

    def __post_init__(self) -> None:
        if self.threads < 0:
            raise ValueError(f"threads={self.threads!r}: 0 (automatic) or a positive count.")
        for name in ("batch_size", "steps", "checkpoint_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name}={getattr(self, name)!r}: it must be at least 1.")
        if self.tactile_phase_steps < 0:
            raise ValueError(f"tactile_phase_steps={self.tactile_phase_steps!r}: 0 (no tactile phase) or a positive count.")
        if not 0 <= self.average_decay < 1:
            raise ValueError(f"average_decay={self.average_decay!r}: from 0 (no average) up to, not including, 1.")
        if not self.learning_rate > 0 or self.time_budget_s < 0:
            raise ValueError(f"learning_rate={self.learning_rate!r} must be positive and "
                             f"time_budget_s={self.time_budget_s!r} zero (no limit) or positive.")


class WeightAverage:
    """A running (exponential) average of a model's weights, taken after every optimiser step.

    The trained model that :func:`load_model` returns, and so every evaluation and every
    controller, uses the average, not the last step's weights. Why: the decoder and the encoder
    agree on where an image lies only up to an offset that Adam's noise keeps moving, and
    p(x_g|z) follows the decoder (eq:Lz decodes I_g from x_g). Fine-tuning a 7-minute checkpoint,
    the validation goals' E[p(x_g|z)] sat +0.42, +0.29, +0.05 and +0.27 mm (X) off the camera's
    reading of I_g after 0, 200, 400 and 600 more steps, wherever the decoder sat. From the Table I
    checkpoint of commit 1323ca0 (2437 steps, before the heads' linear skip and the dilated keypoints;
    ``bench/bench_average.py``), average against last step:
    insertion-position error 0.39 against 0.58 mm, E[p(x_g|z)] against the camera's reading of the
    goal images 0.47 / 0.23 against 0.68 / 0.42 mm (X / Y), and 39 against 36 of 40 insertions,
    at 0.38 against 0.68 mm. That seed is the best case: over the study's three training seeds,
    39, 39, 36 of 40 at 0.38, 0.44, 0.57 mm against 36, 37, 38 at 0.68, 0.45, 0.53 mm.
    The coarse CFIL networks get the same from their cosine learning-rate decay.

    Step k keeps ``min(decay, (1 + k) / (10 + k))`` of the average: early on it follows the
    weights closely, later it averages over roughly the last tenth of the steps, at most
    1 / (1 - decay) of them.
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


def cpu_threads(requested: int = 0) -> int:
    """Torch threads to use: ``requested``, or for 0 the cores other processes leave idle, 1 or 2.

    Measured on the kit's 2-core machine while another process kept one core busy: a training step
    took 316 ms with 1 thread and 2960 ms with 2, which fight the other process for the cores.
    """
    if requested:
        return requested
    idle = (os.cpu_count() or 1) - round(busy_cores_of_others())
    return max(1, min(2, idle))


def use_cpu(threads: int = 0) -> int:
    """Set torch up for CPU training: ``cpu_threads(threads)`` threads, subnormal floats flushed. Returns the count."""
    count = cpu_threads(threads)
    torch.set_num_threads(count)
    flush_subnormals(True)
    return count


def flush_subnormals(on: bool = True) -> None:
    """Flush subnormal floats (below 1.2e-38 in float32) to zero, on this thread and torch's worker threads.

    Subnormals take a slow path through the CPU's arithmetic. Trained weights and gradients drift
    into that range, and how far depends on the model: one step from the 7-minute Table I
    checkpoints, 2 threads, took 175 ms for ts-nvae, 509 ms for nvae, 710 ms for nvae-tactile and
    803 ms for ts-nvae-sigma1, and 163, 132, 141 and 171 ms flushed (``bench/bench_subnormals.py``).
    Under a shared time budget that had handed the baselines a third to a half of ts-nvae's steps.
    A value that small is zero to every term of every objective here.
    The flag lives in each thread's control register, and ``torch.set_flush_denormal`` sets only the
    caller's; torch's OpenMP workers, once started, keep theirs. So each worker sets its own too,
    in one parallel region of the OpenMP runtime torch loaded (where there is one).
    """
    torch.set_flush_denormal(on)
    maps = Path("/proc/self/maps")
    lines = maps.read_text().splitlines() if maps.exists() else []
    loaded = {line.split()[-1] for line in lines if "/libgomp" in line}
    if not loaded:
        return
    import ctypes

    torch_dir = Path(torch.__file__).parent.as_posix()
    runtime = min(loaded, key=lambda path: (torch_dir not in path, path))  # torch's own, if another is loaded too
    each_thread = ctypes.CFUNCTYPE(None, ctypes.c_void_p)(lambda _: torch.set_flush_denormal(on))
    parallel = ctypes.CDLL(runtime).GOMP_parallel
    parallel.argtypes = [type(each_thread), ctypes.c_void_p, ctypes.c_uint, ctypes.c_uint]
    parallel(each_thread, None, torch.get_num_threads(), 0)


def busy_cores_of_others(window_s: float = 0.5) -> float:
    """Cores kept busy by other processes, measured over ``window_s`` from /proc/stat.

    Not the load average: that decays over minutes, so in a notebook that trains models back to
    back it still counts the previous model's training, and the next one would get 1 thread
    (measured: 2297 steps in 10 minutes against 3332 in 7). This process's own CPU time is taken off.
    Where /proc/stat is missing (not Linux), the 1-minute load average stands in.
    """
    def busy_and_total() -> tuple[int, int]:
        jiffies = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
        idle = jiffies[3] + (jiffies[4] if len(jiffies) > 4 else 0)  # idle + iowait
        return sum(jiffies[:8]) - idle, sum(jiffies[:8])

    try:
        busy0, total0 = busy_and_total()
    except (OSError, ValueError, IndexError):
        return os.getloadavg()[0]
    own0, wall0 = time.process_time(), time.perf_counter()
    time.sleep(window_s)
    busy1, total1 = busy_and_total()
    own = (time.process_time() - own0) / (time.perf_counter() - wall0)
    cores = (os.cpu_count() or 1) * (busy1 - busy0) / max(total1 - total0, 1)
    return max(0.0, cores - own)


def history_columns(config: ModelConfig) -> list[str]:
    """What each row of a checkpoint's loss history holds: step, loss, then the variant's terms (nats a sequence)."""
    terms = ["nll", "kl"]  # eq:nvae_elbo / eq:Lx: −log p(I_{t+1}|x_{t+1}) and the transition KL
    terms += ["n01_kl"] if config.standard_normal_kl else []  # NVAE's KL(q(x|I) ‖ N(0, 1))
    terms += ["z_nll", "g_nll", "g_kl"] if config.tactile else []  # eq:Lz
    terms += ["add_kl"] if config.additional_kl else []  # eq:additional_kl
    return ["step", "loss"] + terms


def pick_device(name: str = "auto") -> torch.device:
    """"auto": CUDA when torch sees a GPU, else the CPU; or the device named, if this torch can use it."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    device = torch.device(name)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device={name!r}: this torch ({torch.__version__}) sees no CUDA GPU; "
                         f"use --device auto or cpu (the kit trains on a CPU in minutes).")
    return device


def check_training_arrays(config: ModelConfig, camera: np.ndarray, action: np.ndarray,
                          tactile: np.ndarray | None) -> None:
    """Raise :class:`DataShapeError` naming the array and the fix when the data does not fit ``config``."""
    s, d = config.camera_size, config.latent_dim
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


def tactile_phase(model_config: ModelConfig, trained: dict[str, torch.Tensor], dataset, train_config: TrainConfig,
                  device: torch.device, progress: bool = True,
                  report: Callable[[int, WorldModel], None] | None = None, report_every: int = 0) -> dict[str, torch.Tensor]:
    """The closing tactile phase: the branch's weights (its state dict), trained afresh on a frozen camera.

    After the joint steps, the tactile branch (q(z|I_z), p(I_z|z), p(x_g|z)) starts again from fresh
    weights and trains for ``tactile_phase_steps`` steps by its own terms of eq:Lz and
    eq:additional_kl, against ``trained`` (the weight average of the joint steps), whose camera
    encoder, decoder and latent origin stay as they are. The objective is the paper's; only the
    schedule is the kit's. Why: in the joint steps the branch's targets, the camera's readings
    q(x_g|I_g) of the goal images, move until the last step, and 2437 steps leave the branch behind.
    On commit a531ffe's Table I checkpoint (seed 0), E[p(x_g|z)] disagreed with the camera's reading of
    the 70 validation goal images by 0.36 / 0.19 mm (X / Y), and of the 30 training goals by 0.28 /
    0.09 mm. 3500 steps on its frozen camera (50 s, one thread), without the weight average: from fresh
    weights 0.17 / 0.14 mm; continuing the joint steps' branch 0.27 / 0.32 mm, further off in Y the
    longer it ran (0.19, 0.21, 0.28, 0.31, 0.32 mm after 0, 500, 1000, 2000, 3500 steps). From fresh weights with
    the average: 0.165 / 0.134 mm, insertion-position error 0.175 against 0.303 mm, and 40 insertion
    trials (seed 0) 40 at 0.201 ± 0.091 against 40 at 0.244 ± 0.153 mm; a second phase seed 0.195 mm;
    2437 phase steps instead of 3500, 0.214 and 0.214 mm.

    ``report(step, model)``, if given, is called every ``report_every`` steps with the model as it
    would be trained so far (the branch's running average), for `bench/bench_tactile_branch.py`.
    """
    from tqdm.auto import tqdm

    from tsnvae_lite.models.tsnvae import TactileBranch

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
    optimizer = torch.optim.Adam(branch.parameters(), lr=train_config.learning_rate)
    average = WeightAverage(branch, train_config.average_decay)
    for step in tqdm(range(train_config.tactile_phase_steps), desc=f"tactile phase {model_config.variant}",
                     unit="step", disable=not progress, dynamic_ncols=True):
        index = torch.as_tensor(batch_indices(seed, step, len(goal), train_config.batch_size, TACTILE_PHASE),
                                device=device)
        terms = branch.terms(tactile[index], goal[index], (q_goal[0][index], q_goal[1][index]), model,
                             step_generator(seed, step, device, TACTILE_PHASE))
        optimizer.zero_grad(set_to_none=True)
        sum(terms.values()).backward()
        optimizer.step()
        average.update(branch)
        if report is not None and (step + 1) % report_every == 0:
            live = {k: v.clone() for k, v in branch.state_dict().items()}
            branch.load_state_dict(average.weights)
            report(step + 1, model)
            branch.load_state_dict(live)
    return average.weights


def save_checkpoint(path: str | os.PathLike, model: WorldModel, optimizer: torch.optim.Optimizer,
                    average: WeightAverage, train_config: TrainConfig, step: int, train_seconds: float,
                    history: list[list[float]], phase: dict | None = None) -> Path:
    """Write a checkpoint atomically: a temporary file in the same folder, then os.replace.

    ``model`` holds the last joint step's weights (training resumes from them), ``average`` the weight
    average (:class:`WeightAverage`), which is the trained model, its tactile branch replaced by the
    closing tactile phase's (``phase``: at_step, steps, seconds, weights; :func:`tactile_phase`) where
    there is one.
    """
    state = {"format": FORMAT, "format_version": FORMAT_VERSION, "model_config": model.config.to_dict(),
             "train_config": asdict(train_config), "step": step, "train_seconds": train_seconds,
             "model": model.state_dict(), "optimizer": optimizer.state_dict(), "history": history,
             "average": average.weights, "average_updates": average.updates}
    if phase is not None:
        state["tactile_phase"] = phase
    with files.atomic_open(path) as handle:
        torch.save(state, handle)
    return Path(path)


def read_checkpoint(path: str | os.PathLike, device: torch.device | str = "cpu") -> dict:
    """A checkpoint's contents, loaded without pickle (``weights_only=True``), with its format checked."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no checkpoint there; train one with `python -m tsnvae_lite train --out {path.parent}`.")
    state = torch.load(path, map_location=device, weights_only=True)
    if not isinstance(state, dict) or state.get("format") != FORMAT or state.get("format_version") != FORMAT_VERSION:
        raise ValueError(f"{path}: not a {FORMAT} version {FORMAT_VERSION} checkpoint; train it again.")
    return state


def load_model(path: str | os.PathLike, device: str = "auto") -> WorldModel:
    """The trained model of a checkpoint (or a run folder holding one), in eval mode: its weight average."""
    path = Path(path)
    if path.is_dir():
        path = path / CHECKPOINT
    dev = pick_device(device)
    state = read_checkpoint(path, dev)
    model = models.build(ModelConfig.from_dict(state["model_config"])).to(dev)
    _load_trained(model, state["average"], state.get("tactile_phase"))
    return model.eval()


def _load_trained(model: WorldModel, average: dict[str, torch.Tensor], phase: dict | None) -> None:
    """The trained model's weights: the average, with the tactile phase's branch where there is one."""
    model.load_state_dict(average)
    if phase is not None:
        model.tactile_branch.load_state_dict(phase["weights"])


def _train_config_from(values: dict) -> TrainConfig:
    known = {f.name for f in fields(TrainConfig)}
    return TrainConfig(**{k: v for k, v in values.items() if k in known})


def train(model_config: ModelConfig, train_config: TrainConfig, dataset, out: str | os.PathLike,
          validation=None, progress: bool = True, max_steps_this_run: int | None = None) -> dict:
    """Train (or resume) a model on ``dataset`` into folder ``out``; returns what metrics.json holds.

    ``dataset`` and ``validation`` are :class:`tsnvae_lite.data.Dataset` objects (or anything with
    ``camera``, ``tactile``, ``action`` arrays; validation also needs the ``eval_`` arrays). If
    ``out`` holds a checkpoint of the same settings, training continues from it. ``max_steps_this_run``
    stops this call early (as an interruption would), for tests and notebooks.
    """
    from tqdm.auto import tqdm

    out = Path(out)
    tactile = dataset.tactile if model_config.tactile else None
    model_config = _with_tactile_channels(model_config, dataset.tactile)
    check_training_arrays(model_config, dataset.camera, dataset.action, tactile)
    device = pick_device(train_config.device)
    if device.type == "cpu":
        use_cpu(train_config.threads)

    torch.manual_seed(train_config.seed)
    model = models.build(model_config).to(device)
    model.fit_normaliser(tactile)
    optimizer = torch.optim.Adam(model.parameters(), lr=train_config.learning_rate)
    step, train_seconds, history, average, phase = 0, 0.0, [], None, None
    checkpoint = out / CHECKPOINT
    if checkpoint.exists():
        state = read_checkpoint(checkpoint, device)
        if state["model_config"] != model_config.to_dict():
            raise ValueError(f"{checkpoint} was trained with other model settings ({state['model_config']['variant']}); "
                             f"give another --out, or delete the folder to start again.")
        saved = _train_config_from(state["train_config"])
        kept = ("seed", "batch_size", "learning_rate", "average_decay")
        if [getattr(saved, k) for k in kept] != [getattr(train_config, k) for k in kept]:
            raise ValueError(f"{checkpoint} was trained with seed {saved.seed}, batch {saved.batch_size}, "
                             f"learning rate {saved.learning_rate}, average decay {saved.average_decay}; "
                             f"resume with the same, or use another --out.")
        model.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
        step, train_seconds, history = state["step"], state["train_seconds"], state["history"]
        phase = state.get("tactile_phase")
        average = WeightAverage(model, train_config.average_decay, state["average_updates"], state["average"])
    if average is None:
        average = WeightAverage(model, train_config.average_decay)

    camera = torch.as_tensor(dataset.camera).to(device)
    action = np.asarray(dataset.action)
    n = action.shape[0]
    budget = train_config.time_budget_s or float("inf")
    stop_at = train_config.steps if max_steps_this_run is None else min(train_config.steps, step + max_steps_this_run)
    bar = tqdm(total=train_config.steps, initial=step, desc=f"train {model_config.variant}", unit="step",
               disable=not progress, dynamic_ncols=True)
    model.train()
    last_save = step
    terms: dict[str, torch.Tensor] = {}
    while step < stop_at and train_seconds < budget:
        started = time.perf_counter()
        index = batch_indices(train_config.seed, step, n, train_config.batch_size)
        batch = model.batch(camera[torch.as_tensor(index, device=device)], action[index],
                            None if tactile is None else tactile[index])
        loss, terms = model.loss(batch, step_generator(train_config.seed, step, device))
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        average.update(model)
        step += 1
        train_seconds += time.perf_counter() - started
        if step % LOG_EVERY == 0 or step == stop_at:
            values = {k: float(v.detach()) for k, v in terms.items()}
            if step % LOG_EVERY == 0:  # on fixed steps, so a resumed run logs what an uninterrupted one does
                history.append([step, float(loss.detach())] + [values[k] for k in history_columns(model_config)[2:]])
            bar.set_postfix({k: f"{v:.3g}" for k, v in values.items()}, refresh=False)
        bar.update(1)
        if step - last_save >= train_config.checkpoint_every:
            save_checkpoint(checkpoint, model, optimizer, average, train_config, step, train_seconds, history)
            last_save = step
    bar.close()
    stale = phase is not None and (phase["at_step"], phase["steps"]) != (step, train_config.tactile_phase_steps)
    if stale:
        phase = None  # trained on an earlier camera, or for another length: it is run again
    if step != last_save or stale or not checkpoint.exists():  # also where an interrupted tactile phase restarts
        save_checkpoint(checkpoint, model, optimizer, average, train_config, step, train_seconds, history, phase)
    joint_done = step >= train_config.steps or train_seconds >= budget
    if joint_done and phase is None and model.tactile_branch is not None and train_config.tactile_phase_steps:
        started = time.perf_counter()
        weights = tactile_phase(model_config, average.weights, dataset, train_config, device, progress)
        phase = {"at_step": step, "steps": train_config.tactile_phase_steps,
                 "seconds": time.perf_counter() - started, "weights": weights}
        save_checkpoint(checkpoint, model, optimizer, average, train_config, step, train_seconds, history, phase)
    phase_seconds = 0.0 if phase is None else phase["seconds"]
    result = {"variant": model_config.variant, "steps": step, "tactile_phase_steps": 0 if phase is None else phase["steps"],
              "train_seconds": round(train_seconds + phase_seconds, 3), "tactile_phase_seconds": round(phase_seconds, 3),
              "device": str(device), "history_columns": history_columns(model_config), "seed": train_config.seed}
    if validation is not None:
        from tsnvae_lite import metrics

        _load_trained(model, average.weights, phase)
        result.update(metrics.evaluate(model.eval(), validation).summary())
        files.write_json(out / METRICS, result)
    return result


def _with_tactile_channels(config: ModelConfig, tactile: np.ndarray | None) -> ModelConfig:
    """The config with tactile_channels set from the data: 1 for raw depth, 3 for RGB images."""
    from dataclasses import replace

    if not config.tactile or tactile is None:
        return config
    return replace(config, tactile_channels=tactile_channels_of(tactile), tactile_size=int(tactile.shape[1]))


LESSONS = Path(__file__).resolve().parents[1] / "runs" / "lessons"


def lesson_datasets(train_episodes: int = 30, val_episodes: int = 70):
    """The lessons' training (seed 0) and validation (seed 1) episodes, collected afresh (seconds)."""
    from tsnvae_lite import data
    from tsnvae_lite.sim import CellConfig

    return tuple(data.collect(CellConfig(episodes=episodes, seed=seed), progress=False)
                 for episodes, seed in ((train_episodes, 0), (val_episodes, 1)))


def lesson_run(config: ModelConfig, datasets, steps: int, minutes: float = 0.0, seed: int = 0,
               progress: bool = True) -> tuple[WorldModel, "object", dict]:
    """Train ``config`` (or pick up its finished run) for a lesson; returns (model, Evaluation, metrics).

    Runs live in runs/lessons/, one folder per settings and budget, so a notebook run again, or
    another lesson with the same model, reuses the checkpoint instead of training again.
    """
    import hashlib
    import json

    from tsnvae_lite import metrics

    train_data, val_data = datasets
    # The key names everything the run depends on: the settings, the checkpoint format and the training
    # data's content (so a changed simulator or model, which changes those, never serves an old run).
    digest = hashlib.sha1(json.dumps([config.to_dict(), steps, minutes, seed, FORMAT_VERSION], sort_keys=True).encode())
    for array in (train_data.camera, train_data.tactile, train_data.action):
        digest.update(np.ascontiguousarray(array).data)
    key = digest.hexdigest()[:8]
    out = LESSONS / f"{config.variant}-sigma_x{config.sigma_x:g}-{key}"
    # a short (test-mode) run gets a tactile phase no longer than itself
    train_config = TrainConfig(steps=steps, time_budget_s=60 * minutes, seed=seed,
                               tactile_phase_steps=min(steps, TrainConfig.tactile_phase_steps))
    result = train(config, train_config, train_data, out, val_data, progress=progress)
    model = load_model(out)
    return model, metrics.evaluate(model, val_data), result
