"""Evaluation protocol: fixed start poses, methods x scenes x N x T x seeds, results, tables and figures
(main comparison, scaling with N, budget sweep, cooperative vs non-cooperative, reward and input ablations).

One module per job: `plan` (what runs, checked), `protocol` (running it, here or through an executor),
`statistics`, `report` (tables), `figures`, `outputs` (files and the resume journal)."""

from colmar.eval.figures import plot_curves
from colmar.eval.plan import Episode, parse_seeds, plan_episodes
from colmar.eval.protocol import run_evaluation
from colmar.eval.report import method_info, tables_markdown
from colmar.eval.statistics import METRICS, summarise, summary_columns

__all__ = ["METRICS", "Episode", "method_info", "parse_seeds", "plan_episodes", "plot_curves", "run_evaluation",
           "summarise", "summary_columns", "tables_markdown"]
