"""Diagnostic (session 33): how sharp the per-step GT oracle's label is. Runs the oracle baseline and records, at
each agent's decision, the GT samples each of the 10 primitives' views would newly see (before an earlier
agent's view is discounted): how often all are zero (the oracle then picks at random), the best ties, or the
best is within 10 % of the second. Run from the repository root:
python docs/runs/colmar-t50-kickstart/oracle_ties.py BUDGET SCENES SEEDS (N = 2, one process)."""
import sys
from dataclasses import replace

import numpy as np

import colmar.baselines.oracle as oracle
import colmar.rollout as rollout
from colmar.env import EnvConfig
from colmar.scenes.spec import parse_scene_specs

gains_per_decision = []  # (10,) newly seen GT samples per primitive, one per agent decision
newly_visible = oracle.newly_visible


def recording_newly_visible(env, poses, points):
    seen = newly_visible(env, poses, points)
    if len(poses) == 10:  # the oracle's per-primitive candidates (a goal or deviation count has fewer)
        gains_per_decision.append(seen.sum(axis=1))
    return seen


def main() -> None:
    oracle.newly_visible = recording_newly_visible
    budget, scenes, seeds = int(sys.argv[1]), parse_scene_specs(sys.argv[2]), int(sys.argv[3])
    for source in scenes:
        for seed in range(seeds):
            row = rollout.run_episode("oracle", [source], replace(EnvConfig(), num_agents=2, budget=budget), seed)
            print(source.name, seed, f"coverage {row['coverage']:.1f}", flush=True)
    top = np.sort(np.array(gains_per_decision, dtype=float), axis=1)[:, ::-1]
    print(f"decisions {len(top)}; all zero {np.mean(top[:, 0] == 0):.3f}; best tied {np.mean(top[:, 0] == top[:, 1]):.3f}; "
          f"best within 10 % of the second {np.mean((top[:, 0] > 0) & (top[:, 1] >= 0.9 * top[:, 0])):.3f}; "
          f"median best {np.median(top[:, 0]):.0f}, second {np.median(top[:, 1]):.0f} samples")


if __name__ == "__main__":
    main()
