"""The RLlib adapter (colmar.integrations.rllib): `make test-rllib` installs the `rllib` extra and runs these.

Real RLlib PPO on a real local Ray, on the CI-sized config; the trained module is exported as a COLMAR
policy file and evaluated by `colmar evaluate`, as a user would.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.rllib
pytest.importorskip("ray.rllib", reason="the rllib extra is not installed (make test-rllib installs it)")

ROOT = Path(__file__).resolve().parents[1]
CI_CONFIG = ROOT / "configs" / "ci.yaml"


def ci_experiment(*overrides):
    from colmar.config import load_config
    from colmar.train.config import ExperimentConfig

    return load_config(ExperimentConfig, CI_CONFIG, ["tracking.wandb_mode=disabled", *overrides])


def test_the_env_passes_rllib_and_pettingzoo_checks_with_seeded_repeatable_episodes():
    from ray.rllib.utils.pre_checks.env import check_multiagent_environments

    from colmar.config import to_dict
    from colmar.integrations.rllib import ColmarMultiAgentEnv

    env_config = {"experiment": to_dict(ci_experiment("policy.hint=frontier"))}
    env = ColmarMultiAgentEnv(env_config)
    check_multiagent_environments(env)

    def first_steps(env):
        observations, _ = env.reset(seed=7)
        trace = [observations["agent_0"]["hint"].argmax()]
        for _ in range(3):
            observations, *_ = env.step({agent: 0 for agent in env.agents})
            trace.append(float(observations["agent_1"]["pose"].sum()))
        return trace

    assert env.agents == ["agent_0", "agent_1"]  # a fixed agent order
    assert first_steps(env) == first_steps(ColmarMultiAgentEnv(env_config))
    assert set(env.observation_spaces["agent_0"].spaces) == {"spatial", "pose", "pose_history", "hint"}


def test_a_goal_policys_env_offers_goals_and_steps_through_the_planner():
    from ray.rllib.utils.pre_checks.env import check_multiagent_environments

    from colmar.config import to_dict
    from colmar.integrations.rllib import ColmarMultiAgentEnv

    env = ColmarMultiAgentEnv({"experiment": to_dict(ci_experiment("policy.actions=frontier-goals"))})
    check_multiagent_environments(env)
    assert env.action_spaces["agent_0"].n == 4
    assert {"goal_features", "goal_mask"} <= set(env.observation_spaces["agent_0"].spaces)
    observations, _ = env.reset(seed=7)
    for _ in range(3):  # the planner's own goal at every decision: the planner drives
        observations, *_ = env.step({agent: 0 for agent in env.agents})
    assert observations["agent_0"]["goal_mask"][0] == 1.0


def test_two_rllib_ppo_iterations_then_colmar_evaluate_runs_the_exported_policy(tmp_path):
    import ray
    import torch

    from cluster import session as ray_session
    from colmar.integrations.rllib import SHARED_POLICY, export_rllib_policy, ppo_config

    experiment = ci_experiment()
    ray_session.connect(num_cpus=2)
    try:
        algo = ppo_config(experiment).build_algo()
        module = algo.get_module(SHARED_POLICY)
        before = {key: value.clone() for key, value in module.policy.state_dict().items()}
        results = [algo.train() for _ in range(2)]
        path = export_rllib_policy(algo, tmp_path / "rllib.pt")
        algo.stop()
    finally:
        ray.shutdown()

    per_update = experiment.ppo.rollout_steps * experiment.env.num_agents * experiment.train.slots_per_worker
    assert results[-1]["env_runners"]["num_module_steps_sampled_lifetime"][SHARED_POLICY] >= 2 * per_update
    payload = torch.load(path, weights_only=True)
    changed = [key for key, value in payload["learner"]["model"].items() if not torch.equal(value, before[key])]
    assert changed, "two PPO updates left every weight as it was"
    assert payload["iteration"] == 2 and payload["env_steps"] >= 2 * per_update

    out = tmp_path / "eval"
    command = [sys.executable, "-m", "colmar", "evaluate", "--methods", f"ckpt:{path}@rllib-ppo",
               "--scenes", experiment.scenes.eval, "--agents", "2", "--budget", "8", "--seeds", "1",
               "--out", str(out), "sensor.width=32", "sensor.height=32", "observation.map_size=32",
               "observation.ego_extent=4.0"]
    finished = subprocess.run(command, capture_output=True, text=True, timeout=600,
                              env={**os.environ, "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"})
    assert finished.returncode == 0, finished.stderr[-2000:]
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert [row["method"] for row in rows] == [f"ckpt:{path}@rllib-ppo"]
    assert rows[0]["steps"] == 8 and rows[0]["coverage"] > 0


def test_bench_train_puts_rllib_beside_colmar_train_on_the_same_config(capsys):
    from colmar.app.cli import main

    assert main(["bench", "train", "--config", str(CI_CONFIG), "--iterations", "3", "--rllib", "--json"]) == 0
    payload = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert payload["rllib_steps_per_s"] > 0 and payload["train_steps_per_s"] > 0
    assert payload["train_over_rllib"] == pytest.approx(payload["train_steps_per_s"] / payload["rllib_steps_per_s"],
                                                        rel=0.01)
