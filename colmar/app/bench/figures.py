"""The benchmarks' figures: where one agent-step's time goes (`bench rollout`), how a 3DGS fit scales with
the scene (`bench splat-scaling`), what each of gsplat's reference settings changes (`bench splat-reference`)."""

from __future__ import annotations

from pathlib import Path


def _saved(figure, path: str | Path) -> Path:
    """Write `figure` to `path` (its folder made if missing) and free it."""
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path


def stage_bars(bars: dict[str, dict[str, float]], path: str | Path, title: str) -> Path:
    """One stacked bar per entry of `bars` (label -> ms per agent-step of each stage), stages in one order
    and colour across bars, the total on top of each."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stages = sorted({name for stages in bars.values() for name in stages},
                    key=lambda name: -max(stages.get(name, 0.0) for stages in bars.values()))
    colours = plt.get_cmap("tab20")(range(len(stages)))
    figure, axis = plt.subplots(figsize=(2.2 + 1.6 * len(bars), 4.8))
    for position, (label, values) in enumerate(bars.items()):
        bottom = 0.0
        for stage, colour in zip(stages, colours):
            height = values.get(stage, 0.0)
            axis.bar(position, height, bottom=bottom, color=colour, width=0.6,
                     label=stage if position == 0 else None)
            bottom += height
        axis.text(position, bottom, f"{bottom:.1f} ms", ha="center", va="bottom")
    axis.set_ylim(0, 1.12 * max(sum(values.values()) for values in bars.values()))  # room for the totals
    axis.set_xticks(range(len(bars)), list(bars))
    axis.set_ylabel("ms per agent-step")
    axis.set_title(title)
    handles, labels = axis.get_legend_handles_labels()
    figure.legend(handles, labels, loc="center right", fontsize=8)
    figure.subplots_adjust(right=0.68)
    return _saved(figure, path)


def scaling_figure(rows: list[dict], path: str | Path) -> Path:
    """Three panels against the observed area (m²), one point per scene: fit seconds (with the line through the
    origin and the smallest scene: linear scaling), the fit's peak memory, and train / held-out PSNR."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = sorted(rows, key=lambda row: row["observed_area_m2"])
    area = [row["observed_area_m2"] for row in rows]
    figure, axes = plt.subplots(1, 3, figsize=(13, 4))
    for axis, key, label in ((axes[0], "fit_seconds", "fit seconds"), (axes[1], "fit_peak_rss_mib", "peak memory of the fit (MiB)")):
        measured = [(a, row[key]) for a, row in zip(area, rows) if row.get(key) is not None]
        values = [value for _, value in measured]
        axis.plot([a for a, _ in measured], values, "o")
        if key == "fit_seconds":  # memory has the imports' fixed offset: proportionality is not its test
            axis.plot([0, area[-1]], [0, values[0] / measured[0][0] * area[-1]], "--", color="grey",
                      label="proportional to the smallest's")
            axis.legend(fontsize=8)
        axis.set_xlabel("observed area (m²)")
        axis.set_ylabel(label)
    for key, label in (("train_psnr", "train views"), ("psnr", "held-out views")):
        axes[2].plot(area, [row[key] for row in rows], "o-", label=label)
    for row in rows:
        axes[2].annotate(row["scene"], (row["observed_area_m2"], row["psnr"]), fontsize=7, rotation=20)
    axes[2].set_xlabel("observed area (m²)")
    axes[2].set_ylabel("PSNR (dB)")
    axes[2].legend(fontsize=8)
    figure.suptitle("3DGS fit against the scene's size")
    figure.tight_layout()
    return _saved(figure, path)


def difference_bars(differences: dict[str, float], path: str | Path, title: str, unit: str) -> Path:
    """One horizontal bar per entry (label -> signed difference against a baseline), losses red, gains green."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = list(differences)
    values = [differences[label] for label in labels]
    figure, axis = plt.subplots(figsize=(8, 1.2 + 0.45 * len(labels)))
    axis.barh(range(len(labels)), values, color=["tab:green" if value > 0 else "tab:red" for value in values])
    for position, value in enumerate(values):
        axis.text(value, position, f" {value:+.2f} ", va="center", ha="left" if value > 0 else "right", fontsize=8)
    axis.axvline(0, color="black", linewidth=0.8)
    axis.set_yticks(range(len(labels)), labels)
    axis.invert_yaxis()
    span = max(abs(value) for value in values) or 1.0
    axis.set_xlim(-1.3 * span, 1.3 * span)  # room for the labels on either side
    axis.set_xlabel(unit)
    axis.set_title(title, fontsize=10)
    figure.tight_layout()
    return _saved(figure, path)
