#!/usr/bin/env bash
# The CUDA paths on a machine with an NVIDIA GPU: build gsplat's kernels ahead (its first use
# compiles them, which takes minutes), run the GPU tests (gsplat vs the CPU rasterizer, a fit on
# both backends, the CUDA learner), then the full 3000-step gsplat fit of the bundle's episode,
# whose JSON line is compared with the CPU fit's 25.18 dB (docs/results.md).
#
# In COLMAR's own environment:  bash deploy/gpu_check.sh
# On a machine with torch but nothing else (the lent device, no package index): make the bundle
# here with deploy/gpu_bundle.sh, carry device-bundle/, and run there
#   PY=python3 RESULTS=$OUT bash deploy/gpu_check.sh
# The bundle's wheels go to device-bundle/site (PYTHONPATH); tests that need Open3D are left out.
#
# nvcc: the machine's CUDA toolkit, or the PyPI wheels of torch's CUDA version (torch 2.15 is
# cu13.2: pip install "nvidia-cuda-nvcc==13.2.*", which pulls nvidia-nvvm and nvidia-cuda-crt;
# CUDA 13 wheels install under nvidia/cu13/). The major version must match torch's.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
BUNDLE=${BUNDLE:-device-bundle}
RESULTS=${RESULTS:-gpu-check-results}
export TORCH_CUDA_ARCH_LIST=${TORCH_CUDA_ARCH_LIST:-9.0}  # H100/H200 (sm_90)
if [ -d "$BUNDLE/wheels" ]; then
  if ! "$PY" -c "import gsplat" 2>/dev/null; then
    [ -d "$BUNDLE/site" ] || "$PY" -m pip install --quiet --no-index --no-deps --target "$BUNDLE/site" "$BUNDLE"/wheels/*.whl
    export PYTHONPATH="$PWD/$BUNDLE/site${PYTHONPATH:+:$PYTHONPATH}"
  fi
  export COLMAR_LPIPS_WEIGHTS=${COLMAR_LPIPS_WEIGHTS:-$PWD/$BUNDLE/alexnet.ckpt}
  export COLMAR_GPU_EPISODE=${COLMAR_GPU_EPISODE:-$PWD/$BUNDLE/episode}
fi
if ! command -v nvcc >/dev/null; then
  wheel_cuda=$("$PY" -c "import nvidia, pathlib; print(next((str(p / 'cu13') for p in map(pathlib.Path, nvidia.__path__) if (p / 'cu13/bin/nvcc').exists()), ''))" 2>/dev/null || true)
  [ -n "$wheel_cuda" ] && export CUDA_HOME="$wheel_cuda" PATH="$wheel_cuda/bin:$PATH"
fi
command -v nvcc >/dev/null || { echo "gpu_check: no nvcc; install a CUDA toolkit or pip install \"nvidia-cuda-nvcc==13.2.*\"" >&2; exit 2; }
mkdir -p "$RESULTS"
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv | tee "$RESULTS/gpu.txt"
"$PY" -c "import torch; print('torch', torch.__version__, 'cuda', torch.version.cuda)" | tee -a "$RESULTS/gpu.txt"
start=$(date +%s)
"$PY" -c "import gsplat.cuda._backend as b; assert b._C is not None, 'gsplat kernels did not build'"
echo "gsplat kernels built in $(( $(date +%s) - start )) s" | tee -a "$RESULTS/gpu.txt"
tests=(tests/test_splat_gpu.py)
# The CUDA learner test imports gymnasium but not Open3D; the rest of the suite needs COLMAR's environment.
"$PY" -c "import gymnasium" 2>/dev/null && tests+=("tests/test_ppo.py::test_learner_on_cuda_matches_cpu_and_checkpoints_to_cpu")
status=0
"$PY" -m pytest -q -p no:cacheprovider "${tests[@]}" "$@" 2>&1 | tee "$RESULTS/pytest.txt" || status=1
if [ -n "${COLMAR_GPU_EPISODE:-}" ]; then
  "$PY" -m colmar reconstruct "$COLMAR_GPU_EPISODE" --out "$RESULTS/reconstruct-gsplat" --backend gsplat --json \
    | tail -1 | tee "$RESULTS/reconstruct-gsplat.json" || status=1
fi
exit $status
