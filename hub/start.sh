#!/usr/bin/env bash
# A student's server starts (the class image, and the local hub of jupyterhub_config.py): on the first start,
# copy the handout into their home, closed to every other user. TSNVAE_LITE_HANDOUT names the handout
# (default: the image's /opt/handout). TSNVAE_LITE_SHARED_RUNS, where set, is a read-only folder of prepared
# runs: each is linked into the copy's runs/lessons/, so it is stored once and read by all, while the
# student's own runs (and data sets) are written beside the links, in their copy.
set -euo pipefail
shopt -s nullglob
copy="$HOME/tsnvae-lite"
if [ ! -e "$copy" ]; then
  chmod 700 "$HOME"
  cp -r "${TSNVAE_LITE_HANDOUT:-/opt/handout}" "$copy"
  shared="${TSNVAE_LITE_SHARED_RUNS:-}"
  if [ -n "$shared" ]; then
    mkdir -p "$copy/runs/lessons/data"
    for run in "$shared"/*; do
      [ "$(basename "$run")" = data ] || ln -s "$run" "$copy/runs/lessons/"
    done
    for data in "$shared"/data/*; do
      ln -s "$data" "$copy/runs/lessons/data/"
    done
  fi
fi
exec "$@"
