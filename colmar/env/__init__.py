"""The multi-agent reconstruction environment."""

from colmar.env.config import EnvConfig
from colmar.env.reconstruction import ReconstructionEnv

__all__ = ["EnvConfig", "ReconstructionEnv"]
