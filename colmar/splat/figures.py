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
