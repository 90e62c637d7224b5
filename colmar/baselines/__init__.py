"""Policies behind one interface: baselines and (later) learned checkpoints.

A policy maps the environment's current state to one primitive per live agent.
Methods are named the same way everywhere: `random` (more join as they land).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from colmar.errors import ColmarError


class Policy(Protocol):
    name: str

    def reset(self, env, seed: int) -> None: ...

    def act(self, env, observations: dict) -> dict[str, int]: ...


class RandomPolicy:
    """Uniform over the primitives, each agent independently."""

    name = "random"

    def __init__(self):
        self._rng = np.random.default_rng(0)

    def reset(self, env, seed: int) -> None:
        self._rng = np.random.default_rng([seed, 0x52414E44])  # its own stream, apart from the env's

    def act(self, env, observations: dict) -> dict[str, int]:
        return {agent: int(self._rng.integers(env.action_space(agent).n)) for agent in env.agents}


METHODS = {"random": RandomPolicy}


def make_policy(method: str) -> Policy:
    if method not in METHODS:
        raise ColmarError(f"unknown method {method!r}; available: {', '.join(sorted(METHODS))}")
    return METHODS[method]()
