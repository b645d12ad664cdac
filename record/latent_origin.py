"""docs/experiments.md#latent-origin: the latent's origin as a parameter of its own
(``WorldModel.latent_origin``) against no such parameter, where the camera head's bias and the decoder's
first layer must move the origin between them.

The kit has no switch for it (the parameter changes no optimum, only the path to it), so this script
holds the origin at zero (``requires_grad`` off) in the changed runs, and otherwise runs as
``record/ablation.py`` does: for each data seed, new data, ts-nvae trained as the kit does (picked up
from ``--out`` when there) and with the origin held, each run's validation figures and its trials.

    python record/latent_origin.py --data-seeds 0 1 --threads 1

Prints ``name: value unit`` lines.
"""

from __future__ import annotations

from pathlib import Path

import ablation  # record/ is the script's folder, first on the path
from tsnvae_lite.models.base import WorldModel


def hold_origin() -> None:
    """From here on, every world model built keeps its latent origin at zero."""
    build = WorldModel.__init__

    def held(self, *args, **kwargs):
        build(self, *args, **kwargs)
        self.latent_origin.requires_grad_(False)

    WorldModel.__init__ = held


def main() -> None:
    args = ablation.parser(__doc__.splitlines()[0]).parse_args()
    kit = {name: {} for name in ablation.CONFIGS}
    for seed in args.data_seeds:
        ablation.measure("kit", Path(args.out), kit, seed, args)
    hold_origin()
    for seed in args.data_seeds:
        ablation.measure("origin held at 0", Path(args.out), kit, seed, args, run_tag="origin-held")


if __name__ == "__main__":
    main()
