#!/usr/bin/env bash
# The CUDA paths on a machine with an NVIDIA GPU, in three stages (STAGES, default all three, so a
# machine with a per-command time limit can run them as separate calls):
#   build  gsplat's kernels, ahead (its first use compiles them, which takes minutes), timed;
#   test   the GPU tests: gsplat vs the CPU rasterizer, a 300-step fit on both backends within
#          0.5 dB, the CUDA learner;
#   fit    the full 3000-step gsplat fit of the bundle's living-room episode; its PSNR must be
#          within 0.5 dB of the CPU fit's CPU_PSNR (25.1781 dB for the bundle's episode,
#          docs/results.md; for another COLMAR_GPU_EPISODE set CPU_PSNR, or the fit is only reported).
# A failed kernel build stops the script (nothing after it can run). Results go to RESULTS (gpu.txt,
# build.txt, pytest.txt, reconstruct-gsplat.{json,err} and the fit's folder, psnr-difference.txt);
# the bundle's wheels to BUNDLE/site; gsplat's kernels to ~/.cache/torch_extensions.
#
# In COLMAR's own environment:  bash deploy/gpu_check.sh  (the fit stage needs an episode:
#   COLMAR_GPU_EPISODE=DIR, or the bundle below)
# On a GPU machine without COLMAR's environment or a package index (the lent device: its image has
# torch, numpy, scipy, pyyaml, pillow, rich, torchmetrics, pytest, not gsplat/trimesh/gymnasium/
# Open3D/Ray): make the bundle here with deploy/gpu_bundle.sh, carry device-bundle/, and run there
#   PY=python3 RESULTS=$OUT bash deploy/gpu_check.sh
# The bundle's wheels are installed to device-bundle/site (PYTHONPATH); tests that need Open3D are left out.
#
# nvcc: the machine's CUDA toolkit, or the PyPI wheels of torch's CUDA version (torch 2.15 is
# cu13.2: the `gpu` extra, which `make setup` installs on a machine with an NVIDIA driver and no
# toolkit; CUDA 13 wheels install under nvidia/cu13/). The major version must match torch's. No GPU
# is needed to build: STAGES=build on a CPU machine fills the extension cache (TORCH_EXTENSIONS_DIR).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
BUNDLE=$(realpath -m "${BUNDLE:-device-bundle}")
RESULTS=$(realpath -m "${RESULTS:-gpu-check-results}")
STAGES=${STAGES-build test fit}  # STAGES="" runs only the checks below
CPU_PSNR=${CPU_PSNR:-}
export TORCH_CUDA_ARCH_LIST=${TORCH_CUDA_ARCH_LIST:-9.0}  # H100/H200 (sm_90)
if [ -d "$BUNDLE/wheels" ]; then
  if ! "$PY" -c "import gsplat, trimesh, gymnasium" 2>/dev/null; then
    # A fresh install each run: a site/ left by an earlier bundle must not shadow this one's wheels.
    rm -rf "$BUNDLE/site"
    "$PY" -m pip install --quiet --no-index --no-deps --target "$BUNDLE/site" "$BUNDLE"/wheels/*.whl
    export PYTHONPATH="$BUNDLE/site${PYTHONPATH:+:$PYTHONPATH}"
  fi
  export COLMAR_LPIPS_WEIGHTS=${COLMAR_LPIPS_WEIGHTS:-$BUNDLE/alexnet.ckpt}
  if [ -z "${COLMAR_GPU_EPISODE:-}" ]; then
    export COLMAR_GPU_EPISODE="$BUNDLE/episode"
    CPU_PSNR=${CPU_PSNR:-25.1781}  # the CPU fit of this very episode (docs/results.md)
  fi
fi
if ! command -v nvcc >/dev/null; then
  # where torch's extension builder looks too: CUDA_HOME, /usr/local/cuda; then the PyPI wheels
  if [ -x "${CUDA_HOME:-/usr/local/cuda}/bin/nvcc" ]; then
    export CUDA_HOME=${CUDA_HOME:-/usr/local/cuda} PATH="${CUDA_HOME:-/usr/local/cuda}/bin:$PATH"
  else
    # CUDA_HOME, PATH and a libcudart.so link for the linker, as colmar itself sets them
    eval "$("$PY" -m colmar.splat.toolkit)"
  fi
fi
command -v nvcc >/dev/null || { echo "gpu_check: no nvcc; install a CUDA toolkit, or COLMAR_GPU=1 make setup (the gpu extra)" >&2; exit 2; }
# torch refuses to build extensions with an nvcc of another CUDA major version than its own: say so first
nvcc_cuda=$(nvcc --version | sed -n 's/.*release \([0-9][0-9.]*\),.*/\1/p')
torch_cuda=$("$PY" -c "import torch; print(torch.version.cuda or 'none')")
if [ "${nvcc_cuda%%.*}" != "${torch_cuda%%.*}" ]; then
  echo "gpu_check: nvcc ($(command -v nvcc)) is CUDA ${nvcc_cuda:-unknown}, torch is built for CUDA $torch_cuda;" \
    "the major versions must match (set CUDA_HOME to a matching toolkit)" >&2
  exit 2
fi
mkdir -p "$RESULTS"
status=0
if [[ " $STAGES " == *" build "* ]]; then
  # nvcc needs no GPU: the kernels can be built ahead on a machine without one
  { nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv 2>/dev/null || echo "no GPU (nvidia-smi)"; } \
    | tee "$RESULTS/gpu.txt"
  "$PY" -c "import torch; print('torch', torch.__version__, 'cuda', torch.version.cuda)" | tee -a "$RESULTS/gpu.txt"
  start=$(date +%s)
  # VERBOSE=1: gsplat prints the compiler's output, kept in build.txt when the build fails.
  VERBOSE=1 "$PY" -c "import gsplat.cuda._backend as b; assert b._C is not None, 'gsplat kernels did not build'" \
    2>&1 | tee "$RESULTS/build.txt"
  echo "gsplat kernels built in $(( $(date +%s) - start )) s" | tee -a "$RESULTS/gpu.txt"
fi
if [[ " $STAGES " == *" test "* ]]; then
  tests=(tests/test_splat_gpu.py)
  # The CUDA learner test imports gymnasium but not Open3D; the rest of the suite needs COLMAR's environment.
  "$PY" -c "import gymnasium" 2>/dev/null && tests+=("tests/test_ppo.py::test_learner_on_cuda_matches_cpu_and_checkpoints_to_cpu")
  "$PY" -m pytest -q -p no:cacheprovider "${tests[@]}" "$@" 2>&1 | tee "$RESULTS/pytest.txt" || status=1
fi
if [[ " $STAGES " == *" fit "* ]]; then
  if [ -z "${COLMAR_GPU_EPISODE:-}" ]; then
    echo "gpu_check: fit stage skipped: no episode (set COLMAR_GPU_EPISODE, or make the bundle)" >&2
    status=1
  elif "$PY" -m colmar reconstruct "$COLMAR_GPU_EPISODE" --out "$RESULTS/reconstruct-gsplat" --backend gsplat --json --overwrite \
      2> "$RESULTS/reconstruct-gsplat.err" | tail -1 > "$RESULTS/reconstruct-gsplat.json"; then
    cat "$RESULTS/reconstruct-gsplat.json"
    if [ -n "$CPU_PSNR" ]; then  # `not <`: a NaN PSNR fails too
      "$PY" -c "import json, sys; gpu = json.load(open(sys.argv[1]))['psnr']; cpu = float(sys.argv[2]); gpu = float('nan') if gpu is None else gpu
print(f'gsplat {gpu:.4f} dB, CPU {cpu:.4f} dB, difference {gpu - cpu:+.4f} dB (expected within 0.5)')
sys.exit(not abs(gpu - cpu) < 0.5)" "$RESULTS/reconstruct-gsplat.json" "$CPU_PSNR" | tee "$RESULTS/psnr-difference.txt" \
        || status=1
    else
      echo "gpu_check: no CPU_PSNR for $COLMAR_GPU_EPISODE: the fit is reported, not compared" >&2
    fi
  else
    tail -5 "$RESULTS/reconstruct-gsplat.err" >&2
    status=1
  fi
fi
exit $status
