"""The fixed evaluation protocol: methods x scenes x N x T x seeds, one results row per episode.

Every episode of a (scene, seed) pair starts from the same poses, the ones the env's
`reset(seed=seed, options={"scene_index": 0})` draws for that scene, whatever the
method. Episodes run in a fixed order (method, scene, N, T, seed) in this process or
as Ray tasks; results are written in that order either way, and rows hold no timings,
so the same command gives byte-identical files.

Outputs in the output folder:

- results.jsonl   one row per episode (`colmar.rollout.ROW_KEYS`, as `colmar rollout --json`)
- curves.jsonl    the episode's coverage after every step, keyed like its row
- summary.csv     mean and standard error per method x N x T over scenes x seeds
- tables.md       the main comparison per N x T, mean +- s.e.; coverage per N and per T when several were
                  run; cooperative vs non-cooperative, reward and input ablations when the checkpoints differ
- figures/        coverage vs step per method (and per N x T), with 95 % confidence bands
- protocol.json   what was run (no timings), with each method's kind and, for checkpoints, how it was trained
"""

from __future__ import annotations

import csv
import json
import re
import sys
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from colmar import jsonout
from colmar.baselines import REFERENCE_METHODS, check_method, is_learned, make_policy, method_label
from colmar.env import EnvConfig
from colmar.errors import ColmarError
from colmar.scenes.spec import SceneSource, parse_scene_specs

METRICS = ("coverage", "coverage_all", "accuracy", "chamfer_cm", "collision_rate", "coverage_auc", "steps")
# (row key, table header) of the main comparison table.
TABLE_COLUMNS = (("coverage", "coverage % ↑"), ("coverage_all", "coverage (all) % ↑"), ("accuracy", "accuracy % ↑"),
                 ("chamfer_cm", "Chamfer (cm) ↓"), ("collision_rate", "collision rate ↓"))
KEY_FIELDS = ("method", "scene", "agents", "budget", "seed")


@dataclass(frozen=True)
class Episode:
    method: str
    source: SceneSource
    agents: int
    budget: int
    seed: int


def _without_repeats(values: list, what: str, shown: Callable = lambda value: value) -> list:
    """A repeated value would count the same episodes twice and shrink the standard errors."""
    seen = set()
    for value in values:
        if value in seen:
            raise ColmarError(f"{what}: {shown(value)!r} is listed twice; each value may appear once")
        seen.add(value)
    return values


def parse_int_list(text: str | int | Sequence[int], what: str) -> list[int]:
    if isinstance(text, int):
        return [text]
    if not isinstance(text, str):
        return _without_repeats([int(v) for v in text], what)
    if not text.strip():
        raise ColmarError(f"{what}: empty list")
    try:
        values = [int(part) for part in text.split(",")]  # '1,,2' or '1,' is a typo, not a list of two
    except ValueError:
        raise ColmarError(f"{what}: expected integers separated by commas, got {text!r}") from None
    return _without_repeats(values, what)


def _bounds(name: str) -> tuple[int, int | None]:
    spec = next(f for f in fields(EnvConfig) if f.name == name).metadata
    return spec["low"], spec["high"]


def parse_agents(text: str | int | Sequence[int]) -> list[int]:
    """Team sizes N, within env.num_agents' bounds."""
    low, high = _bounds("num_agents")
    agents = parse_int_list(text, "--agents")
    for n in agents:
        if not low <= n <= high:
            raise ColmarError(f"--agents: team sizes must be {low}-{high}, got {n}")
    return agents


def parse_budgets(text: str | int | Sequence[int]) -> list[int]:
    """Budgets T, steps per agent, within env.budget's bounds."""
    low, _ = _bounds("budget")
    budgets = parse_int_list(text, "--budget")
    for t in budgets:
        if t < low:
            raise ColmarError(f"--budget: budgets must be >= {low}, got {t}")
    return budgets


def parse_seeds(text: str | int | Sequence[int]) -> list[int]:
    """`3` means seeds 0, 1, 2; a comma list (`0,5,7`) is taken as it is."""
    if isinstance(text, (str, int)) and "," not in str(text):
        count = parse_int_list(text, "--seeds")[0]
        if count < 1:
            raise ColmarError(f"--seeds: need at least one seed, got {count}")
        return list(range(count))
    seeds = parse_int_list(text, "--seeds")
    for seed in seeds:
        if seed < 0:
            raise ColmarError(f"--seeds: seeds must be >= 0, got {seed}")
    return seeds


def parse_methods(text: str | Sequence[str]) -> list[str]:
    methods = [m.strip() for m in text.split(",")] if isinstance(text, str) else list(text)
    if not methods or methods == [""]:
        raise ColmarError("--methods: empty list")
    if "" in methods:
        raise ColmarError(f"--methods: an empty item in {text!r}")
    for method in methods:
        check_method(method)
    _without_repeats(methods, "--methods")
    # Two methods may differ as text and still share a label (ckpt:A@x, ckpt:B@x): their files would collide.
    names = [method_file_name(method) for method in methods]
    _without_repeats(names, "--methods (as output names: labels of ckpt: methods, or method names)")
    return methods


def parse_scenes(text: str) -> list[SceneSource]:
    sources = parse_scene_specs(text)
    if not sources:
        raise ColmarError("--scenes: empty list")
    return _without_repeats(sources, "--scenes", lambda source: source.name)


def plan_episodes(methods: Sequence[str], sources: Sequence[SceneSource], agents: Sequence[int],
                  budgets: Sequence[int], seeds: Sequence[int]) -> list[Episode]:
    """The protocol's episodes in their fixed order: method, scene, N, T, seed."""
    return [Episode(method, source, n, t, seed) for method in methods for source in sources
            for n in agents for t in budgets for seed in seeds]


def episode_config(base: EnvConfig, episode: Episode) -> EnvConfig:
    return replace(base, num_agents=episode.agents, budget=episode.budget)


def run_one(episode: Episode, base: EnvConfig, progress: Callable[[], None] | None = None) -> tuple[dict, list]:
    from colmar.rollout import run_episode_with_curve

    return run_episode_with_curve(episode.method, [episode.source], episode_config(base, episode), episode.seed,
                                  progress)


def _ray_task(episode: Episode, base: EnvConfig) -> tuple[dict, list]:
    return run_one(episode, base)


def _run_on_ray(episodes: list[Episode], base: EnvConfig, workers: int, done: Callable[[int, tuple], None]) -> list:
    """Episodes as Ray tasks (thin adapter; the only Ray code of colmar.eval); results in episode order."""
    import ray

    from colmar.ray_session import connect

    was_running = ray.is_initialized()
    connect(None, workers, log_to_driver=False)
    try:
        task = ray.remote(num_cpus=1, max_retries=2)(_ray_task)
        base_ref = ray.put(base)
        refs = [task.remote(episode, base_ref) for episode in episodes]
        position = {ref: i for i, ref in enumerate(refs)}
        results: list = [None] * len(refs)
        pending = list(refs)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                index = position[ref]
                results[index] = ray.get(ref)
                done(index, results[index])
        return results
    finally:
        if not was_running:
            ray.shutdown()


def method_file_name(method: str) -> str:
    """A method as a file or folder name: a checkpoint by its label, unsafe characters as '_'."""
    name = method_label(method) if method.startswith("ckpt:") else method
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name)


def summarise(rows: list[dict], methods: Sequence[str]) -> list[dict]:
    """Mean and standard error of every metric per (method, N, T), over scenes x seeds; methods in given order."""
    groups: dict[tuple, list[dict]] = {}
    for row in rows:
        groups.setdefault((row["method"], row["agents"], row["budget"]), []).append(row)
    summary = []
    for key in sorted(groups, key=lambda k: (methods.index(k[0]), k[1], k[2])):
        members = groups[key]
        entry = {"method": key[0], "label": method_label(key[0]), "agents": key[1], "budget": key[2],
                 "episodes": len(members)}
        for metric in METRICS:
            values = np.array([float(r[metric]) for r in members])
            se = float(values.std(ddof=1) / np.sqrt(len(values))) if len(values) > 1 else 0.0
            entry[f"{metric}_mean"] = round(float(values.mean()), 4)
            entry[f"{metric}_se"] = round(se, 4)
        summary.append(entry)
    return summary


def summary_columns() -> list[str]:
    return ["method", "label", "agents", "budget", "episodes"] + \
        [f"{metric}_{stat}" for metric in METRICS for stat in ("mean", "se")]


# The reward switches of colmar.env.config.RewardConfig, named as the ablation tables name them.
REWARD_SWITCHES = (("unique_coverage", "− unique coverage"), ("team_bonus", "− team bonus"),
                   ("penalties", "− all penalties"))
INPUT_ABLATIONS = {"all": "full", "local": "local-only", "global": "global-only"}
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
    digits = 3 if metric == "collision_rate" else 1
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


def _factor_tables(summary: list[dict], methods_info: dict, field: str, header: str, full: str) -> list[str]:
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
    return lines


def tables_markdown(summary: list[dict], protocol: dict) -> str:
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
    if len(protocol["agents"]) > 1:
        lines += ["## Scaling with N", "", "Coverage % ↑ per team size N.", "",
                  *_sweep_tables(summary, "agents", "budget")]
    if len(protocol["budgets"]) > 1:
        lines += ["## Budget sweep", "", "Coverage % ↑ per budget T (steps per agent).", "",
                  *_sweep_tables(summary, "budget", "agents")]
    for title, field, header, full in FACTOR_TABLES:
        factor_lines = _factor_tables(summary, protocol["methods_info"], field, header, full)
        if factor_lines:
            lines += [f"## {title}", "", "Checkpoints trained as the full model (cooperative, full reward, all "
                      "spatial inputs) except in the first column. A non-cooperative policy was trained with one "
                      "agent; each agent of the team runs it on its own.", "", *factor_lines]
    return "\n".join(lines)


def _padded(curve: list, length: int) -> np.ndarray:
    """An episode that ended early (no frontier left) keeps its final coverage to the budget."""
    values = np.asarray(curve, dtype=np.float64)
    if len(values) == 0:
        return np.zeros(length)
    return np.concatenate([values, np.full(max(0, length - len(values)), values[-1])])[:length]


def curve_bands(curves: list[dict]) -> dict[tuple, tuple[np.ndarray, np.ndarray, int]]:
    """(method, N, T) -> (mean coverage per step, 95 % half-width, episodes)."""
    groups: dict[tuple, list[np.ndarray]] = {}
    for entry in curves:
        key = (entry["method"], entry["agents"], entry["budget"])
        groups.setdefault(key, []).append(_padded(entry["coverage_curve"], entry["budget"]))
    bands = {}
    for key, members in groups.items():
        stacked = np.stack(members)
        se = stacked.std(axis=0, ddof=1) / np.sqrt(len(stacked)) if len(stacked) > 1 else np.zeros(stacked.shape[1])
        bands[key] = (stacked.mean(axis=0), 1.96 * se, len(stacked))
    return bands


def plot_curves(curves: list[dict], methods: Sequence[str], out_dir: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    bands = curve_bands(curves)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []

    def draw(ax, key, label):
        mean, half, count = bands[key]
        steps = np.arange(1, len(mean) + 1)
        line, = ax.plot(steps, mean, label=f"{label} (n={count})")
        ax.fill_between(steps, mean - half, mean + half, alpha=0.2, color=line.get_color())

    for method in methods:
        keys = sorted(k for k in bands if k[0] == method)
        if not keys:
            continue
        fig, ax = plt.subplots(figsize=(6, 4))
        for key in keys:
            draw(ax, key, f"N={key[1]}, T={key[2]}")
        ax.set(title=f"{method_label(method)}: coverage vs step", xlabel="step", ylabel="coverage % (observable)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        path = out_dir / f"coverage_{method_file_name(method)}.png"
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)
        written.append(path)
    for agents, budget in sorted({(k[1], k[2]) for k in bands}):
        fig, ax = plt.subplots(figsize=(6, 4))
        for method in methods:
            if (method, agents, budget) in bands:
                draw(ax, (method, agents, budget), method_label(method))
        ax.set(title=f"coverage vs step, N={agents}, T={budget} (95 % CI)", xlabel="step",
               ylabel="coverage % (observable)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        path = out_dir / f"coverage_N{agents}_T{budget}.png"
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)
        written.append(path)
    return written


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
    paths["tables.md"].write_text(tables_markdown(summary, protocol))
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


def run_evaluation(methods, scenes: str, agents, budgets, seeds, out: str | Path, workers: int = 0,
                   config: EnvConfig | None = None, show_progress: bool = True, figures: bool = True) -> dict:
    """Run the protocol and write its files; returns {"paths": ..., "summary": ..., "rows": ...}."""
    methods = parse_methods(methods)
    sources = parse_scenes(scenes)
    agents = parse_agents(agents)
    budgets = parse_budgets(budgets)
    seeds = parse_seeds(seeds)
    if workers < 0:
        raise ColmarError(f"--workers must be >= 0, got {workers}")
    base = config if config is not None else EnvConfig()
    methods_info = {method: method_info(method) for method in methods}
    for method in methods:
        if method.startswith("ckpt:"):  # its input mismatch stops the run here, not after the baselines ran
            make_policy(method).check_env_config(base)
    episodes = plan_episodes(methods, sources, agents, budgets, seeds)
    journal = EpisodeJournal(Path(out) / JOURNAL_NAME, {
        "methods": methods, "method_files": {m: _method_file_digest(m) for m in methods if is_learned(m)},
        "scenes": [asdict(s) for s in sources], "agents": agents, "budgets": budgets, "seeds": seeds,
        "env_config": asdict(base)})
    finished = journal.resume()
    todo = [episode for episode in episodes if episode_key(episode) not in finished]
    if finished:
        print(f"{out}: resuming, {len(episodes) - len(todo)} of {len(episodes)} episodes already finished",
              file=sys.stderr, flush=True)
    fresh = iter(_execute(todo, base, workers, show_progress, journal.record) if todo else [])
    results = [finished[episode_key(e)] if episode_key(e) in finished else next(fresh) for e in episodes]
    rows = [row for row, _ in results]
    curves = [{**{k: row[k] for k in KEY_FIELDS}, "coverage_curve": curve} for row, curve in results]
    protocol = {"methods": methods, "methods_info": methods_info, "scene_spec": scenes,
                "scenes": [s.name for s in sources], "agents": agents, "budgets": budgets, "seeds": seeds,
                "episodes": len(episodes), "workers_independent": True, "env_config": asdict(base)}
    paths = write_outputs(Path(out), rows, curves, methods, protocol, figures)
    journal.remove()
    return {"paths": paths, "summary": summarise(rows, methods), "rows": rows}


JOURNAL_NAME = "episodes.partial.jsonl"


def episode_key(episode: Episode) -> str:
    return f"{episode.method}|{episode.source.name}|{episode.agents}|{episode.budget}|{episode.seed}"


def _method_file_digest(method: str) -> str:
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


def _execute(episodes: list[Episode], base: EnvConfig, workers: int, show_progress: bool,
             on_result: Callable[[Episode, tuple], None]) -> list:
    """(row, curve) of every episode, in episode order; `on_result` hears each as it finishes."""
    from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from colmar.progress import plain_line_due, progress_bar

    total_steps = sum(e.budget for e in episodes)
    finished = []

    def report(episode: Episode, result: tuple) -> None:
        on_result(episode, result)
        finished.append(episode)
        if plain_line_due(progress, show_progress, len(finished), len(episodes)):
            print(f"episode {len(finished)}/{len(episodes)} done: {episode.method} on {episode.source.name}, "
                  f"N={episode.agents} T={episode.budget} seed={episode.seed}", file=sys.stderr, flush=True)

    with progress_bar(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                      TimeRemainingColumn(), show=show_progress, transient=False) as progress:
        steps_task = progress.add_task(f"evaluate: {len(episodes)} episodes (agent-team steps)", total=total_steps)
        if workers == 0:
            results = []
            for episode in episodes:
                progress.update(steps_task, description=f"{episode.method} on {episode.source.name}, "
                                                        f"N={episode.agents} T={episode.budget} seed={episode.seed}")
                before = progress.tasks[0].completed
                result = run_one(episode, base, lambda: progress.advance(steps_task))
                # An episode that ended early still counts its whole budget.
                progress.update(steps_task, completed=before + episode.budget)
                results.append(result)
                report(episode, result)
            return results

        def done(index: int, result: tuple) -> None:
            progress.advance(steps_task, episodes[index].budget)
            report(episodes[index], result)

        progress.update(steps_task, description=f"evaluate on Ray: {len(episodes)} episodes, {workers} workers")
        return _run_on_ray(episodes, base, workers, done)
