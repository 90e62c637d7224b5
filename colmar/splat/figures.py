"""Figures of 3DGS fits (matplotlib only: a fit runs where Open3D does not, e.g. on a GPU machine)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def plot_psnr_by_distance(fits: dict[str, dict], out: str | Path, title: str) -> Path:
    """Each fit's held-out PSNR per test view against that view's distance to the closest episode
    camera (metrics.json `psnr_per_test_view`, `nearest_view_m_per_test_view`): how far from its
    cameras an episode's views still pin the scene down."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(6.4, 4.2))
    for label, fit in fits.items():
        psnr = np.array(fit["psnr_per_test_view"], dtype=float)  # JSON null (a perfect view) -> nan: not drawn
        distance = np.array(fit["nearest_view_m_per_test_view"], dtype=float)
        axis.scatter(distance, psnr, s=18, alpha=0.8,
                     label=f"{label}: mean {np.nanmean(psnr):.1f} dB at {np.mean(distance):.2f} m")
    axis.set_xlabel("test camera to the closest episode camera (m)")
    axis.set_ylabel("PSNR of the test view (dB)")
    axis.grid(alpha=0.3)
    axis.legend(fontsize=8)
    axis.set_title(title, fontsize=10)
    figure.tight_layout()
    out = Path(out)
    figure.savefig(out, dpi=110)
    plt.close(figure)
    return out


def error_colours(error: np.ndarray) -> np.ndarray:
    """(..., 3) floats in [0, 1] for mean absolute colour errors `error` (...) in [0, 1]: black at 0, red at
    0.25, yellow from 0.5 on (the test_errors figure's scale)."""
    scaled = np.clip(2.0 * error, 0.0, 1.0)
    return np.stack([np.clip(2 * scaled, 0, 1), np.clip(2 * scaled - 1, 0, 1), np.zeros_like(scaled)], axis=-1)


def plot_view_grid(tiles: np.ndarray, panel_titles: tuple[str, ...], labels: list[str], out: str | Path,
                   columns: int, error_scale: bool = False) -> Path:
    """Test-view tiles (V, H, P*W, 3) uint8, each P panels wide, in rows of `columns` views at their own
    pixel size: a title over each panel column (`panel_titles`, P of them), each tile's `labels[v]` in its
    corner, and with `error_scale` the colour scale of `error_colours` and the unseen-surface key below."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap, Normalize
    from matplotlib.patches import Patch

    count, height, width = tiles.shape[:3]
    columns = min(columns, count)
    padded = np.concatenate([tiles, np.zeros((-count % columns, *tiles.shape[1:]), np.uint8)])
    rows = len(padded) // columns
    grid = padded.reshape(rows, columns, height, width, 3).transpose(0, 2, 1, 3, 4).reshape(rows * height,
                                                                                         columns * width, 3)
    dpi, header, footer = 100, 22, 56 if error_scale else 0
    figure = plt.figure(figsize=(grid.shape[1] / dpi, (grid.shape[0] + header + footer) / dpi), dpi=dpi)
    total = grid.shape[0] + header + footer
    axis = figure.add_axes((0, footer / total, 1, grid.shape[0] / total))
    axis.imshow(grid, interpolation="nearest")
    axis.set_axis_off()
    panel_width = width / len(panel_titles)
    for column in range(columns * len(panel_titles)):
        figure.text((column + 0.5) * panel_width / grid.shape[1], 1 - 0.5 * header / total,
                    panel_titles[column % len(panel_titles)], ha="center", va="center", fontsize=8)
    for index, label in enumerate(labels):
        axis.text((index % columns) * width + 3, (index // columns) * height + 3, label, ha="left", va="top",
                  fontsize=6, color="white", bbox=dict(facecolor="black", alpha=0.5, pad=1, linewidth=0))
    if error_scale:
        scale = figure.add_axes((0.08, 0.62 * footer / total, 0.45, 0.18 * footer / total))
        colours = ListedColormap(error_colours(np.linspace(0.0, 0.5, 256)))
        bar = figure.colorbar(plt.cm.ScalarMappable(Normalize(0.0, 0.5), colours), cax=scale, orientation="horizontal")
        bar.set_ticks([0.0, 0.125, 0.25, 0.375, 0.5], labels=["0", "0.125", "0.25", "0.375", "≥ 0.5"])
        bar.ax.tick_params(labelsize=6)
        bar.set_label("mean absolute colour error (RGB in [0, 1])", fontsize=7, labelpad=1)
        figure.legend(handles=[Patch(color="blue", label="surface no episode view saw")], fontsize=7,
                      loc="center", bbox_to_anchor=(0.75, 0.7 * footer / total), frameon=False)
    out = Path(out)
    figure.savefig(out, dpi=dpi)
    plt.close(figure)
    return out
