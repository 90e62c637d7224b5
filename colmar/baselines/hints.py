"""A map-only planner's suggested primitive as a policy input (`policy.hint`).

With `policy.hint: frontier` every agent's observation gains `hint`, the one-hot of the primitive the
coordinated frontier planner would take from the same team map. The network adds a learned prior on it
to its logits, so the policy learns when to follow the planner and when to deviate (residual policy
learning over a heuristic). The planner reads only the team map and the poses, never ground truth, so
the policy stays a method, not a reference.
"""

from __future__ import annotations

import numpy as np

from colmar.baselines.frontier import FrontierPolicy
from colmar.baselines.greedy import GreedyPolicy
from colmar.stages import stage

HINT_PLANNERS = {"frontier": FrontierPolicy, "greedy": GreedyPolicy}


class PlannerHints:
    """The planner of one env: `reset` at every episode start, `suggest` for the env's current state."""

    def __init__(self, method: str):
        self.planner = HINT_PLANNERS[method]()

    def reset(self, env, seed: int) -> None:
        self.planner.reset(env, seed)

    def suggest(self, env) -> np.ndarray:
        """(N, A) float32 one-hot of the planner's primitive for each live agent."""
        with stage("hint"):
            actions = self.planner.act(env, None)
        hints = np.zeros((len(env.agents), env.action_space(env.agents[0]).n), np.float32)
        hints[np.arange(len(env.agents)), [actions[agent] for agent in env.agents]] = 1.0
        return hints
