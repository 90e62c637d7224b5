"""Several environments in one process, stepped together for one batched policy forward.

This is what a rollout worker hosts: S scene slots, each a `ReconstructionEnv` with
its own TSDF. Observations come back stacked over (slot, agent) in slot-major order.
A slot whose episode ends is reset within the same step; the final observation is
kept so the learner can bootstrap a truncated episode with V(final observation).
Episodes are seeded by (base seed, worker, slot, episode), so any slot's history
can be replayed. With `planners` (colmar.baselines.hints: policy.hint, policy.actions) every
observation also carries that slot's planner's additions for the state it describes (`hint`, or
`goal_features` and `goal_mask`), and the planner turns the policy's actions into the primitives the env
steps with.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from colmar.env.reconstruction import REWARD_TERMS, ReconstructionEnv

def stack_observations(per_slot: list[dict[str, dict[str, np.ndarray]]], agents: list[str]) -> dict[str, np.ndarray]:
    keys = per_slot[0][agents[0]].keys()  # spatial, pose, pose_history; action_mask and a planner's when present
    return {key: np.stack([obs[agent][key] for obs in per_slot for agent in agents]) for key in keys}


def with_planned(observations: dict[str, dict], planned: dict[str, np.ndarray]) -> dict[str, dict]:
    """Each agent's observation (in `observations`' order) with row i of each of a planner's `observe` arrays."""
    return {agent: {**obs, **{key: value[i] for key, value in planned.items()}}
            for i, (agent, obs) in enumerate(observations.items())}


STAGGER_STREAM = 1  # a second random stream per slot, for its staggering steps


def episode_seed(base_seed: int, worker: int, slot: int, episode: int, stream: int = 0) -> int:
    return int(np.random.SeedSequence([base_seed, worker, slot, episode, stream]).generate_state(1)[0])


@dataclass
class BatchStep:
    observations: dict[str, np.ndarray]  # (S*N, ...) after any same-step reset
    rewards: np.ndarray  # (S, N)
    terminated: np.ndarray  # (S, N) bool: episode ended without bootstrap (no frontier left)
    truncated: np.ndarray  # (S, N) bool: budget reached; bootstrap with V(final observation)
    reward_terms: np.ndarray  # (S, N, len(REWARD_TERMS))
    coverage: np.ndarray  # (S,) team coverage % after the step (map quality)
    frontier_ratio: np.ndarray  # (S,) frontier / (free + frontier) cells after the step
    final_observations: dict[int, dict[str, np.ndarray]] = field(default_factory=dict)  # slot -> (N, ...) obs
    finished_episodes: list[dict] = field(default_factory=list)  # metrics of the episodes that ended


class BatchedEnvs:
    def __init__(self, envs: list[ReconstructionEnv], base_seed: int = 0, worker_index: int = 0,
                 reconstruction_metrics: bool = False, planners: list | None = None):
        """`planners`: one per slot, each with reset(env, seed), observe(env) -> {key: (N, ...)} and
        primitives(env, actions (N,)) -> (N,) (colmar.baselines.hints)."""
        if not envs:
            raise ValueError("BatchedEnvs needs at least one environment")
        agent_counts = {len(env.possible_agents) for env in envs}
        if len(agent_counts) != 1:
            raise ValueError(f"all slots must have the same team size, got {sorted(agent_counts)}")
        self.envs = envs
        self.agents = envs[0].possible_agents
        self.base_seed, self.worker_index = base_seed, worker_index
        self.episode_counts = [0] * len(envs)
        self.episode_seeds = [0] * len(envs)  # the seed of each slot's current episode
        self.reconstruction_metrics = reconstruction_metrics
        self.episode_returns = np.zeros((len(envs), len(self.agents)))
        self._last: list[dict] = [{}] * len(envs)
        self.planners = planners
        self._last_planned: list[dict] = [{}] * len(envs)
        # Each slot's actions since its episode began (after the staggering steps): with the episode
        # counters, all it takes to rebuild the slot's exact state (`state`, `restore`).
        self.episode_actions: list[list[np.ndarray]] = [[] for _ in envs]
        self.staggered = True

    @property
    def num_slots(self) -> int:
        return len(self.envs)

    @property
    def num_agents(self) -> int:
        return len(self.agents)

    def _reset_slot(self, slot: int) -> dict:
        seed = episode_seed(self.base_seed, self.worker_index, slot, self.episode_counts[slot])
        self.episode_counts[slot] += 1
        self.episode_seeds[slot] = seed
        self.episode_returns[slot] = 0.0
        self.episode_actions[slot] = []
        observations, _ = self.envs[slot].reset(seed=seed)
        if self.planners:
            self.planners[slot].reset(self.envs[slot], seed)
        return observations

    def _with_planner(self, slot: int, observations: dict) -> dict:
        """Adds the slot planner's per-agent observations. An ended episode has no live agent to plan for:
        its final observation carries those of its last step."""
        if not self.planners:
            return observations
        env = self.envs[slot]
        if env.agents:
            self._last_planned[slot] = self.planners[slot].observe(env)
        return with_planned(observations, self._last_planned[slot])

    def _env_step(self, slot: int, actions: np.ndarray):
        """Step slot `slot` with the policy's (N,) `actions`, through its planner when it has one."""
        env = self.envs[slot]
        primitives = self.planners[slot].primitives(env, actions) if self.planners else actions
        return env.step(dict(zip(self.agents, np.asarray(primitives).tolist())))

    def reset(self, stagger: bool = True) -> dict[str, np.ndarray]:
        """Reset every slot. With `stagger`, slot k first runs k * budget / S random steps so
        that episode ends (and their costly resets) do not all fall on the same step."""
        self.staggered = stagger
        for slot in range(self.num_slots):
            self._start_first_episode(slot)
        return stack_observations(self._last, self.agents)

    def _start_first_episode(self, slot: int) -> None:
        env = self.envs[slot]
        self._last[slot] = self._reset_slot(slot)
        if self.staggered and slot:
            rng = np.random.default_rng(episode_seed(self.base_seed, self.worker_index, slot, 0, STAGGER_STREAM))
            for _ in range(slot * env.config.budget // (self.num_slots + 1)):
                self._last[slot] = env.step({a: int(rng.integers(env.action_space(a).n)) for a in env.agents})[0]
        self._last[slot] = self._with_planner(slot, self._last[slot])

    def state(self) -> dict:
        """What `restore` needs to put every slot back where it is now: episode counters, returns and the
        actions of the running episodes (small: at most T x N integers per slot)."""
        return {"episode_counts": list(self.episode_counts), "episode_returns": self.episode_returns.tolist(),
                "episode_actions": [np.array(actions, np.int64).reshape(-1, self.num_agents).tolist()
                                    for actions in self.episode_actions], "staggered": self.staggered}

    def restore(self, state: dict, on_episode_start=None, before_step=None) -> dict[str, np.ndarray]:
        """Rebuild the slots of `state` by replaying each running episode from its seed (the env is
        deterministic given its seed and actions). `on_episode_start(slot)` and `before_step(slot)` let a
        caller's per-slot planners see the same states again. Returns the stacked current observations."""
        self.staggered = state["staggered"]
        for slot in range(self.num_slots):
            count = state["episode_counts"][slot]
            self.episode_counts[slot] = count - 1
            if count == 1:  # still the first episode, which began with the staggering steps
                self._start_first_episode(slot)
            else:
                self._last[slot] = self._with_planner(slot, self._reset_slot(slot))
            if on_episode_start:
                on_episode_start(slot)
            for actions in state["episode_actions"][slot]:
                if before_step:
                    before_step(slot)
                observations = self._env_step(slot, np.asarray(actions, np.int64))[0]
                self.episode_actions[slot].append(np.asarray(actions, np.int64))
                self._last[slot] = self._with_planner(slot, observations)
            self.episode_returns[slot] = state["episode_returns"][slot]
        return stack_observations(self._last, self.agents)

    def step(self, actions: np.ndarray) -> BatchStep:
        actions = np.asarray(actions).reshape(self.num_slots, self.num_agents)
        rewards = np.zeros((self.num_slots, self.num_agents))
        terminated = np.zeros_like(rewards, dtype=bool)
        truncated = np.zeros_like(rewards, dtype=bool)
        terms = np.zeros((self.num_slots, self.num_agents, len(REWARD_TERMS)))
        coverage, frontier = np.zeros(self.num_slots), np.zeros(self.num_slots)
        result = BatchStep({}, rewards, terminated, truncated, terms, coverage, frontier)
        for slot, env in enumerate(self.envs):
            observations, reward, term, trunc, infos = self._env_step(slot, actions[slot])
            self.episode_actions[slot].append(actions[slot].astype(np.int64))
            observations = self._with_planner(slot, observations)
            for i, agent in enumerate(self.agents):
                rewards[slot, i], terminated[slot, i], truncated[slot, i] = reward[agent], term[agent], trunc[agent]
                terms[slot, i] = [infos[agent]["reward_terms"][name] for name in REWARD_TERMS]
            coverage[slot] = infos[self.agents[0]]["coverage"]
            frontier[slot] = infos[self.agents[0]]["frontier_ratio"]
            self.episode_returns[slot] += rewards[slot]
            if not env.agents:  # the episode ended: keep its last observation, reset in this same step
                result.final_observations[slot] = stack_observations([observations], self.agents)
                episode = env.episode_metrics(with_reconstruction=self.reconstruction_metrics)
                episode.update(episode_reward=float(self.episode_returns[slot].mean()),
                               frontier_ratio=infos[self.agents[0]]["frontier_ratio"], slot=slot)
                result.finished_episodes.append(episode)
                observations = self._with_planner(slot, self._reset_slot(slot))
            self._last[slot] = observations
        result.observations = stack_observations(self._last, self.agents)
        return result
