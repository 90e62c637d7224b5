"""An evaluation's files (results.jsonl, curves.jsonl, summary.csv, tables.md, protocol.json, figures/) and
the store of its finished episodes, from which the folder evaluated again runs only what it lacks."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Sequence

from colmar import jsonout
from colmar.config import from_dict, to_dict
from colmar.env.config import EnvConfig
from colmar.errors import ConfigError
from colmar.eval.figures import plot_curves
from colmar.eval.intervals import interval_estimates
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


STORE_NAME = "episodes.jsonl"


def method_file_digest(method: str) -> str:
    """A learned method's policy file content: a checkpoint retrained in place must not be reused."""
    import hashlib

    from colmar.baselines.learned import parse_checkpoint_method
    from colmar.policy.pretrained import pretrained_path

    path = pretrained_path(method) if method == "colmar" else parse_checkpoint_method(method)[0]
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


class EpisodeStore:
    """Every finished episode of an evaluation folder, one JSON line each as it finishes, so that the folder
    evaluated again runs only the episodes it lacks: after an interruption (Ctrl-C, a killed job, a lost
    machine), or with more methods, seeds, N or T (`colmar tables` after a table gains a row). An episode is
    found by its key, which names its method (with its policy file's content), scene, N, T and seed; the first
    line is the env config, and a store of another env config is never reused (an option added since, left at
    its default, is the same config). Code changes are not seen."""

    def __init__(self, path: Path, env_config: EnvConfig):
        self.path, self.header = path, json.loads(jsonout.dumps({"env_config": to_dict(env_config)}))
        self.env_config = from_dict(EnvConfig, self.header["env_config"])  # as written: floats as the file has them

    def _same_config(self, first_line: str) -> bool:
        try:
            return from_dict(EnvConfig, json.loads(first_line)["env_config"]) == self.env_config
        except (json.JSONDecodeError, KeyError, TypeError, ConfigError):  # cut off, or an option since removed
            return False

    def load(self) -> dict[str, tuple]:
        """{episode key: (row, curve)} of a store of this env config (rewritten without a line cut off by
        an interruption); a store of another env config is replaced by an empty one."""
        finished: dict[str, tuple] = {}
        if self.path.is_file():
            lines = self.path.read_text().splitlines()
            same = bool(lines) and self._same_config(lines[0])
            for line in lines[1:] if same else []:
                try:
                    entry = json.loads(line)
                except json.JSONDecodeError:  # the line being written when the process died
                    break
                finished[entry["key"]] = (entry["row"], entry["curve"])
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.path, "w") as handle:
            handle.write(jsonout.dumps(self.header) + "\n")
            for key, (row, curve) in finished.items():
                handle.write(jsonout.dumps({"key": key, "row": row, "curve": curve}) + "\n")
        return finished

    def record(self, key: str, result: tuple) -> None:
        with open(self.path, "a") as handle:
            handle.write(jsonout.dumps({"key": key, "row": result[0], "curve": result[1]}) + "\n")
