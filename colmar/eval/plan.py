"""What an evaluation runs: its methods, scenes, team sizes N, budgets T and seeds, checked, and the
episodes in their fixed order (method, scene, N, T, seed). The CLI's strings and the service's job
specs are read by the same functions; errors name the flag and the value."""

from __future__ import annotations

import re
from dataclasses import dataclass, fields, replace
from typing import Callable, Sequence

from colmar.baselines import check_method, method_label
from colmar.env import EnvConfig
from colmar.errors import ColmarError
from colmar.scenes.spec import SceneSource, parse_scene_specs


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


def method_file_name(method: str) -> str:
    """A method as a file or folder name: a checkpoint by its label, unsafe characters as '_'."""
    name = method_label(method) if method.startswith("ckpt:") else method
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name)


def plan_episodes(methods: Sequence[str], sources: Sequence[SceneSource], agents: Sequence[int],
                  budgets: Sequence[int], seeds: Sequence[int]) -> list[Episode]:
    """The protocol's episodes in their fixed order: method, scene, N, T, seed."""
    return [Episode(method, source, n, t, seed) for method in methods for source in sources
            for n in agents for t in budgets for seed in seeds]


def episode_config(base: EnvConfig, episode: Episode) -> EnvConfig:
    return replace(base, num_agents=episode.agents, budget=episode.budget)


def episode_key(episode: Episode) -> str:
    return f"{episode.method}|{episode.source.name}|{episode.agents}|{episode.budget}|{episode.seed}"
