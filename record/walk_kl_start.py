"""docs/experiments.md#camera-warp: the k-step KLs (``ModelConfig.walk_kl``) with their starts held, or without I_0.

``tsnvae.walk_kl`` pulls the mean of q(x_{t+k}|I_{t+k}) towards x_t + Δt Σ u, and its gradient moves x_t as
well. The goal image I_0 is only ever such a start, never an end: two changes test whether that is how the
KLs move the camera's reading of the goals, which eq:Lz's −log p(I_g|x_g) sees through the decoder.
``--start held`` holds the starts (no gradient through x_t), so only the ends' means move; ``--start
after-goal`` leaves out the walks that start at I_0. For each data seed it trains ts-nvae with the ``--set``
changes and that change, and prints its validation figures, its trials and, on the training goals, the
branch's and the decoder's offsets from the reading.

    python record/walk_kl_start.py --set model.walk_kl=True --set train.seed=1 --data-seeds 0 --threads 1 --start held

Prints ``name: value unit`` lines.
"""

from __future__ import annotations

from pathlib import Path

import torch

import ablation  # record/ is the script's folder, first on the path
from tactile_readout import training_goals
from tsnvae_lite import train
from tsnvae_lite.models import tsnvae

PLAIN = tsnvae.walk_kl


def held_start(x: torch.Tensor, posterior, action: torch.Tensor, dt: float, sigma: float) -> torch.Tensor:
    """``tsnvae.walk_kl`` with the walks' starts x_t held: its gradient reaches only the ends' means."""
    return PLAIN(x.detach(), posterior, action, dt, sigma)


def after_goal(x: torch.Tensor, posterior, action: torch.Tensor, dt: float, sigma: float) -> torch.Tensor:
    """``tsnvae.walk_kl`` of the walks from I_1 on: none starts at the goal image I_0."""
    return PLAIN(x[:, 1:], (posterior[0][:, 1:], posterior[1][:, 1:]), action[:, 1:], dt, sigma)


STARTS = {"held": held_start, "after-goal": after_goal}


def main() -> None:
    p = ablation.parser(__doc__.splitlines()[0])
    p.add_argument("--set", action="append", default=[], metavar="CONFIG.FIELD=VALUE", help="as record/ablation.py's")
    p.add_argument("--start", choices=STARTS, required=True, help="hold the walks' starts, or leave out those at I_0")
    args = p.parse_args()
    changes = ablation.parse_changes(args.set)
    if not changes["model"].get("walk_kl"):
        raise SystemExit("give --set model.walk_kl=True: --start changes the k-step KLs only.")
    if args.threads:
        torch.set_num_threads(args.threads)
    tsnvae.walk_kl = STARTS[args.start]
    name = f"{ablation.tag(changes)}-{'held_start' if args.start == 'held' else args.start}"
    for seed in args.data_seeds:
        kept = ablation.measure(name, Path(args.out), changes, seed, args, run_tag=name)
        train_data, _ = ablation.datasets(Path(args.out), seed, changes["cell"], args.train_episodes)
        model = train.load_model(Path(args.out) / "runs" / kept["run"], device="cpu")
        print(f"{name} data {seed} training goals against the reading: {training_goals(model, train_data)}", flush=True)


if __name__ == "__main__":
    main()
