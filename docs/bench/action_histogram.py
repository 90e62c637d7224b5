"""What a policy file does in an episode (docs/results.md, session 21): its share of each primitive and the
path each agent flies, at N = 2, T = 100, on the first scenes of `procedural-eval:8` (seed 0), with the
inputs and action mask the file was exported with.
Run: .venv/bin/python docs/bench/action_histogram.py ckpt:PATH@label [ckpt:PATH@label ...]
"""

import argparse
import collections
import json

import numpy as np

from colmar.env import EnvConfig
from colmar.env.primitives import PRIMITIVES
from colmar.rollout import run_episode_with_curve
from colmar.scenes.spec import parse_scene_specs

NAMES = [primitive[0] for primitive in PRIMITIVES]


class ActionCounter:
    """An episode observer: counts the primitives taken and sums the path each agent flies."""

    def __init__(self, counts: collections.Counter):
        self.counts, self.path, self.previous = counts, 0.0, None

    def record(self, env, actions: dict | None) -> None:
        if actions is not None:
            self.counts.update(NAMES[action] for action in actions.values())
            self.path += np.linalg.norm(env.poses[:, :3] - self.previous, axis=1)
        self.previous = env.poses[:, :3].copy()


def histogram(method: str, scenes: list, agents: int, budget: int) -> dict:
    counts, paths, coverages = collections.Counter(), [], []
    config = EnvConfig(num_agents=agents, budget=budget, action_mask=True)  # as the tables run them
    for scene in scenes:
        counter = ActionCounter(counts)
        row, _ = run_episode_with_curve(method, [scene], config, seed=0, observers=[counter])
        paths.append(np.mean(counter.path))
        coverages.append(row["coverage"])
    total = sum(counts.values())
    return {"method": method.split("@")[-1], "coverage": round(float(np.mean(coverages)), 1),
            "path_m_per_agent": round(float(np.mean(paths)), 1),
            **{name: round(100.0 * counts[name] / total, 1) for name in NAMES if counts[name] or name != "stay"}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("methods", nargs="+", help="ckpt:PATH@label (or a baseline's name)")
    parser.add_argument("--scenes", type=int, default=4, help="how many of procedural-eval:8's scenes (default 4)")
    parser.add_argument("--agents", type=int, default=2)
    parser.add_argument("--budget", type=int, default=100)
    args = parser.parse_args()
    scenes = parse_scene_specs("procedural-eval:8")[:args.scenes]
    for method in args.methods:
        print(json.dumps(histogram(method, scenes, args.agents, args.budget)))


if __name__ == "__main__":
    main()
