"""Progress bars for long work: on stderr, so that stdout carries only results (tables, the JSON
line), and only on a terminal, where a bar can redraw (elsewhere rich leaves blank lines or a
final bar in logs and pipes)."""

from __future__ import annotations


def progress_bar(*columns, show: bool = True, transient: bool = True):
    """A rich `Progress` with `columns` (rich's defaults when none) on stderr; disabled off a
    terminal or when not `show`."""
    from rich.console import Console
    from rich.progress import Progress

    console = Console(stderr=True)
    return Progress(*columns, console=console, transient=transient, disable=not (show and console.is_terminal))


def plain_line_due(progress, show: bool, done: int, total: int) -> bool:
    """Whether the `done`th of `total` units gets a plain progress line on stderr: only where the
    bar does not draw (off a terminal: a log, `ray job logs`), about every 5 % and at the end."""
    return show and progress.disable and (done == total or done % max(1, total // 20) == 0)
