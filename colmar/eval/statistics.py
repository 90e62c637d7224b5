"""The statistics of an evaluation: mean and standard error per method x N x T over scenes x seeds, and
the coverage-vs-step curves' means with 95 % bands."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from colmar.baselines import method_label


METRICS = ("coverage", "coverage_all", "accuracy", "chamfer_cm", "collision_rate", "coverage_auc", "steps")


def summarise(rows: list[dict], methods: Sequence[str]) -> list[dict]:
    """Mean and standard error of every metric per (method, N, T), over scenes x seeds; methods in given order."""
    groups: dict[tuple, list[dict]] = {}
    for row in rows:
        groups.setdefault((row["method"], row["agents"], row["budget"]), []).append(row)
    summary = []
    for key in sorted(groups, key=lambda k: (methods.index(k[0]), k[1], k[2])):
        members = groups[key]
        entry = {"method": key[0], "label": method_label(key[0]), "agents": key[1], "budget": key[2],
                 "episodes": len(members)}
        for metric in METRICS:
            values = np.array([float(r[metric]) for r in members])
            se = float(values.std(ddof=1) / np.sqrt(len(values))) if len(values) > 1 else 0.0
            entry[f"{metric}_mean"] = round(float(values.mean()), 4)
            entry[f"{metric}_se"] = round(se, 4)
        summary.append(entry)
    return summary


def summary_columns() -> list[str]:
    return ["method", "label", "agents", "budget", "episodes"] + \
        [f"{metric}_{stat}" for metric in METRICS for stat in ("mean", "se")]


def _padded(curve: list, length: int) -> np.ndarray:
    """An episode that ended early (no frontier left) keeps its final coverage to the budget."""
    values = np.asarray(curve, dtype=np.float64)
    if len(values) == 0:
        return np.zeros(length)
    return np.concatenate([values, np.full(max(0, length - len(values)), values[-1])])[:length]


def curve_bands(curves: list[dict]) -> dict[tuple, tuple[np.ndarray, np.ndarray, int]]:
    """(method, N, T) -> (mean coverage per step, 95 % half-width, episodes)."""
    groups: dict[tuple, list[np.ndarray]] = {}
    for entry in curves:
        key = (entry["method"], entry["agents"], entry["budget"])
        groups.setdefault(key, []).append(_padded(entry["coverage_curve"], entry["budget"]))
    bands = {}
    for key, members in groups.items():
        stacked = np.stack(members)
        se = stacked.std(axis=0, ddof=1) / np.sqrt(len(stacked)) if len(stacked) > 1 else np.zeros(stacked.shape[1])
        bands[key] = (stacked.mean(axis=0), 1.96 * se, len(stacked))
    return bands
