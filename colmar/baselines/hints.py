"""What a map-only planner adds to a learned policy, per env slot (`policy.hint`, `policy.actions`).

Two kinds, one interface (`reset(env, seed)`, `observe(env)` -> extra per-agent observations, `primitives(env,
actions)` -> the primitives the env steps with, `observation_spaces`); `policy_num_actions` is the size of the
policy's action space:

- `PlannerHints` (`policy.hint: frontier|greedy`): every observation gains `hint`, the one-hot of the primitive
  the planner would take from the same team map. The network adds a learned prior on it to its logits, so the
  policy learns when to follow the planner and when to deviate (residual policy learning over a heuristic).
- With `policy.view_gains` (alone or beside a hint) every observation also gains `view_gains`, (A, 2) per agent:
  for each primitive, the greedy planner's map-only gain of the view after it (the distinct UNKNOWN cells its
  coarse ray fan passes, `RayFan`), as log1p(count) / 10 and count / the largest count of the agent's
  primitives. The GT oracle's per-step choice is the primitive of most such cells on 64 % of held-out states,
  where the frontier hint's is 30 % and the policy's own map channels let a fitted network reach 32 %
  (docs/results.md, session 34): the network cannot ray-cast in its head, so it is given the count.
- `FrontierGoals` (`policy.actions: frontier-goals`): the policy's action is which of the coordinated frontier
  planner's top-K clusters an agent heads for, chosen whenever the planner replans (every ~10 steps, or when a
  goal is reached, vanishes or is blocked); the planner drives there with its primitives. Between replans the
  only valid action is 0, "keep going" (`goal_mask`), which costs PPO nothing: a forced action's log-probability
  is 0. Action 0 at a replan is the planner's own choice, so the untrained policy starts near the frontier
  baseline and learns which goal pays: the decision where cooperation lives, on a horizon of ~10 decisions.

The planners read only the team map and the poses, never ground truth, so the policy stays a method, not a
reference.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from colmar.baselines.frontier import FrontierPolicy, GoalRanking
from colmar.baselines.greedy import GreedyPolicy, RayFan, candidate_poses
from colmar.errors import ConfigError
from colmar.stages import stage

HINT_PLANNERS = {"frontier": FrontierPolicy, "greedy": GreedyPolicy}
# Per candidate goal: valid, utility / the planner's choice's, log(1 + size) / 5, path cost, forward, left, up
# (the agent's yaw frame), claimed by a teammate, the agent's current cluster, the distance to the nearest
# teammate and to the nearest teammate's goal; distances in units of 5 m, everything clipped to [-2, 2].
GOAL_FEATURES = 11
DISTANCE_UNIT = 5.0
VIEW_GAIN_FEATURES = 2


class PlannerHints:
    """The map-only inputs of one env, a planner's hint (`method`, or "none") and/or the view gains: `reset` at
    every episode start, `observe` for the env's current state."""

    def __init__(self, method: str, view_gains: bool = False):
        self.planner = HINT_PLANNERS[method]() if method != "none" else None
        self.view_gains = view_gains
        self._fan: RayFan | None = None

    def reset(self, env, seed: int) -> None:
        if self.planner is not None:
            self.planner.reset(env, seed)
        if self.view_gains:
            self._fan = RayFan(env.camera, env.scene.grid)

    def observe(self, env) -> dict[str, np.ndarray]:
        """{"hint": (N, A) one-hot of the planner's primitive, "view_gains": (N, A, VIEW_GAIN_FEATURES)} float32
        for each live agent, each key where configured."""
        added = {}
        if self.planner is not None:
            with stage("hint"):
                actions = self.planner.act(env, None)
            hints = np.zeros((len(env.agents), env.action_space(env.agents[0]).n), np.float32)
            hints[np.arange(len(env.agents)), [actions[agent] for agent in env.agents]] = 1.0
            added["hint"] = hints
        if self.view_gains:
            with stage("view_gains"):
                added["view_gains"] = view_gain_features(env, self._fan)
        return added

    @staticmethod
    def primitives(env, actions: np.ndarray) -> np.ndarray:
        return np.asarray(actions)

    def observation_spaces(self, num_primitives: int) -> dict[str, spaces.Box]:
        added = {}
        if self.planner is not None:
            added["hint"] = spaces.Box(0.0, 1.0, (num_primitives,), np.float32)
        if self.view_gains:
            added["view_gains"] = spaces.Box(0.0, 1.0, (num_primitives, VIEW_GAIN_FEATURES), np.float32)
        return added


def view_gain_features(env, fan: RayFan) -> np.ndarray:
    """(N, A, VIEW_GAIN_FEATURES) float32: per live agent and primitive, log1p(n) / 10 and n / max_a n (0 where
    every count is 0), n the distinct UNKNOWN cells the ray fan of the view after the primitive passes; from
    the team map only, each agent alone (no teammate's claims: all agents act at once)."""
    candidates = np.stack([candidate_poses(env, env.poses[index]) for index in range(len(env.agents))])
    visible = fan.visible_unknown(env.team_map.occupancy.state, candidates.reshape(-1, candidates.shape[-1]))
    counts = np.array([len(cells) for cells in visible], dtype=np.float64).reshape(candidates.shape[:2])
    largest = np.maximum(counts.max(axis=1, keepdims=True), 1.0)
    return np.clip(np.stack([np.log1p(counts) / 10.0, counts / largest], axis=-1), 0.0, 1.0).astype(np.float32)


class FrontierGoals:
    """The frontier planner of one env, steered by the policy's goal choices (see the module docstring)."""

    def __init__(self, num_candidates: int):
        self.planner = FrontierPolicy()
        self.num_candidates = num_candidates
        self._replans: dict[int, bool] = {}
        self._rankings: dict[int, GoalRanking | None] = {}
        self._mask = np.zeros((0, num_candidates), np.float32)  # the goals `observe` last offered, (N, K)

    def reset(self, env, seed: int) -> None:
        self.planner.reset(env, seed)
        self._replans, self._rankings = {}, {}

    def observe(self, env) -> dict[str, np.ndarray]:
        """{"goal_features": (N, K, GOAL_FEATURES), "goal_mask": (N, K)} float32 for the env's current state:
        the candidates of each agent that replans in the coming step, else only action 0 valid."""
        n, k = len(env.agents), self.num_candidates
        features = np.zeros((n, k, GOAL_FEATURES), np.float32)
        mask = np.zeros((n, k), np.float32)
        mask[:, 0] = 1.0
        self._mask = mask
        with stage("hint"):
            self._replans = self.planner.replans(env)
            self._rankings = {index: self.planner.rank(env, index, keep) for index, keep in self._replans.items()}
            for index, ranking in self._rankings.items():
                if ranking is not None:
                    count = min(k, len(ranking.targets))
                    features[index, :count] = self._candidate_features(env, index, ranking, count)
                    mask[index, :count] = 1.0
        return {"goal_features": features, "goal_mask": mask}

    def _candidate_features(self, env, index: int, ranking: GoalRanking, count: int) -> np.ndarray:
        grid = env.scene.grid
        targets = ranking.targets[:count]
        cells = ranking.nearest[targets]
        points = grid.flat_centers(cells)
        pose = env.poses[index]
        delta = points - pose[:3]
        cos, sin = np.cos(pose[3]), np.sin(pose[3])
        teammates = [other for other in range(len(env.agents)) if other != index]
        teammate_goals = [self.planner.goal(other) for other in teammates if self.planner.goal(other) is not None]

        def nearest_distance(others: np.ndarray) -> np.ndarray:
            if len(others) == 0:
                return np.full(count, 2.0 * DISTANCE_UNIT)
            return np.linalg.norm(points[:, None] - others[None], axis=2).min(axis=1)

        goal_points = grid.flat_centers(teammate_goals)
        columns = [
            np.ones(count),
            ranking.utility[targets] / ranking.utility[targets[0]],
            np.log1p(ranking.sizes[targets]) / 5.0,
            ranking.cost[targets] / DISTANCE_UNIT,
            (cos * delta[:, 0] + sin * delta[:, 1]) / DISTANCE_UNIT,
            (-sin * delta[:, 0] + cos * delta[:, 1]) / DISTANCE_UNIT,
            delta[:, 2] / DISTANCE_UNIT,
            ranking.claimed[targets],
            targets == ranking.current,
            nearest_distance(env.poses[teammates, :3]) / DISTANCE_UNIT,
            nearest_distance(goal_points) / DISTANCE_UNIT,
        ]
        return np.clip(np.column_stack(columns), -2.0, 2.0)

    def candidate_views(self, env) -> dict[int, np.ndarray]:
        """For each replanning agent with candidates, the (K', 5) pose of each candidate's goal view: at the goal
        cell, facing the planner's view target (its pitch clipped as the env's). Read only by privileged
        teachers (colmar.baselines.oracle.goal_view_choices)."""
        grid, views = env.scene.grid, {}
        max_pitch = np.deg2rad(env.config.max_pitch_deg)
        for index, ranking in self._rankings.items():
            if ranking is None:
                continue
            poses = []
            for target in ranking.targets[:self.num_candidates]:
                goal = int(ranking.nearest[target])
                point = grid.flat_centers([goal])[0]
                delta = self.planner.view_target(env, ranking.labels, int(target), goal) - point
                pitch = np.clip(np.arctan2(delta[2], np.hypot(delta[0], delta[1])), -max_pitch, max_pitch)
                poses.append([*point, np.arctan2(delta[1], delta[0]), pitch])
            views[index] = np.array(poses)
        return views

    def primitives(self, env, actions: np.ndarray) -> np.ndarray:
        """The primitives of the coming step, each replanning agent heading for the candidate it chose."""
        for index, choice in enumerate(np.asarray(actions).tolist()):
            if not (0 <= choice < self.num_candidates and self._mask[index, choice]):
                raise ValueError(f"agent {index} chose goal {choice} of {int(self._mask[index].sum())} valid "
                                 "(goal_mask)")
        choices = {index: int(actions[index]) for index in self._rankings}
        with stage("hint"):
            primitives = self.planner.step_plans(env, self._replans, self._rankings, choices)
        return np.array([primitives[agent] for agent in env.agents], np.int64)

    def observation_spaces(self, num_primitives: int) -> dict[str, spaces.Box]:
        return {"goal_features": spaces.Box(-2.0, 2.0, (self.num_candidates, GOAL_FEATURES), np.float32),
                "goal_mask": spaces.Box(0.0, 1.0, (self.num_candidates,), np.float32)}


def _check_goal_actions(policy) -> None:
    if policy.actions == "frontier-goals":
        if policy.hint != "none":
            raise ConfigError("policy.actions: frontier-goals takes no policy.hint (the planner already drives)")
        if policy.action_masking:
            raise ConfigError("policy.actions: frontier-goals takes no policy.action_masking (the planner's moves "
                              "avoid collisions; goal_mask masks the goals)")
        if policy.view_gains:
            raise ConfigError("policy.actions: frontier-goals takes no policy.view_gains (they score primitives, "
                              "not goals)")


def policy_num_actions(policy, num_primitives: int) -> int:
    """The size of the action space of a policy with config `policy` (a PolicyConfig): its goal candidates with
    `actions: frontier-goals`, else the env's primitives."""
    _check_goal_actions(policy)
    return policy.goal_candidates if policy.actions == "frontier-goals" else num_primitives


def slot_planner(policy) -> PlannerHints | FrontierGoals | None:
    """The planner one env slot of a policy with config `policy` (a PolicyConfig) needs, or None."""
    _check_goal_actions(policy)
    if policy.actions == "frontier-goals":
        return FrontierGoals(policy.goal_candidates)
    return PlannerHints(policy.hint, policy.view_gains) if policy.hint != "none" or policy.view_gains else None
