"""The outcome checks' bars against what a right and a wrong L_x train: the small model of
``teaching/small_model.py`` trained on several data seeds with the library's L_x (eq:Lx) and with lesson
04's planted bug (σ_x read as 0.1 m), printing r and slope per axis and whether each clears the bars.

    python record/outcome_bars.py --seeds 0 1 2 3 4 5 6 7 850 353 --planted

Seeds 850 and 353 are the ones the visible and the held-out checks draw. The small model trains on one
thread, as the checks do.
"""

from __future__ import annotations

import argparse

from tsnvae_lite.models import tsnvae
from tsnvae_lite.teaching import small_model


def planted(model, batch, posterior, noise):
    """Lesson 04's debugging exercise as handed out: σ_x = 0.1 / unit, 0.1 m where 1e-4 m is meant."""
    from tsnvae_lite.models.transition import transition_mean

    x = posterior[0] + posterior[1] * noise.posterior
    prior_mean = transition_mean(x[:, :-1], batch.action, model.config.dt)
    return model.transition_terms(batch.camera, posterior, prior_mean, 0.1 / model.unit, noise)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4, 5, 6, 7, 850, 353])
    p.add_argument("--planted", action="store_true", help="also train lesson 04's planted bug")
    args = p.parse_args()
    losses = {"reference": tsnvae.lx, **({"planted": planted} if args.planted else {})}
    for seed in args.seeds:
        for name, lx in losses.items():
            figures = small_model.train_latent(lx, seed)
            print(f"{name} seed {seed}: r {figures['r']}, slope {figures['slope']}, "
                  f"{'clears' if small_model.meets_bars(figures) else 'misses'} the bars", flush=True)


if __name__ == "__main__":
    main()
