"""Figures: the paper's training-dynamics figure from a run's metrics.jsonl (or several runs' overlaid)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from colmar.errors import ColmarError

PANELS = (("entropy", "policy entropy"), ("episode_reward_mean", "mean episode reward"),
          ("frontier_ratio_mean", "mean frontier ratio"), ("map_quality_mean", "mean map quality (coverage %)"))
# Drawn too when the run had a teacher (teacher.method != none).
TEACHER_PANELS = (("teacher_prob", "policy's probability of the teacher's action"),
                  ("distill_weight", "distillation weight"))
# Drawn too when the run's actions were goals (policy.actions: frontier-goals).
GOAL_PANELS = (("goal_own_choice_rate", "share of decisions taking the planner's goal"),)


def read_metrics(run_dir: str | Path) -> list[dict]:
    path = Path(run_dir) / "metrics.jsonl"
    if not path.is_file():
        raise ColmarError(f"{path}: no metrics log (is {run_dir} a run directory?)")
    rows = []
    for number, line in enumerate(path.read_text().splitlines(), 1):
        if line.strip():
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError:
                raise ColmarError(f"{path}:{number}: not a JSON line") from None
    if not rows:
        raise ColmarError(f"{path}: empty; train at least one iteration first")
    return rows


def running_mean(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over up to `window` finite values (NaN-aware)."""
    out = np.full(len(values), np.nan)
    for i in range(len(values)):
        recent = values[max(0, i - window + 1):i + 1]
        recent = recent[np.isfinite(recent)]
        if len(recent):
            out[i] = recent.mean()
    return out


def plot_training(run_dirs: str | Path | list[str | Path], out: str | Path | None = None, window: int = 10) -> Path:
    """The training-dynamics figure of one run (each update in grey, its running mean), or of several runs
    overlaid (each run's running mean in its own colour, labelled by its folder's name): e.g. a recipe change
    against its control on the same seed. `out` defaults to the (first) run's figures/training_dynamics.png."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run_dirs = [run_dirs] if isinstance(run_dirs, (str, Path)) else list(run_dirs)
    runs = [(Path(run_dir), read_metrics(run_dir)) for run_dir in run_dirs]
    every = [row for _, rows in runs for row in rows]
    panels = PANELS + (TEACHER_PANELS if any("teacher_prob" in row for row in every) else ()) + \
        (GOAL_PANELS if any("goal_own_choice_rate" in row for row in every) else ())
    figure, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.4))
    for axis, (key, title) in zip(axes, panels):
        for index, (run_dir, rows) in enumerate(runs):
            iterations = np.array([row["iteration"] for row in rows])
            values = np.array([np.nan if row.get(key) is None else row[key] for row in rows], dtype=float)
            if len(runs) == 1:
                axis.plot(iterations, values, color="0.7", lw=1, label="per update")
                label = f"running mean ({window})"
            else:
                label = f"{run_dir.name} (running mean, {window})"
            axis.plot(iterations, running_mean(values, window), color=f"C{index}", lw=2, label=label)
        axis.set_title(title)
        axis.set_xlabel("PPO update")
        axis.ticklabel_format(axis="y", useOffset=False)  # an offset text ("+1.2") would sit on the title
        axis.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    figure.tight_layout()
    out = Path(out) if out else runs[0][0] / "figures" / "training_dynamics.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out, dpi=120)
    plt.close(figure)
    return out
