#!/usr/bin/env bash
# The CUDA paths on a machine with an NVIDIA GPU: build gsplat's kernels ahead (its first use
# compiles them, which takes minutes), then run the GPU tests (gsplat vs the CPU rasterizer, the
# CUDA learner). nvcc comes as a PyPI wheel: pip install nvidia-cuda-nvcc-cu12 (in .venv).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
export TORCH_CUDA_ARCH_LIST=${TORCH_CUDA_ARCH_LIST:-9.0}  # H100/H200 (sm_90)
nvcc_dir=$("$PY" - <<'PYCODE'
import importlib.util, pathlib
spec = importlib.util.find_spec("nvidia.cuda_nvcc")
print(pathlib.Path(spec.submodule_search_locations[0]) if spec else "")
PYCODE
)
if [ -n "$nvcc_dir" ]; then
  export CUDA_HOME="$nvcc_dir" PATH="$nvcc_dir/bin:$PATH"
fi
command -v nvcc >/dev/null || { echo "gpu_check: no nvcc; pip install nvidia-cuda-nvcc-cu12" >&2; exit 2; }
time "$PY" -c "import gsplat.cuda._backend as b; assert b._C is not None, 'gsplat kernels did not build'"
"$PY" -m pytest -q tests/test_splat_gpu.py "tests/test_ppo.py::test_learner_on_cuda_matches_cpu_and_checkpoints_to_cpu" "$@"
