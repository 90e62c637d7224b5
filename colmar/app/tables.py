"""`colmar tables` (what `make tables` runs): every table of a preset, by default the paper's
(configs/tables.yaml), evaluated from checkpoints kept in the repository, no training.

Each table is one `colmar evaluate` run into OUT/<name>/ (locally or on Ray workers). OUT/tables.md gathers
them under their titles, with one line per paper claim (holds / does not hold / inconclusive, by 95 %
bootstrap intervals), and OUT/figures/ holds each table's interval plot. Run again, it resumes: a table
whose folder was evaluated from the same spec and the same checkpoint files is reused; a changed or
interrupted one runs only the episodes its folder's store lacks (a new row: that method's episodes; a
retrained checkpoint: its own). A code change is not detected; delete the folder to re-run a table.
"""

from __future__ import annotations

import json
import sys
from dataclasses import asdict
from pathlib import Path

from colmar import jsonout
from colmar.baselines import is_learned
from colmar.errors import ColmarError
from colmar.eval.intervals import interval_estimates
from colmar.eval.outputs import method_file_digest
from colmar.eval.plan import parse_scenes, parse_seeds, plan_episodes
from colmar.eval.preset import TableSpec, claim_line, load_preset

DEFAULT_PRESET = Path(__file__).resolve().parents[2] / "configs" / "tables.yaml"
STAMP_NAME = "table.json"


def _stamp(table: TableSpec) -> dict:
    """What a finished table was evaluated from: its spec and the content of its policy files."""
    return json.loads(jsonout.dumps({"spec": asdict(table), "method_files": {
        method: method_file_digest(method) for method in table.methods if is_learned(method)}}))


def equivalent_command(table: TableSpec, folder: Path) -> str:
    return (f"colmar evaluate --methods {','.join(table.methods)} --scenes {table.scenes} "
            f"--agents {','.join(map(str, table.agents))} --budget {','.join(map(str, table.budgets))} "
            f"--seeds {table.seeds} --out {folder}" + "".join(f" {text}" for text in table.overrides))


def _demoted(tables_md: str) -> list[str]:
    """A table folder's tables.md without its title, every heading one level down."""
    lines = tables_md.splitlines()[1:]
    return [f"#{line}" if line.startswith("#") else line for line in lines]


def plot_intervals(rows: list[dict], methods: list[str], path_stem: Path) -> list[Path]:
    """Coverage's mean and IQM with 95 % intervals per method, one figure per N x T (rliable's plot)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from rliable import plot_utils

    written = []
    estimates = interval_estimates(rows, methods)
    for agents, budget in sorted({(e["agents"], e["budget"]) for e in estimates}):
        chosen = [e for e in estimates if (e["agents"], e["budget"]) == (agents, budget)]
        points = {e["label"]: np.array([e["mean"], e["iqm"]]) for e in chosen}
        intervals = {e["label"]: np.array([[e["mean_low"], e["iqm_low"]], [e["mean_high"], e["iqm_high"]]])
                     for e in chosen}
        # xlabel_y_coordinate: the axis label below the tick labels, whatever the number of rows
        figure, _ = plot_utils.plot_interval_estimates(points, intervals, ["mean", "IQM"],
                                                       algorithms=[e["label"] for e in chosen],
                                                       xlabel=f"coverage % (N = {agents}, T = {budget})",
                                                       xlabel_y_coordinate=-1.0 / len(chosen), row_height=0.5)
        path = path_stem.with_name(f"{path_stem.name}_N{agents}_T{budget}.png")
        path.parent.mkdir(parents=True, exist_ok=True)
        figure.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(figure)
        written.append(path)
    return written


def _section(table, out: Path, rows: list[dict]) -> list[str]:
    """The table's part of tables.md, with its interval figures (drawn into out/figures/NAME)."""
    folder = out / table.name
    figures = plot_intervals(rows, table.methods, out / "figures" / table.name)
    return [f"## {table.title or table.name}", "", *([table.note, ""] if table.note else []),
            f"`{equivalent_command(table, folder)}`", "", *(f"![{path.stem}](figures/{path.name})" for path in figures),
            "", *_demoted((folder / "tables.md").read_text()), ""]


def run_tables(preset_path: str | Path, out: str | Path, workers: int = 0, show_progress: bool = True,
               only: list[str] | None = None) -> tuple[str, Path | None]:
    """Evaluate every table of the preset (or the tables named in `only`) into `out`, resuming what is there.
    Returns the markdown of the tables evaluated here and the path of out/tables.md, which is written only
    when every table of the preset has its finished folder (None otherwise: a partial tables.md would
    replace a complete one)."""
    from cluster.evaluation import ray_executor
    from colmar.config import load_config
    from colmar.env import EnvConfig
    from colmar.eval import run_evaluation

    preset = load_preset(preset_path)
    names = [table.name for table in preset.tables]
    for name in only or []:
        if name not in names:
            raise ColmarError(f"--only {name}: not a table of {preset_path} ({', '.join(names)})")
    chosen = [table for table in preset.tables if only is None or table.name in only]
    out = Path(out)
    configs = {table.name: load_config(EnvConfig, None, table.overrides) for table in chosen}
    executor = ray_executor(workers)
    here = [table.name for table in chosen]
    rows_of: dict[str, list[dict]] = {}
    for index, table in enumerate(preset.tables, start=1):
        folder = out / table.name
        stamp_path = folder / STAMP_NAME
        stamp = _stamp(table)
        finished = stamp_path.is_file() and json.loads(stamp_path.read_text()) == stamp and \
            (folder / "results.jsonl").is_file() and (folder / "tables.md").is_file()
        if table.name not in here:
            if not finished:
                continue
        elif finished:
            print(f"table {index}/{len(preset.tables)} {table.name}: evaluated before from the same spec and "
                  f"policy files; reusing {folder}", file=sys.stderr, flush=True)
        else:
            episodes = len(plan_episodes(table.methods, parse_scenes(table.scenes), table.agents, table.budgets,
                                         parse_seeds(table.seeds)))
            print(f"table {index}/{len(preset.tables)} {table.name}: {episodes} episodes into {folder}",
                  file=sys.stderr, flush=True)
            stamp_path.unlink(missing_ok=True)
            run_evaluation(table.methods, table.scenes, table.agents, table.budgets, table.seeds, folder,
                           executor=executor, config=configs[table.name], show_progress=show_progress)
            stamp_path.write_text(jsonout.dumps(stamp, indent=2) + "\n")
        rows_of[table.name] = [json.loads(line) for line in (folder / "results.jsonl").read_text().splitlines()]
    missing = [name for name in names if name not in rows_of]
    # A table's figures and section; those of tables not evaluated here only when tables.md is written.
    sections = {table.name: _section(table, out, rows_of[table.name]) for table in preset.tables
                if table.name in here or (not missing and table.name in rows_of)}
    claims = [(claim.table, claim_line(claim, rows_of[claim.table])) for claim in preset.claims
              if claim.table in rows_of]
    evaluated = "\n".join([*(line for table, line in claims if table in here), "",
                           *(line for name in here for line in sections[name])])
    if missing:
        print(f"{out / 'tables.md'}: not written, {len(missing)} of {len(names)} tables not evaluated yet "
              f"({', '.join(missing)}); `colmar tables` without --only evaluates them", file=sys.stderr, flush=True)
        return evaluated, None
    lines = ["# Tables", "",
             f"Re-created by `colmar tables --preset {preset_path} --out {out}` from kept checkpoints (no training). "
             "Mean ± standard error over scenes × seeds; 95 % intervals by stratified bootstrap (rliable). "
             "A difference counts only where the intervals separate.", ""]
    if claims:
        lines += ["## The paper's claims", "", *(line for _, line in claims), ""]
    path = out / "tables.md"
    path.write_text("\n".join(lines + [line for name in names for line in sections[name]]))
    return evaluated, path
