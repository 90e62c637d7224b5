"""PPO with the COLMAR policy learns: trained beats untrained on fixed evaluation seeds."""

from pathlib import Path

import numpy as np
import pytest
import torch

from colmar.baselines.learned import CheckpointPolicy
from colmar.config import load_config
from colmar.env import ReconstructionEnv
from colmar.train.config import ExperimentConfig
from colmar.train.trainer import Trainer

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "learning.yaml"
EVAL_SEEDS = range(100, 108)
# 40 updates of 2 slots x 64 steps (5,120 agent-steps): half of learning.yaml's samples, half the
# test's time, and the same verdict (reward 15.4 -> 33.5, coverage 24 -> 46 %; with 4 slots 34.5 / 48 %).
OVERRIDES = ["train.slots_per_worker=2"]


def evaluate(policy, config) -> tuple[np.ndarray, np.ndarray]:
    """Episode returns and final coverages of `policy` over the fixed evaluation seeds."""
    env = ReconstructionEnv(config.scenes.eval, config.env)
    returns, coverages = [], []
    for seed in EVAL_SEEDS:
        observations, _ = env.reset(seed=seed)
        policy.reset(env, seed)
        total = 0.0
        while env.agents:
            observations, rewards, *_ = env.step(policy.act(env, observations))
            total += float(np.mean(list(rewards.values())))
        returns.append(total)
        coverages.append(env.coverage.coverage())
    return np.array(returns), np.array(coverages)


def standard_error(values: np.ndarray) -> float:
    return float(values.std(ddof=1) / np.sqrt(len(values)))


def trained_beats_untrained(config, run_dir, pool=None) -> None:
    trainer = Trainer(config, run_dir, pool=pool)
    untrained_path = trainer._save_checkpoint()  # iteration 0: the initial weights
    untrained = CheckpointPolicy(str(untrained_path), "untrained")
    trainer.run(show_progress=False)
    assert trainer.env_steps <= 20_000
    trained = CheckpointPolicy(str(trainer.run_dir / "checkpoints" / f"ckpt_{trainer.iteration:06d}.pt"), "trained")
    torch.manual_seed(0)
    before_reward, before_coverage = evaluate(untrained, config)
    after_reward, after_coverage = evaluate(trained, config)
    margin = 3 * np.hypot(standard_error(before_reward), standard_error(after_reward))
    assert after_reward.mean() >= before_reward.mean() + margin, (before_reward, after_reward)
    assert after_coverage.mean() >= before_coverage.mean() + 3.0, (before_coverage, after_coverage)


@pytest.mark.timeout(1500)
def test_trained_policy_beats_untrained_within_20k_agent_steps(tmp_path):
    trained_beats_untrained(load_config(ExperimentConfig, CONFIG, OVERRIDES), tmp_path / "run")


@pytest.mark.slow
@pytest.mark.timeout(1500)
def test_async_mode_learns_too(tmp_path):
    """Issue 15: two Ray workers, the learner consuming fragments as they come with a policy lag of at most 1
    (PPO's clipped ratio on the behaviour log-probs corrects it); the same samples, the same verdict."""
    import ray

    from cluster.runtime import RayWorkerPool

    config = load_config(ExperimentConfig, CONFIG, ["train.workers=2", "train.slots_per_worker=1", "train.mode=async",
                                                    "train.max_policy_lag=1"])
    ray.init(address="local", num_cpus=2, include_dashboard=False, namespace="colmar")
    try:
        trained_beats_untrained(config, tmp_path / "run", pool=RayWorkerPool(config))
    finally:
        ray.shutdown()


@pytest.mark.slow
@pytest.mark.timeout(1500)
def test_a_bfloat16_update_learns_too(tmp_path):
    """ppo.autocast: bfloat16 (issue 15: the update ~30 % cheaper on one thread): the same samples, the same
    verdict."""
    trained_beats_untrained(load_config(ExperimentConfig, CONFIG, [*OVERRIDES, "ppo.autocast=bfloat16"]),
                            tmp_path / "run")


@pytest.mark.slow  # 3 min; the teacher's loss and its resume are in test_ppo / test_train, pure PPO learns below
@pytest.mark.timeout(1500)
def test_teacher_assisted_run_beats_the_untrained_policy(tmp_path):
    # The greedy teacher (map information gain) on the same 40 updates; its weight stays 1 throughout.
    config = load_config(ExperimentConfig, CONFIG, [*OVERRIDES, "teacher.method=greedy",
                                                    "teacher.anneal_iterations=0"])
    trainer = Trainer(config, tmp_path / "run")
    untrained = CheckpointPolicy(str(trainer._save_checkpoint()), "untrained")
    rows = trainer.run(show_progress=False)
    trained = CheckpointPolicy(str(trainer.run_dir / "checkpoints" / f"ckpt_{trainer.iteration:06d}.pt"), "trained")
    # The policy moved toward the teacher: the probability it gives the teacher's action rose.
    assert np.mean([r["teacher_prob"] for r in rows[-5:]]) > np.mean([r["teacher_prob"] for r in rows[:3]]) + 0.05
    assert all(r["distill_weight"] == 1.0 for r in rows)
    torch.manual_seed(0)
    _, before_coverage = evaluate(untrained, config)
    _, after_coverage = evaluate(trained, config)
    assert after_coverage.mean() >= before_coverage.mean() + 5.0, (before_coverage, after_coverage)
