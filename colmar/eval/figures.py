"""Evaluation figures: an episode's occupancy-map progress at fixed steps and per-agent top-down
trajectories; the 3DGS comparison of methods (PSNR, and where their colour error lies).

Map colours follow the paper: red occupied, light blue free, green frontier, white unknown;
each agent's trajectory in its own colour, its current position as a dot.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from colmar.baselines import method_label
from colmar.eval.plan import method_file_name
from colmar.eval.statistics import curve_bands
from colmar.mapping.occupancy import TOP_COLOURS

PROGRESS_STEPS = (10, 100, 200)


class EpisodeMaps:
    """Collects the team's top-down map at chosen steps and every agent's positions."""

    def __init__(self, steps=PROGRESS_STEPS):
        self.steps = tuple(steps)
        self.snapshots: dict[int, np.ndarray] = {}
        self.positions: list[np.ndarray] = []

    def record(self, env, actions: dict | None = None) -> None:
        self.positions.append(env.poses[:, :2].copy())
        if env.step_count in self.steps or not env.agents:  # the last step too, if the budget is shorter
            self.snapshots[env.step_count] = env.team_map.top_down()


def _extent(grid) -> list[float]:
    return [grid.origin[0], grid.origin[0] + grid.shape[0] * grid.cell_size,
            grid.origin[1], grid.origin[1] + grid.shape[1] * grid.cell_size]


def _draw_map(axis, top: np.ndarray, grid) -> None:
    from matplotlib.colors import ListedColormap

    palette = ListedColormap(TOP_COLOURS / 255.0)
    axis.imshow(top.T, origin="lower", extent=_extent(grid), cmap=palette, vmin=0, vmax=3, interpolation="nearest")
    axis.set_xlabel("x (m)")
    axis.set_ylabel("y (m)")


def _draw_trajectories(axis, positions: np.ndarray) -> None:
    for agent in range(positions.shape[1]):
        line, = axis.plot(positions[:, agent, 0], positions[:, agent, 1], lw=1.2, label=f"agent {agent}")
        axis.plot(*positions[-1, agent], "o", color=line.get_color(), ms=5)


def plot_episode_maps(maps: EpisodeMaps, grid, out_dir: str | Path, title: str) -> list[Path]:
    """map_progress.png (one panel per recorded step) and trajectories.png; returns the paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    positions = np.stack(maps.positions)  # (steps + 1, N, 2), index 0 = start
    steps = sorted(maps.snapshots)
    figure, axes = plt.subplots(1, len(steps), figsize=(4.5 * len(steps), 4.2), squeeze=False)
    for axis, step in zip(axes[0], steps):
        _draw_map(axis, maps.snapshots[step], grid)
        _draw_trajectories(axis, positions[:step + 1])
        axis.set_title(f"step {step}")
    figure.suptitle(f"{title}: team occupancy map (red occupied, blue free, green frontier, white unknown)")
    figure.tight_layout()
    progress = out_dir / "map_progress.png"
    figure.savefig(progress, dpi=110, bbox_inches="tight")  # the long title and the y label stay whole
    plt.close(figure)

    figure, axis = plt.subplots(figsize=(5.5, 5))
    _draw_map(axis, maps.snapshots[steps[-1]], grid)
    _draw_trajectories(axis, positions)
    axis.legend(fontsize=8, loc="upper right")
    axis.set_title(f"{title}: trajectories over {len(positions) - 1} steps")
    figure.tight_layout()
    trajectories = out_dir / "trajectories.png"
    figure.savefig(trajectories, dpi=110)
    plt.close(figure)
    return [progress, trajectories]


# metrics.json "error_shares" classes, bottom to top of a stacked bar.
ERROR_CLASSES = {"observed": "surfaces the team saw", "unseen_surface": "surfaces no view saw",
                 "no_surface": "no surface (windows, beyond range)"}


def plot_photometric(fits: dict[str, dict], out: str | Path, title: str) -> Path:
    """One PNG comparing 3DGS fits of several methods (label -> its reconstruct metrics.json): PSNR
    on the held-out test views, all pixels and observed pixels (and, where every fit scored it, the
    team's TSDF mesh on all pixels); and the mean squared colour error, each bar split by where the
    error lies (error_shares): a height is the total error, so the split says whether a method lost
    to what it never saw or to how its views fit."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = list(fits)
    x = np.arange(len(labels))
    figure, (left, right) = plt.subplots(1, 2, figsize=(max(8.0, 3.0 + 2.2 * len(labels)), 4.0))
    highest = 0.0
    bars = [("psnr", "3DGS, all pixels"), ("psnr_observed", "3DGS, observed pixels")]
    if all("tsdf_mesh_psnr" in fit for fit in fits.values()):
        bars.append(("tsdf_mesh_psnr", "the team's TSDF mesh, all pixels"))
    width = 0.8 / len(bars)
    for index, (key, name) in enumerate(bars):
        values = np.array([fits[label][key] for label in labels], dtype=float)  # JSON null -> nan
        finite = np.isfinite(values)  # a perfect fit is inf dB, nothing observed nan: a label, no bar
        offset = (index - (len(bars) - 1) / 2) * width
        drawn = left.bar(x + offset, np.where(finite, values, 0.0), width, label=name)
        left.bar_label(drawn, [f"{value:.1f}" if ok else ("inf" if value > 0 else "n/a")
                               for value, ok in zip(values, finite)], fontsize=8)
        highest = max([highest, *values[finite]])
    left.set_ylabel("PSNR on held-out test views (dB)")
    left.set_ylim(0, (1.15 + 0.13 * len(bars)) * highest or 1.0)  # room for the legend above the bars
    left.legend(loc="upper center", fontsize=8)
    # All test views have the same pixel count, so the mean of their MSEs is the error per pixel.
    # A per-view PSNR is null in JSON only for a perfect view (inf dB): no error.
    mse = np.array([np.mean(10.0 ** (-np.nan_to_num(np.array(fits[label]["psnr_per_test_view"], dtype=float),
                                                    nan=np.inf) / 10.0)) for label in labels])
    bottom = np.zeros(len(labels))
    for key, name in ERROR_CLASSES.items():
        # A share is nan where a fit has no error at all: nothing to stack.
        part = np.nan_to_num(mse * np.array([fits[label]["error_shares"]["squared_error"][key] for label in labels],
                                            dtype=float))
        right.bar(x, part, 0.6, bottom=bottom, label=name)
        bottom += part
    right.set_ylabel("mean squared colour error per pixel")
    right.set_ylim(0, 1.45 * bottom.max() or 1.0)
    right.legend(loc="upper center", fontsize=8)
    for axis in (left, right):
        axis.set_xticks(x, labels)
        axis.set_xlim(-0.8, len(labels) - 0.2)  # a single method's bars do not fill the panel
    figure.suptitle(title)
    figure.tight_layout()
    out = Path(out)
    figure.savefig(out, dpi=110)
    plt.close(figure)
    return out


def plot_curves(curves: list[dict], methods: Sequence[str], out_dir: Path) -> list[Path]:
    """coverage_<method>.png (its curve per N x T) and coverage_N<N>_T<T>.png (every method's), with 95 % bands."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    bands = curve_bands(curves)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []

    def figure(name: str, title: str, lines: list[tuple[tuple, str]]) -> None:
        fig, ax = plt.subplots(figsize=(6, 4))
        for key, label in lines:
            mean, half, count = bands[key]
            steps = np.arange(1, len(mean) + 1)
            line, = ax.plot(steps, mean, label=f"{label} (n={count})")
            ax.fill_between(steps, mean - half, mean + half, alpha=0.2, color=line.get_color())
        ax.set(title=title, xlabel="step", ylabel="coverage % (observable)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out_dir / name, dpi=120)
        plt.close(fig)
        written.append(out_dir / name)

    for method in methods:
        keys = sorted(k for k in bands if k[0] == method)
        if keys:
            figure(f"coverage_{method_file_name(method)}.png", f"{method_label(method)}: coverage vs step",
                   [(key, f"N={key[1]}, T={key[2]}") for key in keys])
    for agents, budget in sorted({(k[1], k[2]) for k in bands}):
        figure(f"coverage_N{agents}_T{budget}.png", f"coverage vs step, N={agents}, T={budget} (95 % CI)",
               [((method, agents, budget), method_label(method)) for method in methods
                if (method, agents, budget) in bands])
    return written
