#!/usr/bin/env bash
# A student's server starts: on the first start, copy the kit (notebooks, library, prepared runs) into their home.
set -euo pipefail
if [ ! -e "$HOME/tsnvae-lite" ]; then
  cp -r /opt/handout "$HOME/tsnvae-lite"
fi
exec "$@"
