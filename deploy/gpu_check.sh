#!/usr/bin/env bash
# The CUDA paths on a machine with an NVIDIA GPU: build gsplat's kernels ahead (its first use
# compiles them, which takes minutes), then run the GPU tests (gsplat vs the CPU rasterizer, the
# CUDA learner). nvcc: the machine's CUDA toolkit, or the PyPI wheels of torch's CUDA version
# (torch 2.15 is cu13.2: pip install "nvidia-cuda-nvcc==13.2.*", which pulls nvidia-nvvm and
# nvidia-cuda-crt; CUDA 13 wheels install under nvidia/cu13/). The major version must match torch's.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
export TORCH_CUDA_ARCH_LIST=${TORCH_CUDA_ARCH_LIST:-9.0}  # H100/H200 (sm_90)
if ! command -v nvcc >/dev/null; then
  wheel_cuda=$("$PY" -c "import nvidia, pathlib; print(next((str(p / 'cu13') for p in map(pathlib.Path, nvidia.__path__) if (p / 'cu13/bin/nvcc').exists()), ''))")
  [ -n "$wheel_cuda" ] && export CUDA_HOME="$wheel_cuda" PATH="$wheel_cuda/bin:$PATH"
fi
command -v nvcc >/dev/null || { echo "gpu_check: no nvcc; install a CUDA toolkit or pip install \"nvidia-cuda-nvcc==13.2.*\"" >&2; exit 2; }
time "$PY" -c "import gsplat.cuda._backend as b; assert b._C is not None, 'gsplat kernels did not build'"
"$PY" -m pytest -q tests/test_splat_gpu.py "tests/test_ppo.py::test_learner_on_cuda_matches_cpu_and_checkpoints_to_cpu" "$@"
