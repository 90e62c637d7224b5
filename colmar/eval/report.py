"""The tables of an evaluation (tables.md): the main comparison per N x T; coverage per N and per T when
several were run; cooperative vs non-cooperative, reward and input ablations when the checkpoints differ. Each
N x T also gets coverage's 95 % bootstrap intervals (`colmar.eval.intervals`), and each factor table a line per
variant saying whether its interval separates from the full model's."""

from __future__ import annotations

import json
from typing import Callable, Sequence

from colmar.baselines import REFERENCE_METHODS, is_learned, method_label
from colmar.eval.intervals import interval_text, metric_digits, separation


# (row key, table header) of the main comparison table.
TABLE_COLUMNS = (("coverage", "coverage % ↑"), ("coverage_all", "coverage (all) % ↑"), ("accuracy", "accuracy % ↑"),
                 ("chamfer_cm", "Chamfer (cm) ↓"), ("collision_rate", "collision rate ↓"))


# The reward switches of colmar.env.config.RewardConfig, named as the ablation tables name them.
REWARD_SWITCHES = (("unique_coverage", "− unique coverage"), ("team_bonus", "− team bonus"),
                   ("penalties", "− all penalties"))


INPUT_ABLATIONS = {"all": "full", "local": "local-only", "global": "global-only", "no-teammates": "no teammate channel"}


# (title, methods_info field, its column header, the full model's value): each table varies one factor
# of the trained checkpoints, among those that have the other factors as the full model has them.
FACTOR_TABLES = (("Cooperative vs non-cooperative", "cooperation", "training", "cooperative"),
                 ("Reward ablations", "reward_ablation", "reward", "full"),
                 ("Input ablations", "input_ablation", "spatial inputs", "full"))


def method_info(method: str) -> dict:
    """How tables name and group a method; for a checkpoint, read from its training config."""
    info = {"label": method_label(method), "kind": "reference" if method in REFERENCE_METHODS else "baseline",
            "trained_agents": None, "cooperation": None, "reward_ablation": None, "input_ablation": None}
    if not is_learned(method):
        return info
    from colmar.baselines.learned import parse_checkpoint_method
    from colmar.config import from_dict
    from colmar.policy.pretrained import pretrained_path
    from colmar.train.checkpoint import load_checkpoint
    from colmar.train.config import ExperimentConfig

    path = pretrained_path(method) if method == "colmar" else parse_checkpoint_method(method)[0]
    trained = from_dict(ExperimentConfig, json.loads(load_checkpoint(path)["config"]))
    switched_off = [name for key, name in REWARD_SWITCHES if not getattr(trained.env.reward, key)]
    # A single-agent policy run by each agent of a team is the non-cooperative baseline.
    return {**info, "kind": "learned", "trained_agents": trained.env.num_agents,
            "cooperation": "non-cooperative" if trained.env.num_agents == 1 else "cooperative",
            "reward_ablation": ", ".join(switched_off) or "full",
            "input_ablation": INPUT_ABLATIONS[trained.policy.inputs]}


def _cell(entry: dict | None, metric: str) -> str:
    if entry is None:
        return "–"
    digits = metric_digits(metric)
    return f"{entry[f'{metric}_mean']:.{digits}f} ± {entry[f'{metric}_se']:.{digits}f}"


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)] + \
        ["| " + " | ".join(row) + " |" for row in rows] + [""]


def _metric_rows(entries: list[dict], prefix: Callable[[dict], list[str]] = lambda e: []) -> list[list[str]]:
    return [prefix(e) + [e["label"]] + [_cell(e, metric) for metric, _ in TABLE_COLUMNS] + [str(e["episodes"])]
            for e in entries]


def _metric_header(prefix: Sequence[str] = ()) -> list[str]:
    return [*prefix, "method", *(h for _, h in TABLE_COLUMNS), "episodes"]


def _sweep_tables(summary: list[dict], swept: str, fixed: str) -> list[str]:
    """Coverage per value of `swept` ("agents" or "budget"), rows = methods, one table per value of `fixed`."""
    symbol = {"agents": "N", "budget": "T"}
    lines = []
    for fixed_value in sorted({e[fixed] for e in summary}):
        entries = {(e["method"], e[swept]): e for e in summary if e[fixed] == fixed_value}
        methods = list(dict.fromkeys(method for method, _ in entries))
        values = sorted({value for _, value in entries})
        rows = [[method_label(method)] + [_cell(entries.get((method, value)), "coverage") for value in values]
                for method in methods]
        lines += [f"### {symbol[fixed]} = {fixed_value}", "",
                  *markdown_table(["method", *(f"{symbol[swept]} = {value}" for value in values)], rows)]
    return lines


SEPARATION_WORDS = {"better": "higher/better: the intervals separate", "worse": "lower/worse: the intervals separate",
                    "overlap": "no difference shown: the intervals overlap"}


def _interval_table(estimates: list[dict]) -> list[str]:
    rows = [[e["label"], interval_text(e), interval_text(e, "iqm"), str(e["episodes"])] for e in estimates]
    return ["Coverage % with 95 % bootstrap intervals (rliable: seeds resampled within each scene, scenes "
            "resampled too); IQM is the interquartile mean.", "",
            *markdown_table(["method", "mean [95 % CI]", "IQM [95 % CI]", "episodes"], rows)]


def _separation_lines(estimates: list[dict], field_of: dict, full_method: str | None) -> list[str]:
    """One line per variant: its coverage interval against the full model's."""
    by_method = {e["method"]: e for e in estimates}
    if full_method not in by_method:
        return []
    full = by_method[full_method]
    return [f"- {field_of[m]} ({by_method[m]['label']}) vs {field_of[full_method]} ({full['label']}), coverage %: "
            f"{interval_text(by_method[m])} vs {interval_text(full)}; "
            f"{SEPARATION_WORDS[separation(by_method[m], full)]}" for m in by_method if m != full_method] + [""]


def _factor_tables(summary: list[dict], methods_info: dict, field: str, header: str, full: str,
                   intervals: list[dict]) -> list[str]:
    """The main metrics of the checkpoints that differ from the full model in `field` only; empty if none do."""
    others_full = {f: value for _, f, _, value in FACTOR_TABLES if f != field}
    chosen = [m for m, info in methods_info.items()
              if info["kind"] == "learned" and all(info[f] == value for f, value in others_full.items())]
    if len({methods_info[m][field] for m in chosen}) < 2:
        return []
    groups = list(dict.fromkeys([full] + [methods_info[m][field] for m in chosen]))
    rank = {m: (groups.index(methods_info[m][field]), i) for i, m in enumerate(chosen)}
    lines = []
    for agents, budget in sorted({(e["agents"], e["budget"]) for e in summary}):
        entries = sorted((e for e in summary if e["method"] in rank and (e["agents"], e["budget"]) == (agents, budget)),
                         key=lambda e: rank[e["method"]])
        rows = _metric_rows(entries, lambda e: [methods_info[e["method"]][field]])
        lines += [f"### N = {agents}, T = {budget}", "", *markdown_table(_metric_header([header]), rows)]
        estimates = [e for e in intervals if e["method"] in rank and (e["agents"], e["budget"]) == (agents, budget)]
        full_method = next((m for m in chosen if methods_info[m][field] == full), None)
        lines += _separation_lines(sorted(estimates, key=lambda e: rank[e["method"]]),
                                   {m: methods_info[m][field] for m in chosen}, full_method)
    return lines


def tables_markdown(summary: list[dict], protocol: dict, intervals: list[dict] = ()) -> str:
    """`intervals`: coverage's `interval_estimates`; without them the tables have no interval lines."""
    scenes = protocol["scenes"]
    lines = ["# Evaluation", "",
             f"Scenes `{protocol['scene_spec']}` ({len(scenes)}: {', '.join(scenes)}), seeds {protocol['seeds']}; "
             "mean ± standard error over scenes × seeds. Every method starts from the same poses per scene and seed.",
             "Rows marked *reference, GT access* read the ground truth and are not baselines.", ""]
    for agents in sorted({e["agents"] for e in summary}):
        for budget in sorted({e["budget"] for e in summary}):
            entries = [e for e in summary if e["agents"] == agents and e["budget"] == budget]
            if entries:
                lines += [f"## N = {agents}, T = {budget}", "", *markdown_table(_metric_header(),
                                                                                _metric_rows(entries))]
                estimates = [e for e in intervals if e["agents"] == agents and e["budget"] == budget]
                if estimates:
                    lines += _interval_table(estimates)
    if len(protocol["agents"]) > 1:
        lines += ["## Scaling with N", "", "Coverage % ↑ per team size N.", "",
                  *_sweep_tables(summary, "agents", "budget")]
    if len(protocol["budgets"]) > 1:
        lines += ["## Budget sweep", "", "Coverage % ↑ per budget T (steps per agent).", "",
                  *_sweep_tables(summary, "budget", "agents")]
    for title, field, header, full in FACTOR_TABLES:
        factor_lines = _factor_tables(summary, protocol["methods_info"], field, header, full, list(intervals))
        if factor_lines:
            lines += [f"## {title}", "", "Checkpoints trained as the full model (cooperative, full reward, all "
                      "spatial inputs) except in the first column. A non-cooperative policy was trained with one "
                      "agent; each agent of the team runs it on its own.", "", *factor_lines]
    return "\n".join(lines)
