"""The multi-agent reconstruction environment.

`ReconstructionEnv` loads on first use (PEP 562): `colmar.env.config`, which every config imports, must not
load Open3D, or a rollout worker would load it before it claims its core (cluster/worker.py)."""

from colmar.env.config import EnvConfig

__all__ = ["EnvConfig", "ReconstructionEnv"]


def __getattr__(name: str):
    if name == "ReconstructionEnv":
        from colmar.env.reconstruction import ReconstructionEnv

        return ReconstructionEnv
    raise AttributeError(f"module 'colmar.env' has no attribute {name!r}")
