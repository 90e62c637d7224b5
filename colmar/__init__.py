"""COLMAR: cooperative multi-agent active 3D reconstruction."""

__version__ = "0.1.0"
