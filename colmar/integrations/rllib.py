"""Train on COLMAR's env with RLlib's PPO (new API stack) instead of `colmar train`.

Optional: `pip install 'colmar[rllib]'` (RLlib of COLMAR's Ray version). Three pieces, each one job:

- `ColmarMultiAgentEnv`: `ReconstructionEnv` of a COLMAR experiment config as an RLlib `MultiAgentEnv`:
  seeded episodes (episode k of env runner w, sub-env v is seeded as in `colmar train`), a fixed agent
  order, every agent mapped to the one shared module `SHARED_POLICY`, and the policy's planner when it has
  one (`policy.hint`'s `hint`; `policy.actions: frontier-goals`' goal choices, which the planner drives).
- `ColmarRLModule`: `ColmarPolicy` as a `TorchRLModule` with the value-function API, on the env's dict
  observations as they are (no flattening).
- `ppo_config`: the COLMAR config's hyper-parameters as an RLlib `PPOConfig`; `export_rllib_policy`
  writes the trained module as a COLMAR policy file, for `colmar evaluate --methods ckpt:PATH`.

    from colmar.integrations.rllib import ppo_config, export_rllib_policy
    algo = ppo_config(load_config(ExperimentConfig, "configs/ci.yaml")).build_algo()
    for _ in range(2):
        algo.train()
    export_rllib_policy(algo, "runs/rllib.pt")
"""

from __future__ import annotations

import json

import numpy as np
from gymnasium import spaces
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.apis import ValueFunctionAPI
from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
from ray.rllib.core.rl_module.rl_module import RLModuleSpec
from ray.rllib.core.rl_module.torch import TorchRLModule
from ray.rllib.env.multi_agent_env import MultiAgentEnv
from ray.tune.registry import register_env

from colmar.baselines.hints import policy_num_actions, slot_planner
from colmar.config import from_dict, to_dict
from colmar.env import ReconstructionEnv
from colmar.env.batched import episode_seed, with_planned
from colmar.policy.pretrained import write_policy_file
from colmar.scenes.spec import parse_scene_specs
from colmar.train.config import ExperimentConfig
from colmar.train.rollouts import build_policy

ENV_NAME = "colmar"
SHARED_POLICY = "shared"


def _experiment(config_dict: dict) -> ExperimentConfig:
    return from_dict(ExperimentConfig, config_dict["experiment"])


class ColmarMultiAgentEnv(MultiAgentEnv):
    """One COLMAR episode stream for RLlib; `env_config` is `{"experiment": to_dict(ExperimentConfig)}`
    (RLlib adds `worker_index` and `vector_index` when it builds the env through `register_env`)."""

    def __init__(self, env_config: dict):
        super().__init__()
        self.experiment = _experiment(env_config)
        self.env = ReconstructionEnv(parse_scene_specs(self.experiment.scenes.train), self.experiment.env)
        self.worker_index = int(getattr(env_config, "worker_index", 0))
        self.vector_index = int(getattr(env_config, "vector_index", 0))
        self.planner = slot_planner(self.experiment.policy)
        self.possible_agents = list(self.env.possible_agents)
        self.agents = []
        observation = self.env.observation_space(self.possible_agents[0])
        action = self.env.action_space(self.possible_agents[0])
        if self.planner:
            observation = spaces.Dict({**observation.spaces, **self.planner.observation_spaces(action.n)})
            action = spaces.Discrete(policy_num_actions(self.experiment.policy, action.n))
        self.observation_spaces = {agent: observation for agent in self.possible_agents}
        self.action_spaces = {agent: action for agent in self.possible_agents}
        self._base_seed, self._episodes = self.experiment.train.seed, 0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:  # RLlib seeds the first reset of each sub-env; the episodes after it follow
            self._base_seed, self._episodes = seed, 0
        episode = episode_seed(self._base_seed, self.worker_index, self.vector_index, self._episodes)
        self._episodes += 1
        observations, infos = self.env.reset(seed=episode, options=options)
        if self.planner:
            self.planner.reset(self.env, episode)
        self.agents = list(self.env.agents)
        return self._with_planner(observations), infos

    def step(self, action_dict: dict):
        if self.planner:
            actions = np.array([action_dict[agent] for agent in self.env.agents])
            mask = self._last_planned.get("goal_mask")
            if mask is not None:  # RLlib's env check samples all of Discrete(K): a goal not on offer keeps the planner's
                actions = np.where(mask[np.arange(len(actions)), actions] > 0.5, actions, 0)
            action_dict = dict(zip(self.env.agents, self.planner.primitives(self.env, actions).tolist()))
        observations, rewards, terminated, truncated, infos = self.env.step(action_dict)
        self.agents = list(self.env.agents)
        terminated["__all__"] = all(terminated.values())
        truncated["__all__"] = all(truncated.values())
        return self._with_planner(observations), rewards, terminated, truncated, infos

    def _with_planner(self, observations: dict) -> dict:
        """Adds the planner's per-agent observations; an ended episode's last observation carries its last step's."""
        if not self.planner:
            return observations
        if self.env.agents:
            self._last_planned = self.planner.observe(self.env)
        return with_planned(observations, self._last_planned)


class ColmarRLModule(TorchRLModule, ValueFunctionAPI):
    """`ColmarPolicy` (DESIGN.md's network) behind RLlib's module API; `model_config` is
    `{"experiment": to_dict(ExperimentConfig)}`. `self.policy` is the COLMAR network itself."""

    def setup(self):
        self.policy = build_policy(_experiment(self.model_config))

    def _forward(self, batch: dict, **kwargs) -> dict:
        observations = batch[Columns.OBS]
        h = self.policy.features(observations)
        return {Columns.ACTION_DIST_INPUTS: self.policy.policy_logits(h, observations)}

    def _forward_train(self, batch: dict, **kwargs) -> dict:
        observations = batch[Columns.OBS]
        h = self.policy.features(observations)
        return {Columns.ACTION_DIST_INPUTS: self.policy.policy_logits(h, observations), Columns.EMBEDDINGS: h}

    def compute_values(self, batch: dict, embeddings=None):
        if embeddings is None:
            embeddings = self.policy.features(batch[Columns.OBS])
        return self.policy.value(embeddings)


def register() -> None:
    """Make `ENV_NAME` an RLlib env name (done by `ppo_config`; call it in processes that build envs by name)."""
    register_env(ENV_NAME, ColmarMultiAgentEnv)


def ppo_config(experiment: ExperimentConfig) -> PPOConfig:
    """RLlib PPO with `experiment`'s env, network and hyper-parameters: one update per `train_batch_size`
    of workers x slots x rollout_steps x agents agent-steps, as in `colmar train`."""
    register()
    ppo, train = experiment.ppo, experiment.train
    as_dict = {"experiment": to_dict(experiment)}
    agent_steps = experiment.agent_steps_per_update()
    return (
        PPOConfig()
        .environment(ENV_NAME, env_config=as_dict)
        .env_runners(num_env_runners=train.workers, num_envs_per_env_runner=train.slots_per_worker,
                     rollout_fragment_length=ppo.rollout_steps, num_cpus_per_env_runner=train.worker_cpus)
        .multi_agent(policies={SHARED_POLICY}, policy_mapping_fn=lambda agent_id, episode, **kwargs: SHARED_POLICY)
        .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={
            SHARED_POLICY: RLModuleSpec(module_class=ColmarRLModule, model_config=as_dict)}))
        .training(lr=ppo.lr, gamma=ppo.gamma, lambda_=ppo.gae_lambda, clip_param=ppo.clip_coef,
                  entropy_coeff=ppo.ent_coef, vf_loss_coeff=ppo.vf_coef, num_epochs=ppo.update_epochs,
                  train_batch_size_per_learner=agent_steps, minibatch_size=agent_steps // ppo.num_minibatches,
                  grad_clip=ppo.max_grad_norm or None, grad_clip_by="global_norm", use_kl_loss=False,
                  vf_clip_param=float("inf") if not ppo.clip_vloss else ppo.clip_coef)
        .debugging(seed=train.seed)
    )


def export_rllib_policy(algo, out, act: str = "sample"):
    """The shared module of RLlib algorithm `algo` as a COLMAR policy file at `out` (returned), with the
    COLMAR config it was built from: `colmar evaluate --methods ckpt:OUT` runs it like any other."""
    module = algo.get_module(SHARED_POLICY)
    experiment = _experiment(module.model_config)
    agent_steps = algo.metrics.peek(("env_runners", "num_module_steps_sampled_lifetime", SHARED_POLICY), default=0)
    state = {key: value.detach().cpu() for key, value in module.policy.state_dict().items()}
    return write_policy_file(out, json.dumps(to_dict(experiment)), state, algo.iteration, agent_steps, act)
