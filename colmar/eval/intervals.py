"""95 % bootstrap confidence intervals of an evaluation's scores, by rliable (Agarwal et al. 2021): the mean
and the interquartile mean (IQM) per method x N x T, whether two methods' intervals separate, and the interval
of their paired difference (every method of an evaluation runs the same scene x seed episodes from the same
start poses, so the per-episode difference removes what the scenes share: a paired test).

Scores form a [seeds, scenes] matrix per method. The bootstrap resamples the seeds within each scene
(rliable's stratified bootstrap) and the scenes too (`task_bootstrap`): held-out scenes are themselves a
sample of the scenes a policy will meet, so their spread belongs in the interval. A fixed seed keeps the
files of the same evaluation byte-identical."""

from __future__ import annotations

import warnings
from typing import Sequence

import numpy as np

from colmar.baselines import method_label
from colmar.errors import ColmarError

BOOTSTRAP_REPS = 2000
CONFIDENCE = 0.95

# The direction in which a metric is better; claims and separations read it.
HIGHER_IS_BETTER = {"coverage": True, "coverage_all": True, "accuracy": True, "chamfer_cm": False,
                    "collision_rate": False, "coverage_auc": True}


def score_matrix(rows: Sequence[dict], metric: str, scenes: Sequence[str] | None = None) -> np.ndarray:
    """[seeds, scenes] of one method x N x T's rows (scenes in `scenes`' order, or as first met); every scene
    must have the same seeds."""
    scenes = list(scenes) if scenes is not None else list(dict.fromkeys(row["scene"] for row in rows))
    seeds = sorted({row["seed"] for row in rows})
    by_key = {(row["scene"], row["seed"]): float(row[metric]) for row in rows}
    missing = [(scene, seed) for scene in scenes for seed in seeds if (scene, seed) not in by_key]
    if missing:
        raise ColmarError(f"intervals need every scene x seed episode; missing {missing[:3]}")
    return np.array([[by_key[(scene, seed)] for scene in scenes] for seed in seeds])


def _seeded_interval_estimates(library, metrics, scores: np.ndarray, reps: int):
    """rliable's estimates, the same for the same scores: its StratifiedBootstrap draws its indices from
    numpy's global generator (rliable 1.2.0 `update_indices`), whatever random_state says, so that generator
    is seeded here and given back its state afterwards."""
    def mean_and_iqm(values: np.ndarray) -> np.ndarray:  # called once per bootstrap replicate
        return np.array([metrics.aggregate_mean(values), metrics.aggregate_iqm(values)])

    saved = np.random.get_state()
    np.random.seed(0)
    try:
        with warnings.catch_warnings():  # arch deprecates the RandomState that rliable hands it
            warnings.simplefilter("ignore", FutureWarning)
            return library.get_interval_estimates(
                {"scores": scores}, mean_and_iqm, reps=reps, task_bootstrap=scores.shape[1] > 1,
                confidence_interval_size=CONFIDENCE, random_state=np.random.RandomState(0))
    finally:
        np.random.set_state(saved)


def interval_estimates(rows: Sequence[dict], methods: Sequence[str], metric: str = "coverage",
                       reps: int = BOOTSTRAP_REPS) -> list[dict]:
    """Per (method, N, T), methods in the given order: mean and IQM of `metric` with their 95 % intervals."""
    from rliable import library, metrics

    groups: dict[tuple, list[dict]] = {}
    for row in rows:
        groups.setdefault((row["method"], row["agents"], row["budget"]), []).append(row)
    estimates = []
    for key in sorted(groups, key=lambda k: (methods.index(k[0]), k[1], k[2])):
        scores = score_matrix(groups[key], metric)
        point, interval = _seeded_interval_estimates(library, metrics, scores, reps)
        (mean, iqm), ((mean_low, iqm_low), (mean_high, iqm_high)) = point["scores"], interval["scores"]
        estimates.append({"method": key[0], "label": method_label(key[0]), "agents": key[1], "budget": key[2],
                          "metric": metric, "episodes": int(scores.size),
                          **{name: round(float(value), 4) for name, value in (
                              ("mean", mean), ("mean_low", mean_low), ("mean_high", mean_high),
                              ("iqm", iqm), ("iqm_low", iqm_low), ("iqm_high", iqm_high))}})
    return estimates


def paired_difference(first_rows: Sequence[dict], second_rows: Sequence[dict], metric: str = "coverage",
                      reps: int = BOOTSTRAP_REPS) -> dict:
    """The mean over episodes of `first` minus `second` on the same episode (scene, seed), with its 95 %
    interval by the same bootstrap as the methods' own; both must have run the same episodes."""
    from rliable import library, metrics

    episodes = {(row["scene"], row["seed"]) for row in first_rows}
    if episodes != {(row["scene"], row["seed"]) for row in second_rows}:
        raise ColmarError("a paired difference needs the two methods on the same scene x seed episodes")
    scenes = list(dict.fromkeys(row["scene"] for row in first_rows))
    scores = score_matrix(first_rows, metric, scenes) - score_matrix(second_rows, metric, scenes)
    point, interval = _seeded_interval_estimates(library, metrics, scores, reps)
    return {"metric": metric, "episodes": int(scores.size), "mean": round(float(point["scores"][0]), 4),
            "mean_low": round(float(interval["scores"][0][0]), 4),
            "mean_high": round(float(interval["scores"][1][0]), 4)}


def difference_verdict(difference: dict) -> str:
    """'better', 'worse' or 'overlap': whether a paired difference's 95 % interval lies above 0, below it or
    holds it, in the metric's own direction; one episode has no interval."""
    if difference["episodes"] < 2 or difference["mean_low"] <= 0 <= difference["mean_high"]:
        return "overlap"
    return "better" if (difference["mean_low"] > 0) == HIGHER_IS_BETTER[difference["metric"]] else "worse"


def separation(first: dict, second: dict) -> str:
    """'better', 'worse' or 'overlap': where `first`'s 95 % interval of the mean lies against `second`'s,
    in the metric's own direction. Only separate intervals count as a difference, and one episode has no
    interval (its bootstrap is the episode itself)."""
    if min(first["episodes"], second["episodes"]) < 2:
        return "overlap"
    if first["mean_low"] > second["mean_high"]:
        above = True
    elif first["mean_high"] < second["mean_low"]:
        above = False
    else:
        return "overlap"
    return "better" if above == HIGHER_IS_BETTER[first["metric"]] else "worse"


def metric_digits(metric: str) -> int:
    """Decimals a metric is written with: rates are fractions, the rest percentages or centimetres."""
    return 3 if metric == "collision_rate" else 1


def interval_text(estimate: dict, statistic: str = "mean") -> str:
    digits = metric_digits(estimate["metric"])
    return (f"{estimate[statistic]:.{digits}f} [{estimate[f'{statistic}_low']:.{digits}f}, "
            f"{estimate[f'{statistic}_high']:.{digits}f}]")
