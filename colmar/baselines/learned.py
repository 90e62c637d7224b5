"""A trained checkpoint behind the same policy interface as the baselines (`ckpt:PATH[@label]`)."""

from __future__ import annotations

import json

import numpy as np
import torch

from colmar.config import from_dict
from colmar.errors import ColmarError
from colmar.train.checkpoint import load_checkpoint
from colmar.train.config import ExperimentConfig
from colmar.train.rollouts import build_policy, decode_observations


def parse_checkpoint_method(method: str) -> tuple[str, str]:
    """`ckpt:PATH[@label]` -> (PATH, label); the label defaults to the method string."""
    body = method[len("ckpt:"):]
    path, _, label = body.rpartition("@") if "@" in body else (body, "", "")
    if not path:
        raise ColmarError(f"method {method!r}: expected ckpt:PATH[@label]")
    return path, label or method


class CheckpointPolicy:
    """The shared actor of a training checkpoint; every live agent samples from it independently."""

    def __init__(self, path: str, label: str | None = None, greedy: bool = False):
        payload = load_checkpoint(path)
        self.config = from_dict(ExperimentConfig, json.loads(payload["config"]))
        self.model = build_policy(self.config).eval()
        self.model.load_state_dict(payload["learner"]["model"])
        self.name = label or f"ckpt:{path}"
        self.greedy = greedy
        self.generator = torch.Generator()

    def _check_env(self, env) -> None:
        trained, used = self.config.env, env.config
        for key in ("observation", "stay_action"):
            if getattr(trained, key) != getattr(used, key):
                raise ColmarError(f"{self.name}: the checkpoint was trained with env.{key}={getattr(trained, key)!r}, "
                                  f"the evaluation uses {getattr(used, key)!r}")
        if (trained.sensor.width, trained.sensor.height) != (used.sensor.width, used.sensor.height):
            raise ColmarError(f"{self.name}: trained on {trained.sensor.width}x{trained.sensor.height} depth, "
                              f"evaluated on {used.sensor.width}x{used.sensor.height}")

    def reset(self, env, seed: int) -> None:
        self._check_env(env)
        self.generator.manual_seed(int(np.random.SeedSequence([seed, 0x434B5054]).generate_state(1)[0]))

    def act(self, env, observations: dict) -> dict[str, int]:
        agents = list(env.agents)
        batch = {key: np.stack([observations[agent][key] for agent in agents]) for key in observations[agents[0]]}
        actions, _, _ = self.model.act(decode_observations(batch), self.generator, greedy=self.greedy)
        return dict(zip(agents, actions.tolist()))
