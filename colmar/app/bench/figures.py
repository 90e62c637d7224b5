"""The figure of `colmar bench rollout --figure`: where one agent-step's time goes, as stacked bars."""

from __future__ import annotations

from pathlib import Path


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
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path
