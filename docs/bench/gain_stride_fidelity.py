"""Reward fidelity of `reward.gain_stride` (docs/results.md, session 19).

The frontier planner's (or random) actions at stride 1, replayed at strides 2 and 4 on the same scene and
seed (the moves do not depend on the reward, so the poses are the same); prints the coverage term's
correlation and mean absolute difference against stride 1, and the episode return.
Run: .venv/bin/python docs/bench/gain_stride_fidelity.py
"""

import numpy as np

from colmar.baselines import RandomPolicy
from colmar.baselines.frontier import FrontierPolicy
from colmar.env.config import EnvConfig, RewardConfig
from colmar.env.reconstruction import ReconstructionEnv

STEPS = 100


def replay(scene: str, stride: int, actions=None, method: str = "frontier", seed: int = 0):
    """(STEPS, N, 2) [reward, coverage term] per agent-step, and the actions taken."""
    config = EnvConfig(num_agents=2, budget=STEPS, end_without_frontier=False,
                       reward=RewardConfig(gain_stride=stride))
    env = ReconstructionEnv(scene, config)
    observations, _ = env.reset(seed=seed)
    policy = FrontierPolicy() if method == "frontier" else RandomPolicy()
    policy.reset(env, seed)
    terms, taken = [], []
    for step in range(STEPS):
        step_actions = actions[step] if actions else policy.act(env, observations)
        taken.append(step_actions)
        observations, rewards, _, _, infos = env.step(step_actions)
        terms.append([[rewards[agent], infos[agent]["reward_terms"]["coverage"]] for agent in step_actions])
    return np.array(terms), taken


for scene in ("procedural:1000000", "procedural:1000003"):
    for method in ("frontier", "random"):
        exact, actions = replay(scene, 1, method=method)
        for stride in (2, 4):
            coarse, _ = replay(scene, stride, actions)
            a, b = exact[..., 1].ravel(), coarse[..., 1].ravel()
            print(f"{scene} {method} stride {stride}: coverage term corr {np.corrcoef(a, b)[0, 1]:.3f}, "
                  f"mean |diff| {np.abs(a - b).mean():.4f} (mean term {a.mean():.4f}); "
                  f"return {coarse[..., 0].sum():.1f} vs {exact[..., 0].sum():.1f}")
