"""The fixed evaluation protocol: methods x scenes x N x T x seeds, one results row per episode.

Every episode of a (scene, seed) pair starts from the same poses, the ones the env's
`reset(seed=seed, options={"scene_index": 0})` draws for that scene, whatever the
method. Episodes run in a fixed order (method, scene, N, T, seed) in this process or
through an executor (Ray tasks: `cluster.evaluation`); results are written in that order either way, and rows hold no timings,
so the same command gives byte-identical files.

Outputs in the output folder:

- results.jsonl   one row per episode (`colmar.rollout.ROW_KEYS`, as `colmar rollout --json`)
- curves.jsonl    the episode's coverage after every step, keyed like its row
- summary.csv     mean and standard error per method x N x T over scenes x seeds
- tables.md       the main comparison per N x T, mean +- s.e.; coverage per N and per T when several were
                  run; cooperative vs non-cooperative, reward and input ablations when the checkpoints differ
- figures/        coverage vs step per method (and per N x T), with 95 % confidence bands
- protocol.json   what was run (no timings), with each method's kind and, for checkpoints, how it was trained
- episodes.jsonl  every finished episode (`outputs.EpisodeStore`): the folder evaluated again, interrupted or
                  with more methods, seeds, N or T, runs only the episodes it lacks
"""

from __future__ import annotations

import sys
from dataclasses import asdict
from pathlib import Path
from typing import Callable

from colmar.baselines import is_learned, make_policy
from colmar.env import EnvConfig
from colmar import jsonout
from colmar.eval.outputs import STORE_NAME, EpisodeStore, method_file_digest, write_outputs
from colmar.eval.plan import (KEY_FIELDS, Episode, episode_config, episode_key, parse_agents, parse_budgets,
                              parse_methods, parse_scenes, parse_seeds, plan_episodes)
from colmar.eval.report import method_info
from colmar.eval.statistics import summarise


def run_one(episode: Episode, base: EnvConfig, progress: Callable[[], None] | None = None) -> tuple[dict, list]:
    from colmar.rollout import run_episode_with_curve

    return run_episode_with_curve(episode.method, [episode.source], episode_config(base, episode), episode.seed,
                                  progress)


# Runs episodes elsewhere (e.g. `cluster.evaluation.ray_executor`): executor(episodes, base, done) returns the
# (row, curve) of every episode in episode order and calls done(index, result) as each one finishes.
Executor = Callable[[list[Episode], EnvConfig, Callable[[int, tuple], None]], list]


def run_evaluation(methods, scenes: str, agents, budgets, seeds, out: str | Path, executor: Executor | None = None,
                   config: EnvConfig | None = None, show_progress: bool = True, figures: bool = True) -> dict:
    """Run the protocol and write its files; returns {"paths": ..., "summary": ..., "rows": ...}. Episodes run
    one after another in this process, or through `executor`."""
    methods = parse_methods(methods)
    sources = parse_scenes(scenes)
    agents = parse_agents(agents)
    budgets = parse_budgets(budgets)
    seeds = parse_seeds(seeds)
    base = config if config is not None else EnvConfig()
    methods_info = {method: method_info(method) for method in methods}
    for method in methods:
        if method.startswith("ckpt:"):  # its input mismatch stops the run here, not after the baselines ran
            make_policy(method).check_env_config(base)
    episodes = plan_episodes(methods, sources, agents, budgets, seeds)
    digests = {method: method_file_digest(method) for method in methods if is_learned(method)}
    key_of = {episode: stored_key(episode, digests) for episode in episodes}
    store = EpisodeStore(Path(out) / STORE_NAME, base)
    finished = {key: result for key, result in store.load().items() if key in set(key_of.values())}
    todo = [episode for episode in episodes if key_of[episode] not in finished]
    if finished:
        print(f"{out}: {len(finished)} of {len(episodes)} episodes finished before, running the other {len(todo)}",
              file=sys.stderr, flush=True)
    fresh = iter(_execute(todo, base, executor, show_progress,
                          lambda episode, result: store.record(key_of[episode], result)) if todo else [])
    results = [finished[key_of[e]] if key_of[e] in finished else next(fresh) for e in episodes]
    rows = [row for row, _ in results]
    curves = [{**{k: row[k] for k in KEY_FIELDS}, "coverage_curve": curve} for row, curve in results]
    protocol = {"methods": methods, "methods_info": methods_info, "scene_spec": scenes,
                "scenes": [s.name for s in sources], "agents": agents, "budgets": budgets, "seeds": seeds,
                "episodes": len(episodes), "workers_independent": True, "env_config": asdict(base)}
    paths = write_outputs(Path(out), rows, curves, methods, protocol, figures)
    return {"paths": paths, "summary": summarise(rows, methods), "rows": rows}


def stored_key(episode: Episode, method_files: dict[str, str]) -> str:
    """An episode's key in the store: `episode_key` with its policy file's content and its scene's source, so
    that a checkpoint retrained in place or another file of the same scene name is never taken for it."""
    return jsonout.dumps([episode_key(episode), method_files.get(episode.method), asdict(episode.source)])


def _execute(episodes: list[Episode], base: EnvConfig, executor: Executor | None, show_progress: bool,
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
        if executor is None:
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

        progress.update(steps_task, description=f"evaluate {getattr(executor, 'where', 'elsewhere')}: "
                                                f"{len(episodes)} episodes")
        return executor(episodes, base, done)
