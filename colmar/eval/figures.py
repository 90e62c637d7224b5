"""Episode figures: occupancy-map progress at fixed steps and per-agent top-down trajectories.

Colours follow the paper: red occupied, light blue free, green frontier, white unknown;
each agent's trajectory in its own colour, its current position as a dot.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from colmar.mapping.occupancy import TOP_FREE, TOP_FRONTIER, TOP_OCCUPIED, TOP_UNKNOWN

PROGRESS_STEPS = (10, 100, 200)
_MAP_COLOURS = {TOP_UNKNOWN: (1.0, 1.0, 1.0), TOP_FREE: (0.68, 0.85, 0.95), TOP_FRONTIER: (0.1, 0.7, 0.2),
                TOP_OCCUPIED: (0.85, 0.1, 0.1)}


class EpisodeMaps:
    """Collects the team's top-down map at chosen steps and every agent's positions."""

    def __init__(self, steps=PROGRESS_STEPS):
        self.steps = tuple(steps)
        self.snapshots: dict[int, np.ndarray] = {}
        self.positions: list[np.ndarray] = []

    def record(self, env) -> None:
        self.positions.append(env.poses[:, :2].copy())
        if env.step_count in self.steps or not env.agents:  # the last step too, if the budget is shorter
            self.snapshots[env.step_count] = env.team_map.top_down()


def _extent(grid) -> list[float]:
    return [grid.origin[0], grid.origin[0] + grid.shape[0] * grid.cell_size,
            grid.origin[1], grid.origin[1] + grid.shape[1] * grid.cell_size]


def _draw_map(axis, top: np.ndarray, grid) -> None:
    from matplotlib.colors import ListedColormap

    palette = ListedColormap([_MAP_COLOURS[code] for code in (TOP_UNKNOWN, TOP_FREE, TOP_FRONTIER, TOP_OCCUPIED)])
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
    figure.savefig(progress, dpi=110)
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
