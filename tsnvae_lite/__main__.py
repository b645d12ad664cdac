"""`python -m tsnvae_lite <command>`."""

from tsnvae_lite.cli import main

raise SystemExit(main())
