#!/usr/bin/env bash
# What deploy/gpu_check.sh needs on a GPU machine without COLMAR's environment or a package index
# (the lent device: Python 3.12, torch 2.11+cu130, numpy, scipy, rich, torchmetrics, pytest; no Open3D, no Ray): the
# pure-Python wheels the CUDA paths import, the LPIPS weights, and a saved living-room episode
# (frontier, N = 2, T = 100; the CPU fit of it scores 25.18 dB, docs/results.md). About 25 MB,
# written to device-bundle/ (ignored by git), so it travels with a device call's `carry`.
# Run here (it uses .venv and ../shared/scenes):  bash deploy/gpu_bundle.sh
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
BUNDLE=${BUNDLE:-device-bundle}
# Built beside the old bundle and swapped in at the end: a failed download keeps the old one.
next="$BUNDLE.next"
rm -rf "$next"
mkdir -p "$next/wheels"
# Pure-Python wheels only (py3-none-any, enforced by --platform any), at the pinned versions, for
# the device's CPython 3.12.
"$PY" -m pip download --quiet --no-deps --only-binary :all: --platform any --implementation py --python-version 3.12 \
  -c deploy/constraints.txt -d "$next/wheels" gsplat trimesh gymnasium farama-notifications
weights=$("$PY" -c 'from colmar.splat.metrics import lpips_weights_path; print(lpips_weights_path())')
cp "$weights" "$next/alexnet.ckpt"
RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0 "$PY" -m colmar rollout --method frontier --scene ../shared/scenes/living-room.ply \
  --up-axis y --agents 2 --budget 100 --save-episode "$next/episode" end_without_frontier=false --json
rm -rf "$BUNDLE"
mv "$next" "$BUNDLE"
du -sh "$BUNDLE"
