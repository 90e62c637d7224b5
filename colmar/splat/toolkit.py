"""CUDA's compiler for gsplat's kernels when it comes as PyPI wheels (the `gpu` extra).

gsplat builds its kernels on first use and, even once they are built, loads them only where torch
finds a CUDA toolkit: CUDA_HOME or CUDA_PATH, nvcc on PATH, or /usr/local/cuda. The CUDA 13
wheels put nvcc under site-packages/nvidia/cu13/bin, where torch looks for none of these, and ship
libcudart.so.13 without the libcudart.so that torch's `-lcudart` links against. `use_wheel_toolkit`
points the process at the wheels' toolkit; `python -m colmar.splat.toolkit` prints the same as
shell exports (deploy/gpu_check.sh).
"""

from __future__ import annotations

import os
import shlex
import shutil
from pathlib import Path

SYSTEM_CUDA_HOME = Path("/usr/local/cuda")


def toolkit_found() -> bool:
    """Whether torch's extension builder finds a CUDA toolkit with an nvcc by itself: the folder it
    picks (CUDA_HOME, CUDA_PATH, nvcc on PATH, /usr/local/cuda, in that order) holds bin/nvcc. A
    runtime-only /usr/local/cuda (libraries, no compiler) does not count."""
    if shutil.which("nvcc"):
        return True
    home = os.environ.get("CUDA_HOME") or os.environ.get("CUDA_PATH") or SYSTEM_CUDA_HOME
    return (Path(home) / "bin" / "nvcc").is_file()


def wheel_cuda_home() -> Path | None:
    """site-packages/nvidia/cu13 where the nvidia-cuda-nvcc wheel put nvcc, else None."""
    try:
        import nvidia
    except ImportError:
        return None
    for root in map(Path, nvidia.__path__):
        if (root / "cu13" / "bin" / "nvcc").is_file():
            return root / "cu13"
    return None


def _cudart_link_folder(home: Path) -> Path | None:
    """A folder holding libcudart.so -> the wheel's libcudart.so.13 (for the linker only); None where
    the cache is not writable (kernels built before still load; a new build then fails to link)."""
    from colmar.scenes.cache import cache_dir

    folder = cache_dir() / "cudart-link"
    link, target = folder / "libcudart.so", home / "lib" / "libcudart.so.13"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        if not (link.is_symlink() and Path(os.readlink(link)) == target):
            temporary = folder / f".libcudart.so.{os.getpid()}"
            temporary.unlink(missing_ok=True)
            temporary.symlink_to(target)
            temporary.replace(link)  # atomic: concurrent processes never see a missing link
    except OSError:
        return None
    return folder


def use_wheel_toolkit() -> dict[str, str]:
    """Where torch finds no toolkit and the wheels hold one, set CUDA_HOME, PATH and LIBRARY_PATH
    for it in this process (and its children: gsplat's build); returns what it set."""
    if toolkit_found():
        return {}
    home = wheel_cuda_home()
    if home is None:
        return {}
    changes = {"CUDA_HOME": str(home), "PATH": f"{home / 'bin'}{os.pathsep}{os.environ.get('PATH', '')}"}
    link_folder = _cudart_link_folder(home)
    if link_folder is not None:
        library_path = os.environ.get("LIBRARY_PATH")
        changes["LIBRARY_PATH"] = str(link_folder) + (f"{os.pathsep}{library_path}" if library_path else "")
    os.environ.update(changes)
    return changes


if __name__ == "__main__":
    for name, value in use_wheel_toolkit().items():
        print(f"export {name}={shlex.quote(value)}")
