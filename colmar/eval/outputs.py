"""An evaluation's files (results.jsonl, curves.jsonl, summary.csv, tables.md, protocol.json, figures/) and
the journal of its finished episodes, from which the same command resumes after an interruption."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Sequence

from colmar import jsonout
from colmar.eval.figures import plot_curves
from colmar.eval.intervals import interval_estimates
from colmar.eval.plan import Episode, episode_key
from colmar.eval.report import tables_markdown
from colmar.eval.statistics import summarise, summary_columns


def write_outputs(out: Path, rows: list[dict], curves: list[dict], methods: Sequence[str], protocol: dict,
                  figures: bool = True) -> dict[str, Path]:
    out.mkdir(parents=True, exist_ok=True)
    paths = {name: out / name for name in ("results.jsonl", "curves.jsonl", "summary.csv", "tables.md",
                                           "protocol.json")}
    paths["results.jsonl"].write_text("".join(jsonout.dumps(row) + "\n" for row in rows))
    paths["curves.jsonl"].write_text("".join(jsonout.dumps(curve) + "\n" for curve in curves))
    summary = summarise(rows, methods)
    with open(paths["summary.csv"], "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=summary_columns())
        writer.writeheader()
        writer.writerows(summary)
    paths["tables.md"].write_text(tables_markdown(summary, protocol, interval_estimates(rows, methods)))
    paths["protocol.json"].write_text(jsonout.dumps(protocol, indent=2) + "\n")
    written = []
    if figures:
        paths["figures"] = out / "figures"
        written = plot_curves(curves, methods, paths["figures"])
    # An earlier evaluation's figures (other methods, N or T; `colmar evaluate --overwrite`) would
    # show beside this one's as if they were its own.
    for stale in set((out / "figures").glob("coverage_*.png")) - set(written):
        stale.unlink()
    return paths


JOURNAL_NAME = "episodes.partial.jsonl"


def method_file_digest(method: str) -> str:
    """A learned method's policy file content: a checkpoint retrained in place must not be resumed."""
    import hashlib

    from colmar.baselines.learned import parse_checkpoint_method
    from colmar.policy.pretrained import pretrained_path

    path = pretrained_path(method) if method == "colmar" else parse_checkpoint_method(method)[0]
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


class EpisodeJournal:
    """Finished episodes of an evaluation, one JSON line each as they finish, so that the same command
    run again after an interruption (Ctrl-C, a killed job, a lost machine) resumes instead of starting
    over. The first line is the protocol: a journal of another protocol is never reused."""

    def __init__(self, path: Path, protocol: dict):
        self.path, self.header = path, json.loads(jsonout.dumps({"protocol": protocol}))

    def resume(self) -> dict[str, tuple]:
        """{episode key: (row, curve)} of a journal of this same protocol; starts a new journal."""
        finished: dict[str, tuple] = {}
        if self.path.is_file():
            lines = self.path.read_text().splitlines()
            try:
                same = bool(lines) and json.loads(lines[0]) == self.header
                entries = [json.loads(line) for line in lines[1:]] if same else []
            except json.JSONDecodeError:  # a line cut off by the interruption: keep the ones before it
                entries = []
                for line in lines[1:]:
                    try:
                        entries.append(json.loads(line))
                    except json.JSONDecodeError:
                        break
            finished = {entry["key"]: (entry["row"], entry["curve"]) for entry in entries}
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.path, "w") as handle:
            handle.write(jsonout.dumps(self.header) + "\n")
            for key, (row, curve) in finished.items():
                handle.write(jsonout.dumps({"key": key, "row": row, "curve": curve}) + "\n")
        return finished

    def record(self, episode: Episode, result: tuple) -> None:
        with open(self.path, "a") as handle:
            handle.write(jsonout.dumps({"key": episode_key(episode), "row": result[0], "curve": result[1]}) + "\n")

    def remove(self) -> None:
        self.path.unlink(missing_ok=True)
