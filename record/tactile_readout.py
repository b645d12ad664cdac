"""docs/experiments.md#tactile-readout and #tactile-decay: how well ts-nvae's tactile branch reads the goal,
against what its own block means hold.

Control stops where the camera reads E[p(x_g|z)], so the trials' error is the branch's disagreement with
the camera's reading of the goal image I_g. For each data seed's kit run of ``record/ablation.py`` (with
``--set``, that change's run; trained if absent) it prints that disagreement on the validation episodes
(RMS, mm X / Y, and the largest); the reading's own departure from a quadratic of the true goal (what no
read-out of the grasp can follow); a ridge read-out of the branch's standardised block means fitted to the
30 training goals' readings (penalty by leave-one-out; no true positions used); and on the training goals
the branch's offsets from the reading and the camera decoder's (mean and RMS). Each ``--phase``
retrains the branch by the tactile phase alone on the same camera with one change: ``model.FIELD=VALUE``
or ``train.FIELD=VALUE``, ``noise=S`` (Gaussian noise of S on the block means while training) or
``without=TERM`` (a term of eq:Lz left out), ``anneal=True`` (the step size falling linearly from twice
``train.learning_rate`` to 0; only the phase's), or several of them separated by spaces, and with
``--phase-trials N`` runs the run's insertion trials with it. Each changed phase prints its wall time:
compare it only with the other phases of the same command.

    python record/tactile_readout.py --data-seeds 4 5 --threads 1 --phase model.sigma_tactile=3.0 --phase without=z_nll

Prints ``name: value unit`` lines.
"""

from __future__ import annotations

import ast
import copy
import time
from contextlib import ExitStack, contextmanager
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

import ablation  # record/ is the script's folder, first on the path
from stratified_grasps import ridge
from tsnvae_lite import insertion_trials, latent_metrics, models, train
from tsnvae_lite.models import WorldModel
from tsnvae_lite.models.tactile import TactileBranch
from tsnvae_lite.sim import Cell, CellConfig


def block_means(model, tactile: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        return model.tactile_branch.encoder(model.tactile_tensor(tactile)).double().numpy()


def against_reading(estimate: np.ndarray, evaluation: latent_metrics.Evaluation) -> str:
    """An estimate of the validation goals (m, in the robot's frame) against the camera's reading of them."""
    error = (estimate - evaluation.reading[:, 0]) * 1e3
    rms = np.sqrt((error ** 2).mean(0))
    return f"{rms[0]:.3f} / {rms[1]:.3f} mm X / Y, largest {np.linalg.norm(error, axis=1).max():.2f} mm"


def reading_roughness(evaluation: latent_metrics.Evaluation) -> str:
    """The camera's reading of the validation goals against a quadratic of their true positions (RMS, mm): what
    no read-out of the tactile image, a smooth function of the grasp, can follow."""
    reading, true = evaluation.reading[:, 0] * 1e3, evaluation.insertion_true[:, :2] * 1e3
    g = true - true.mean(0)
    design = np.c_[np.ones(len(g)), g, g ** 2, g[:, :1] * g[:, 1:]]
    residual = reading - design @ np.linalg.lstsq(design, reading, rcond=None)[0]
    rms = np.sqrt((residual ** 2).mean(0))
    return f"{rms[0]:.3f} / {rms[1]:.3f} mm X / Y"


def ridge_estimate(model, train_data, val_data, evaluation: latent_metrics.Evaluation) -> np.ndarray:
    """The ridge read-out's estimate of the validation goals, in the robot's frame (m)."""
    targets = model.encode(np.asarray(train_data.camera)[:, 0])  # the readings of the training goals, m
    mean, scale, weights = ridge(block_means(model, train_data.tactile), targets)
    features = (block_means(model, val_data.tactile) - mean) / scale
    return (np.c_[features, np.ones(len(features))] @ weights - evaluation.intercept) / evaluation.slope


def decoder_reading(model, camera: np.ndarray, steps: int = 300) -> np.ndarray:
    """Where the camera decoder puts each image (m, the latent's frame): argmin_x −log p(I|x), by Adam from the
    encoder's reading. eq:Lz's −log p(I_g|x_g) pulls p(x_g|z) there, and g_kl to the encoder's reading."""
    model.requires_grad_(False)
    images = model.camera_tensor(camera)
    with torch.no_grad():
        x = model.camera_posterior_of(images)[0].clone()
    x.requires_grad_(True)
    optimizer = torch.optim.Adam([x], lr=0.01)  # internal units: a tenth of σ_x a step
    for _ in range(steps):
        optimizer.zero_grad()
        model.camera_nll(images, x).sum().backward()
        optimizer.step()
    return model.to_metres(x.detach().double().numpy())


def training_goals(model, train_data) -> str:
    """On the training goals, the latent's frame: the branch's and the decoder's offsets from the encoder's
    reading (mean and RMS), mm X / Y."""
    goals = np.asarray(train_data.camera)[:, 0]
    reading = model.encode(goals)
    branch = (model.predict_insertion(train_data.tactile) - reading) * 1e3
    decoder = (decoder_reading(model, goals) - reading) * 1e3
    text = []
    for name, offset in (("branch", branch), ("decoder", decoder)):
        mean, rms = offset.mean(0), np.sqrt((offset ** 2).mean(0))
        text.append(f"{name} {mean[0]:+.3f} / {mean[1]:+.3f} mm X / Y, RMS {rms[0]:.3f} / {rms[1]:.3f} mm")
    return "; ".join(text)


@contextmanager
def phase_change(kind: str, value):
    """While it lasts, the tactile phase trains with block-mean noise or without a term of eq:Lz."""
    plain_terms = TactileBranch.terms
    if kind == "without":
        TactileBranch.terms = lambda self, *a, **k: {n: t for n, t in plain_terms(self, *a, **k).items() if n != value}
    if kind == "noise":
        generator = torch.Generator().manual_seed(0)

        def noisy_terms(self, tactile, *a, **k):
            forward = self.encoder.forward

            def noisy(image: torch.Tensor) -> torch.Tensor:
                features = forward(image)
                return features + value * torch.randn(features.shape, generator=generator)
            self.encoder.forward = noisy
            try:
                return plain_terms(self, tactile, *a, **k)
            finally:
                del self.encoder.forward
        TactileBranch.terms = noisy_terms
    try:
        yield
    finally:
        TactileBranch.terms = plain_terms


@contextmanager
def annealed(steps: int):
    """While it lasts, Adam's step size falls linearly over ``steps`` steps from twice the one it is given to 0
    (the same sum, so the same total shrinkage by the decoupled weight decay): the tactile phase's, annealed."""
    plain = torch.optim.Adam

    class Annealed(plain):
        def __init__(self, params, lr: float, **kwargs):
            super().__init__(params, lr=lr, **kwargs)
            self.peak, self.taken = 2 * lr, 0

        def step(self, closure=None):
            for group in self.param_groups:
                group["lr"] = self.peak * (steps - self.taken - 0.5) / steps
            self.taken += 1
            return super().step(closure)

    torch.optim.Adam = Annealed
    try:
        yield
    finally:
        torch.optim.Adam = plain


def retrained(run: Path, change: str, train_data, val_data,
              phase_config: train.TrainConfig) -> tuple[latent_metrics.Evaluation, WorldModel, float]:
    """The validation figures, the model and the phase's wall time (s) after the tactile phase alone, with
    ``change`` (one or more space-separated ``KEY=VALUE``), on ``run``'s camera; ``phase_config`` is the run's
    training settings, whose seed the phase draws from."""
    parts = [(key, value if key == "without" else ast.literal_eval(value))
             for key, _, value in (part.partition("=") for part in change.split())]
    trained = train.load_model(run, device="cpu")
    config = trained.config
    train_changes = {key.removeprefix("train."): value for key, value in parts if key.startswith("train.")}
    model_changes = {key.removeprefix("model."): value for key, value in parts if key.startswith("model.")}
    phase_config = replace(phase_config, **train_changes)
    state = trained.state_dict()
    if model_changes:
        config = replace(config, **model_changes)
        fresh = models.build(config).state_dict()  # the branch's shapes may change; it starts afresh anyway
        state = {**fresh, **{k: v for k, v in state.items() if not k.startswith("tactile_branch.")}}
    measured = {}

    def report(step: int, model: WorldModel) -> None:  # at the phase's last step: its time, then the figures
        measured["seconds"] = time.perf_counter() - started
        measured["evaluation"] = latent_metrics.evaluate(model, val_data)
        measured["model"] = copy.deepcopy(model).eval()

    with ExitStack() as stack:
        for key, value in parts:
            if key in ("noise", "without"):
                stack.enter_context(phase_change(key, value))
            if key == "anneal" and value:
                stack.enter_context(annealed(phase_config.tactile_phase_steps))
        started = time.perf_counter()
        train.tactile_phase(config, state, train_data, phase_config, torch.device("cpu"), progress=False,
                            report=report, report_every=phase_config.tactile_phase_steps)
    return measured["evaluation"], measured["model"], measured["seconds"]


def main() -> None:
    p = ablation.parser(__doc__.splitlines()[0])
    p.add_argument("--phase", action="append", default=[], metavar="CHANGE", help="a tactile phase change (repeatable)")
    p.add_argument("--phase-trials", type=int, default=0, help="insertion trials of each changed branch (0: none)")
    p.add_argument("--set", action="append", default=[], metavar="CONFIG.FIELD=VALUE",
                   help="the run's change, as for record/ablation.py (repeatable; none: the kit's run)")
    args = p.parse_args()
    out, changes = Path(args.out), ablation.parse_changes(args.set)
    phase_config = replace(train.TrainConfig(), **changes["train"])
    if args.threads:
        torch.set_num_threads(args.threads)
    for seed in args.data_seeds:
        kept = ablation.measure(ablation.tag(changes), out, changes, seed, args)
        train_data, val_data = ablation.datasets(out, seed, changes["cell"], args.train_episodes)
        run = out / "runs" / kept["run"]
        model = train.load_model(run, device="cpu")
        evaluation = latent_metrics.evaluate(model, val_data)
        print(f"data {seed} branch against the reading: {against_reading(evaluation.insertion_estimate, evaluation)}")
        print(f"data {seed} reading against a quadratic of the true goal: {reading_roughness(evaluation)}")
        print(f"data {seed} ridge against the reading: "
              f"{against_reading(ridge_estimate(model, train_data, val_data, evaluation), evaluation)}", flush=True)
        print(f"data {seed} training goals against the reading: {training_goals(model, train_data)}", flush=True)
        for change in args.phase:
            changed, model, seconds = retrained(run, change, train_data, val_data, phase_config)
            print(f"data {seed} {change} against the reading: {against_reading(changed.insertion_estimate, changed)}, "
                  f"x_g error {changed.summary()['xg_error_mm']:.3f} mm, phase {seconds:.1f} s", flush=True)
            if args.phase_trials:
                # the run's trials: the same seed, grasps and starts
                trial_config = insertion_trials.TrialConfig(trials=args.phase_trials, seed=seed)
                with Cell(replace(CellConfig(), **changes["cell"])) as cell:
                    trials = insertion_trials.run_trials(insertion_trials.WorldModelEstimator(model), trial_config,
                                                         cell, progress=False)["summary"]
                print(f"data {seed} {change} inserted: {trials['successes']}/{trials['trials']} trials, error "
                      f"{trials['error_mm_mean']:.3f} ± {trials['error_mm_std']:.3f} mm", flush=True)


if __name__ == "__main__":
    main()
