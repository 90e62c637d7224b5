"""A trained checkpoint behind the same policy interface as the baselines (`ckpt:PATH[@label]`)."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import torch

from colmar.baselines.hints import slot_planner
from colmar.config import from_dict, to_dict
from colmar.errors import ColmarError
from colmar.train.checkpoint import load_checkpoint
from colmar.train.config import ExperimentConfig
from colmar.train.rollouts import build_policy, observation_tensors


def parse_checkpoint_method(method: str) -> tuple[str, str]:
    """`ckpt:PATH[@label]` -> (PATH, label); the label defaults to the method string."""
    body = method[len("ckpt:"):]
    path, _, label = body.rpartition("@") if "@" in body else (body, "", "")
    if not path:
        raise ColmarError(f"method {method!r}: expected ckpt:PATH[@label]")
    return path, label or method


class CheckpointPolicy:
    """The shared actor of a training checkpoint; every live agent samples from it independently."""

    def __init__(self, path: str, label: str | None = None, greedy: bool | None = None, adopt_inputs: bool = False):
        """`greedy`: act by the argmax instead of sampling (default: as the file says, `export_policy`'s
        `act`; a training checkpoint samples). `adopt_inputs`: episodes run with the sensor, map and
        observation settings the policy was trained with (`env_config_for`), whatever the caller's; else a
        caller whose differ gets `check_env_config`'s error. With `policy.hint` or `policy.actions`, the planner
        runs here."""
        payload = load_checkpoint(path)
        self.adopt_inputs = adopt_inputs
        self.path = path
        self.config = from_dict(ExperimentConfig, json.loads(payload["config"]))
        self.model = build_policy(self.config).eval()
        self.model.load_state_dict(payload["learner"]["model"])
        self.name = label or f"ckpt:{path}"
        self.greedy = payload.get("act") == "argmax" if greedy is None else greedy
        self.generator = torch.Generator()
        self.planner = slot_planner(self.config.policy)

    def env_config_for(self, config):
        """The env config an episode runs with: `config`, with the trained inputs when `adopt_inputs`."""
        if not self.adopt_inputs:
            return config
        trained = self.config.env
        return replace(config, sensor=trained.sensor, map=trained.map, observation=trained.observation,
                       stay_action=trained.stay_action, action_mask=trained.action_mask)

    def check_env_config(self, used) -> None:
        """A ColmarError listing, as overrides, every setting the policy's inputs depend on that
        differs from its training (observation, the stay action, the depth image size, the action mask
        of a masking policy)."""
        trained = self.config.env
        settings = {f"observation.{key}": (value, getattr(used.observation, key))
                    for key, value in to_dict(trained.observation).items()}
        settings["stay_action"] = (trained.stay_action, used.stay_action)
        if self.config.policy.action_masking:
            settings["action_mask"] = (True, used.action_mask)
        settings.update({f"sensor.{key}": (getattr(trained.sensor, key), getattr(used.sensor, key))
                         for key in ("width", "height")})
        differ = {key: pair for key, pair in settings.items() if pair[0] != pair[1]}
        if differ:
            def text(value):
                return str(value).lower() if isinstance(value, bool) else str(value)

            raise ColmarError(f"checkpoint {self.path} was trained with other inputs than this evaluation gives; add "
                              f"{' '.join(f'{key}={text(trained)}' for key, (trained, _) in differ.items())} (now "
                              f"{', '.join(f'{key}={text(now)}' for key, (_, now) in differ.items())})")

    def reset(self, env, seed: int) -> None:
        self.check_env_config(env.config)
        self.generator.manual_seed(int(np.random.SeedSequence([seed, 0x434B5054]).generate_state(1)[0]))
        if self.planner:
            self.planner.reset(env, seed)

    def act(self, env, observations: dict) -> dict[str, int]:
        agents = list(env.agents)
        batch = {key: np.stack([observations[agent][key] for agent in agents]) for key in observations[agents[0]]}
        if self.planner:
            batch.update(self.planner.observe(env))
        actions, _, _ = self.model.act(observation_tensors(batch), self.generator, greedy=self.greedy)
        primitives = self.planner.primitives(env, actions.numpy()) if self.planner else actions.numpy()
        return dict(zip(agents, np.asarray(primitives).tolist()))
