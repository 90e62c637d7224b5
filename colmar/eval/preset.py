"""A tables preset (`colmar tables --preset configs/tables.yaml`): every table of the paper as an evaluation of
kept checkpoints and baselines, and the paper's claims each table tests. Read strictly like every config; the
checks name the file and the key. Checkpoint and scene paths are taken as on the command line (relative to the
working directory)."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from colmar.baselines import method_label
from colmar.config import load_config, option
from colmar.env import EnvConfig
from colmar.errors import ColmarError, ConfigError
from colmar.eval.intervals import (HIGHER_IS_BETTER, difference_verdict, interval_estimates, interval_text,
                                   metric_digits, paired_difference)
from colmar.eval.plan import parse_agents, parse_budgets, parse_methods, parse_scenes

VERDICTS = {"better": "holds", "worse": "does not hold", "overlap": "inconclusive"}


@dataclass(frozen=True)
class TableSpec:
    name: str = option("", "the table's folder under --out and its key in claims (letters, digits, - and _)")
    title: str = option("", "its heading in tables.md")
    note: str = option("", "a line under the heading: what the rows are, where the checkpoints come from")
    methods: list[str] = option([], "methods as `colmar evaluate --methods` takes them (ckpt:PATH@label too)")
    scenes: str = option("procedural-eval:8", "scene specs, as `colmar evaluate --scenes` takes them")
    agents: list[int] = option([2], "team sizes N")
    budgets: list[int] = option([100], "budgets T, steps per agent")
    seeds: int = option(3, "episode seeds per scene (0 .. seeds-1)", low=1)
    overrides: list[str] = option([], "env config overrides key.path=value, as after `colmar evaluate`")


@dataclass(frozen=True)
class Claim:
    table: str = option("", "the name of the table whose episodes test the claim")
    claim: str = option("", "the paper's claim in a few words")
    paper: str = option("", "the paper's own figures for it")
    better: str = option("", "the method the claim says is better (as listed in the table's methods)")
    worse: str = option("", "the method it is said to beat")
    metric: str = option("coverage", "the metric compared", choices=tuple(HIGHER_IS_BETTER))
    agents: int = option(2, "the team size N compared", low=1)
    budget: int = option(100, "the budget T compared", low=1)
    better_seeds: list[str] = option([], "further training seeds of `better` (methods of the same table); with "
                                         "worse_seeds, paired by position, the difference is pooled over them")
    worse_seeds: list[str] = option([], "further training seeds of `worse`, as many as better_seeds")


@dataclass(frozen=True)
class TablesPreset:
    tables: list[TableSpec] = option([], "the tables, evaluated in this order")
    claims: list[Claim] = option([], "the paper's claims; each gets one line: holds / does not hold / inconclusive")


def load_preset(path: str | Path) -> TablesPreset:
    """The preset at `path`, every table and claim checked; errors name the file and the key."""
    preset = load_config(TablesPreset, path)
    if not preset.tables:
        raise ConfigError(f"{path}: tables: the preset lists no table", key="tables")
    names = set()
    for index, table in enumerate(preset.tables):
        where = f"{path}: tables[{index}]"
        if not re.fullmatch(r"[A-Za-z0-9_-]+", table.name):
            raise ConfigError(f"{where}.name: {table.name!r} must be letters, digits, - or _", key="name")
        if table.name in names:
            raise ConfigError(f"{where}.name: {table.name!r} is used by an earlier table", key="name")
        names.add(table.name)
        try:
            parse_methods(table.methods)
            parse_scenes(table.scenes)
            parse_agents(table.agents)
            parse_budgets(table.budgets)
            load_config(EnvConfig, None, table.overrides)
        except ColmarError as error:
            raise ConfigError(f"{where} ({table.name}): {error}") from None
    by_name = {table.name: table for table in preset.tables}
    for index, claim in enumerate(preset.claims):
        where = f"{path}: claims[{index}]"
        table = by_name.get(claim.table)
        if table is None:
            raise ConfigError(f"{where}.table: {claim.table!r} is not a table of this preset "
                              f"({', '.join(by_name)})", key="table")
        if claim.better == claim.worse:
            raise ConfigError(f"{where}: better and worse are the same method {claim.better!r}", key="worse")
        for key in ("better", "worse"):
            if getattr(claim, key) not in table.methods:
                raise ConfigError(f"{where}.{key}: {getattr(claim, key)!r} is not a method of table {table.name!r}",
                                  key=key)
            for method in getattr(claim, f"{key}_seeds"):
                if method not in table.methods:
                    raise ConfigError(f"{where}.{key}_seeds: {method!r} is not a method of table {table.name!r}",
                                      key=f"{key}_seeds")
        if len(claim.better_seeds) != len(claim.worse_seeds):
            raise ConfigError(f"{where}: better_seeds lists {len(claim.better_seeds)} methods and worse_seeds "
                              f"{len(claim.worse_seeds)}; they pair up by position", key="worse_seeds")
        if claim.agents not in table.agents or claim.budget not in table.budgets:
            raise ConfigError(f"{where}: N = {claim.agents}, T = {claim.budget} is not evaluated by table "
                              f"{table.name!r} (N {table.agents}, T {table.budgets})", key="agents")
    return preset


def _pooled_rows(rows: Sequence[dict], methods: Sequence[str], agents: int, budget: int) -> list[dict]:
    """The N x T rows of `methods`, training seeds of one variant, as rows of the first: an episode's seed
    becomes (training seed's position, episode seed), so the bootstrap resamples both, within each scene."""
    return [{**row, "method": methods[0], "seed": (position, row["seed"])}
            for position, method in enumerate(methods) for row in rows
            if row["method"] == method and row["agents"] == agents and row["budget"] == budget]


def claim_line(claim: Claim, rows: Sequence[dict]) -> str:
    """One line: the claim, the paper's figures, ours with 95 % intervals, the paired difference with its
    interval, and the verdict, which the paired difference decides (the two methods ran the same episodes).
    With better_seeds and worse_seeds, each training seed's pair is differenced on its episodes and the
    differences pooled."""
    better_rows = _pooled_rows(rows, [claim.better, *claim.better_seeds], claim.agents, claim.budget)
    worse_rows = _pooled_rows(rows, [claim.worse, *claim.worse_seeds], claim.agents, claim.budget)
    better, worse = interval_estimates(better_rows + worse_rows, [claim.better, claim.worse], claim.metric)
    difference = paired_difference(better_rows, worse_rows, claim.metric)
    verdict = VERDICTS[difference_verdict(difference)]
    digits = metric_digits(claim.metric)
    paper = f" (paper: {claim.paper})" if claim.paper else ""
    pooled = (f", each pooled over {1 + len(claim.better_seeds)} training seeds (with "
              f"{', '.join(method_label(m) for m in claim.better_seeds)} and "
              f"{', '.join(method_label(m) for m in claim.worse_seeds)})") if claim.better_seeds else ""
    return (f"- **{claim.claim}**{paper}: here ({claim.table}, N = {claim.agents}, T = {claim.budget}, "
            f"{claim.metric}) {better['label']} {interval_text(better)} vs {worse['label']} {interval_text(worse)}"
            f"{pooled}, "
            f"paired difference {difference['mean']:+.{digits}f} [{difference['mean_low']:+.{digits}f}, "
            f"{difference['mean_high']:+.{digits}f}] over {difference['episodes']} episodes: **{verdict}**"
            + (" (its 95 % interval holds 0)" if verdict == "inconclusive" else ""))
