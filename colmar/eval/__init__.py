"""Evaluation protocol: fixed start poses, methods x scenes x N x T x seeds, results, tables and figures
(main comparison, scaling with N, budget sweep, cooperative vs non-cooperative, reward and input ablations)."""

from colmar.eval.protocol import (
    METRICS,
    Episode,
    method_info,
    parse_seeds,
    plan_episodes,
    plot_curves,
    run_evaluation,
    summarise,
    summary_columns,
    tables_markdown,
)

__all__ = ["METRICS", "Episode", "method_info", "parse_seeds", "plan_episodes", "plot_curves", "run_evaluation",
           "summarise", "summary_columns", "tables_markdown"]
