"""Policies behind one interface: the baselines, the shipped policy and training checkpoints.

A policy maps the environment's current state to one primitive per live agent.
Methods are named the same way everywhere: `random`, `greedy` (map information gain),
`frontier` (coordinated frontier exploration) and `oracle` (greedy with GT access: a
reference, not a baseline). `colmar` is the shipped trained policy (colmar.policy.pretrained), and
`ckpt:PATH[@label]` any training checkpoint.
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


def _greedy():
    from colmar.baselines.greedy import GreedyPolicy
    return GreedyPolicy()


def _frontier():
    from colmar.baselines.frontier import FrontierPolicy
    return FrontierPolicy()


def _oracle():
    from colmar.baselines.oracle import OraclePolicy
    return OraclePolicy()


def _colmar():
    from colmar.baselines.learned import CheckpointPolicy
    from colmar.policy.pretrained import pretrained_path
    return CheckpointPolicy(str(pretrained_path("colmar")), "colmar", adopt_inputs=True)


METHODS = {"random": RandomPolicy, "greedy": _greedy, "frontier": _frontier, "oracle": _oracle, "colmar": _colmar}
DESCRIPTIONS = {
    "random": "uniform over the primitives, each agent on its own",
    "greedy": "the primitive whose next view sees the most unknown map cells (ray fan on the team map)",
    "frontier": "coordinated frontier exploration: Dijkstra to the best unclaimed frontier cluster, then face it",
    "oracle": "greedy on the ground truth (unseen GT samples): a reference, not a baseline",
    "colmar": "the shipped trained policy (colmar/policy/pretrained/colmar.pt), with the inputs it was trained with",
    "ckpt:PATH[@label]": "any training checkpoint or exported policy file, named `label` in tables",
}
# Methods that read ground truth: references, never baselines; tables label them so.
REFERENCE_METHODS = {"oracle": "oracle (reference, GT access)"}


def is_learned(method: str) -> bool:
    """A trained policy (`colmar`, `ckpt:PATH`), as against a hand-made baseline or reference."""
    return method == "colmar" or method.startswith("ckpt:")


def method_label(method: str) -> str:
    """How tables name a method: `ckpt:PATH@label` by its label."""
    if method.startswith("ckpt:"):
        from colmar.baselines.learned import parse_checkpoint_method
        return parse_checkpoint_method(method)[1]
    return REFERENCE_METHODS.get(method, method)


def check_method(method: str) -> None:
    """Raise ColmarError unless `method` names a known policy (for ckpt:, a readable checkpoint)."""
    if method == "colmar":
        from colmar.policy.pretrained import pretrained_path
        pretrained_path("colmar")
        return
    if method in METHODS:
        return
    if method.startswith("ckpt:"):
        from colmar.baselines.learned import parse_checkpoint_method
        from colmar.train.checkpoint import load_checkpoint
        load_checkpoint(parse_checkpoint_method(method)[0])
        return
    raise ColmarError(f"unknown method {method!r}; available: {', '.join(sorted(METHODS))}, ckpt:PATH[@label]")


def make_policy(method: str) -> Policy:
    check_method(method)
    if method.startswith("ckpt:"):
        from colmar.baselines.learned import CheckpointPolicy, parse_checkpoint_method
        return CheckpointPolicy(*parse_checkpoint_method(method))
    return METHODS[method]()
