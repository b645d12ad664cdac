"""docs/experiments.md#camera-encoder: how well each camera encoder family can read the arm's position, by
a supervised probe: the encoder and the paper's 2x16 MLP trained to regress the true TCP position from
one frame, on Table I's training episodes (30, data seed 0), judged on its validation episodes (70, seed 1).

- the kit's keypoint encoder (``networks.KeypointEncoder``, dilations 1, 2, 4; the dilations themselves
  are judged in joint runs by ``record/ablation.py``);
- the "World Models" conv stack of public NewtonianVAE code (``networks.ConvEncoder``, 16-128).

    python record/camera_probe.py --seeds 0 1 --steps 3000

Prints ``name: value unit`` lines: validation RMS per axis (mm) and the time of a step.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from torch import nn

from tsnvae_lite import compute, data
from tsnvae_lite.models.networks import MLP, ConvEncoder, KeypointEncoder
from tsnvae_lite.sim import CellConfig

BATCH = 168  # frames a step, a training step's count
ENCODERS = {"keypoints (1, 2, 4)": lambda: KeypointEncoder(3, dilations=(1, 2, 4)),
            "conv stack 16-128": lambda: ConvEncoder(3)}


def frames(dataset) -> tuple[torch.Tensor, torch.Tensor]:
    """Every frame (N, 3, 64, 64) in [0, 1] and its TCP position (N, 2), mm."""
    camera = torch.as_tensor(np.asarray(dataset.camera)).reshape(-1, 64, 64, 3).permute(0, 3, 1, 2).float() / 255
    return camera, torch.as_tensor(np.asarray(dataset.eval_position).reshape(-1, 2) * 1e3, dtype=torch.float32)


def probe(make, train: tuple, val: tuple, seed: int, steps: int) -> tuple[np.ndarray, float]:
    torch.manual_seed(seed)
    encoder = make()
    net = nn.Sequential(encoder, MLP(encoder.features, 2, 16, 2))
    images, labels = train
    centre = labels.mean(0)
    optimizer = torch.optim.Adam(net.parameters(), lr=1e-3)
    rng = np.random.default_rng(seed)
    started = time.perf_counter()
    for step in range(steps):
        for group in optimizer.param_groups:  # a cosine schedule: the last steps settle the fit
            group["lr"] = 1e-3 * 0.5 * (1 + np.cos(np.pi * step / steps))
        index = torch.as_tensor(rng.integers(0, len(images), BATCH))
        loss = ((net(images[index]) - (labels[index] - centre)) ** 2).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    ms = (time.perf_counter() - started) / steps * 1e3
    with torch.no_grad():
        found = torch.cat([net(chunk) for chunk in val[0].split(512)]) + centre
    return ((found - val[1]) ** 2).mean(0).sqrt().numpy(), ms


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1], help="probe seeds")
    p.add_argument("--steps", type=int, default=3000, help="Adam steps a probe")
    args = p.parse_args()
    torch.set_num_threads(1)
    compute.flush_subnormals()  # as training does: trained weights drift into the slow subnormal range
    train, val = (frames(data.collect(CellConfig(episodes=n, seed=s), progress=False)) for n, s in ((30, 0), (70, 1)))
    for name, make in ENCODERS.items():
        for seed in args.seeds:
            rms, ms = probe(make, train, val, seed, args.steps)
            print(f"probe {name} seed {seed}: {rms[0]:.2f} / {rms[1]:.2f} mm X / Y validation RMS, {ms:.0f} ms a step",
                  flush=True)


if __name__ == "__main__":
    main()
