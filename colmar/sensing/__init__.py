"""Rendering the ground-truth mesh at agent poses (depth and RGB)."""

from colmar.sensing.renderer import MeshRenderer

__all__ = ["MeshRenderer"]
