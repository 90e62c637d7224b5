"""Metrics of DESIGN.md (percentages 0-100, every distance with a named direction)."""

from colmar.metrics.reconstruction import (
    DEFAULT_TAU,
    CoverageTracker,
    accuracy_percent,
    chamfer_cm,
    collision_rate,
    coverage_curve_auc,
    observable_mask,
    observable_poses,
    reconstruction_metrics,
)

__all__ = [
    "DEFAULT_TAU",
    "CoverageTracker",
    "accuracy_percent",
    "chamfer_cm",
    "collision_rate",
    "coverage_curve_auc",
    "observable_mask",
    "observable_poses",
    "reconstruction_metrics",
]
