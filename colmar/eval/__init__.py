"""Evaluation protocol: fixed start poses, methods x scenes x N x T x seeds, results, tables and figures."""

from colmar.eval.protocol import (
    METRICS,
    Episode,
    parse_seeds,
    plan_episodes,
    plot_curves,
    run_evaluation,
    summarise,
    summary_columns,
    tables_markdown,
)

__all__ = ["METRICS", "Episode", "parse_seeds", "plan_episodes", "plot_curves", "run_evaluation", "summarise",
           "summary_columns", "tables_markdown"]
