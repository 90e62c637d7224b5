"""Rollout collection: what one rollout worker does, with no Ray in it.

A `RolloutCollector` hosts S scene slots (`BatchedEnvs`), runs the shared policy
on the CPU with one batched forward over all S x N agents per step, and returns
fixed-length time-major `Fragment`s. Every fragment carries the policy version it
was collected with so the learner can reject stale ones.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import torch

from colmar.baselines import make_policy
from colmar.baselines.hints import policy_num_actions, slot_planner
from colmar.baselines.oracle import deviation_gains, goal_view_choices
from colmar.env import ReconstructionEnv
from colmar.env.batched import BatchedEnvs
from colmar.env.primitives import num_primitives
from colmar.env.reconstruction import REWARD_TERMS
from colmar.errors import ConfigError
from colmar.policy import ColmarPolicy
from colmar.scenes.spec import parse_scene_specs
from colmar.stages import CLOCK, stage
from colmar.train.config import ExperimentConfig


def build_policy(config: ExperimentConfig) -> ColmarPolicy:
    if config.policy.action_masking and not config.env.action_mask:
        raise ConfigError("policy.action_masking: true needs env.action_mask: true (the mask is an observation)")
    return ColmarPolicy(config.policy, config.env.observation.map_size, config.env.observation.pose_history,
                        policy_num_actions(config.policy, num_primitives(config.env.stay_action)))


def batched_envs(config: ExperimentConfig, worker_index: int = 0, **options) -> BatchedEnvs:
    """The S scene slots of one rollout worker, each with its planner when the policy has one (hints, goals)."""
    sources = parse_scene_specs(config.scenes.train)
    envs = [ReconstructionEnv(sources, config.env) for _ in range(config.train.slots_per_worker)]
    planners = [slot_planner(config.policy) for _ in envs]
    return BatchedEnvs(envs, base_seed=config.train.seed, worker_index=worker_index,
                       planners=planners if planners[0] else None, **options)


def encode_spatial(spatial: np.ndarray) -> np.ndarray:
    """Spatial channels in [0, 1] as uint8: 4x smaller fragments; one-hot channels stay exact."""
    return np.rint(spatial * 255.0).astype(np.uint8)


def observation_tensors(observations: dict[str, np.ndarray], device="cpu") -> dict[str, torch.Tensor]:
    """Network inputs from stacked observations: float32 tensors, but uint8 spatial channels, which the
    network itself turns back into [0, 1] (`ColmarPolicy.features`, the one decode)."""
    return {key: torch.as_tensor(value, device=device) if value.dtype == np.uint8
            else torch.as_tensor(value, device=device).float() for key, value in observations.items()}


@dataclass
class Fragment:
    """T steps of S slots x N agents, time-major with B = S * N columns (slot-major)."""

    observations: dict[str, np.ndarray]  # (T, B, ...), spatial as uint8
    actions: np.ndarray  # (T, B) int64
    logprobs: np.ndarray  # (T, B) float32
    values: np.ndarray  # (T, B) float32
    rewards: np.ndarray  # (T, B) float32
    reward_terms: np.ndarray  # (T, B, len(REWARD_TERMS)) float32
    terminated: np.ndarray  # (T, B) bool
    truncated: np.ndarray  # (T, B) bool
    bootstrap_values: np.ndarray  # (T, B) V(final observation) where truncated, else 0
    last_values: np.ndarray  # (B,) V of the observation after the fragment
    coverage: np.ndarray  # (T, S) team coverage % per step (map quality)
    frontier_ratio: np.ndarray  # (T, S)
    policy_version: int
    worker_index: int
    collect_seconds: float
    episodes: list[dict] = field(default_factory=list)
    teacher_actions: np.ndarray | None = None  # (T, B) int64: the teacher's action at each agent-step (teacher.method)
    deviation_gains: np.ndarray | None = None  # (T, B) GT coverage points of leaving the hint (teacher.deviation_weight)
    stage_seconds: dict[str, float] = field(default_factory=dict)  # exclusive seconds per stage (colmar.stages)
    cpu_seconds: float = 0.0  # the worker process's CPU time (all its threads) while collecting

    @property
    def cores_used(self) -> float:
        """CPU seconds per wall second of the collection: above a worker's reserved CPUs, workers contend."""
        return self.cpu_seconds / self.collect_seconds if self.collect_seconds > 0 else 0.0

    @property
    def agent_steps(self) -> int:
        return int(self.actions.size)

    @property
    def steps_per_s(self) -> float:
        """Agent-steps per second on the worker's own clock (its collection alone, no transfer or wait)."""
        return self.agent_steps / self.collect_seconds


class RolloutCollector:
    def __init__(self, config: ExperimentConfig, worker_index: int = 0):
        torch.set_num_threads(config.train.torch_threads)
        self.config, self.worker_index = config, worker_index
        self.envs = batched_envs(config, worker_index)
        if config.train.preload_scenes:
            for env in self.envs.envs:
                env.preload_scenes()
        self.model = build_policy(config).eval()
        self.policy_version = -1
        self.generator = torch.Generator().manual_seed(config.train.seed * 1_000_003 + worker_index)
        self.observations = self.envs.reset()
        # A teacher that is the hint's planner is already run for every observation: its action is the hint.
        self.teacher_is_hint = config.teacher.method == config.policy.hint != "none"
        # A goal policy's teacher picks among the same candidates its planner ranked (goal_view_choices).
        self.teacher_is_goal_oracle = config.policy.actions == "frontier-goals" and config.teacher.method == "oracle"
        self.teachers = None
        if config.teacher.method != "none" and not (self.teacher_is_hint or self.teacher_is_goal_oracle):
            self.teachers = [make_policy(config.teacher.method) for _ in self.envs.envs]
            for slot in range(self.envs.num_slots):
                self._teacher_reset(slot)

    def _teacher_actions(self) -> np.ndarray:
        """(S*N,) what each slot's teacher would do in the env's current state (it reads, never steps, the env)."""
        if self.teacher_is_hint:
            return self.observations["hint"].argmax(-1)
        if self.teacher_is_goal_oracle:
            with stage("teacher"):
                return np.concatenate([goal_view_choices(env, self.envs.planners[slot])
                                       for slot, env in enumerate(self.envs.envs)])
        with stage("teacher"):  # one call per slot: a planning teacher's state advances with each call
            return np.concatenate([self._teacher_act(slot) for slot in range(self.envs.num_slots)])

    def _deviation_gains(self, actions: np.ndarray) -> np.ndarray:
        """(S*N,) `deviation_gains` of each slot's agents for `actions` in the envs' current states."""
        slots, agents = self.envs.num_slots, self.envs.num_agents
        hints = self.observations["hint"].argmax(-1).reshape(slots, agents)
        with stage("deviation"):
            return np.concatenate([deviation_gains(env, actions.reshape(slots, agents)[slot], hints[slot])
                                   for slot, env in enumerate(self.envs.envs)])

    def _teacher_act(self, slot: int) -> np.ndarray:
        actions = self.teachers[slot].act(self.envs.envs[slot], None)
        return np.array([actions[agent] for agent in self.envs.agents], dtype=np.int64)

    def _teacher_reset(self, slot: int) -> None:
        self.teachers[slot].reset(self.envs.envs[slot], self.envs.episode_seeds[slot])

    def state(self) -> dict:
        """Everything `restore` needs for the next fragment to be the one this collector would collect next."""
        return {"envs": self.envs.state(), "generator": self.generator.get_state()}

    def restore(self, state: dict) -> None:
        """Continue from `state` exactly (a resumed run): each slot replays its running episode from its seed,
        the teachers seeing every state again, and the sampling generator takes up where it stopped."""
        hooks = dict(on_episode_start=self._teacher_reset, before_step=self._teacher_act) if self.teachers else {}
        self.observations = self.envs.restore(state["envs"], **hooks)
        self.generator.set_state(state["generator"])

    def set_weights(self, weights: dict[str, torch.Tensor], version: int) -> None:
        self.model.load_state_dict(weights)
        self.policy_version = version

    def _act(self, observations: dict[str, np.ndarray]):
        with stage("policy"):
            actions, logprobs, values = self.model.act(observation_tensors(observations), self.generator)
            return actions.numpy(), logprobs.numpy(), values.numpy()

    def collect(self, steps: int) -> Fragment:
        started, cpu_started = time.perf_counter(), time.process_time()
        CLOCK.take()  # stages since the last fragment (e.g. the stagger steps of the first reset) are not its own
        slots, agents = self.envs.num_slots, self.envs.num_agents
        width = slots * agents
        stored = {key: [] for key in self.observations}
        arrays = {name: np.zeros((steps, width), np.float32) for name in
                  ("logprobs", "values", "rewards", "bootstrap_values")}
        actions = np.zeros((steps, width), np.int64)
        terminated = np.zeros((steps, width), bool)
        truncated = np.zeros((steps, width), bool)
        terms = np.zeros((steps, width, len(REWARD_TERMS)), np.float32)
        coverage, frontier = np.zeros((steps, slots)), np.zeros((steps, slots))
        with_teacher = self.teachers is not None or self.teacher_is_hint or self.teacher_is_goal_oracle
        teacher_actions = np.zeros((steps, width), np.int64) if with_teacher else None
        deviation_weight = self.config.teacher.deviation_weight
        deviations = np.zeros((steps, width), np.float32) if deviation_weight else None
        episodes: list[dict] = []
        for t in range(steps):
            with stage("pack"):
                for key, value in self.observations.items():
                    stored[key].append(encode_spatial(value) if key == "spatial" else value.astype(np.float32))
            actions[t], arrays["logprobs"][t], arrays["values"][t] = self._act(self.observations)
            if with_teacher:
                teacher_actions[t] = self._teacher_actions()
            if deviations is not None:
                deviations[t] = self._deviation_gains(actions[t])
            result = self.envs.step(actions[t].reshape(slots, agents))
            if self.teachers:
                for slot in result.final_observations:  # that slot reset in this step: a new episode for its teacher
                    self._teacher_reset(slot)
            arrays["rewards"][t] = result.rewards.reshape(-1)
            if deviations is not None:
                arrays["rewards"][t] += deviation_weight * deviations[t]
            terminated[t], truncated[t] = result.terminated.reshape(-1), result.truncated.reshape(-1)
            terms[t] = result.reward_terms.reshape(width, -1)
            coverage[t], frontier[t] = result.coverage, result.frontier_ratio
            for slot, final in result.final_observations.items():
                if result.truncated[slot].any():  # bootstrap the cut-off episode with V(final observation)
                    _, _, final_values = self._act(final)
                    arrays["bootstrap_values"][t, slot * agents:(slot + 1) * agents] = final_values
            for episode in result.finished_episodes:
                episode["worker"] = self.worker_index
            episodes.extend(result.finished_episodes)
            self.observations = result.observations
        _, _, last_values = self._act(self.observations)
        with stage("pack"):
            observations = {key: np.stack(values) for key, values in stored.items()}
        return Fragment(
            observations=observations, actions=actions,
            logprobs=arrays["logprobs"], values=arrays["values"], rewards=arrays["rewards"], reward_terms=terms,
            terminated=terminated, truncated=truncated, bootstrap_values=arrays["bootstrap_values"],
            last_values=last_values.astype(np.float32), coverage=coverage, frontier_ratio=frontier,
            policy_version=self.policy_version, worker_index=self.worker_index,
            collect_seconds=time.perf_counter() - started, episodes=episodes, teacher_actions=teacher_actions,
            deviation_gains=deviations,
            stage_seconds=CLOCK.take(), cpu_seconds=time.process_time() - cpu_started)
