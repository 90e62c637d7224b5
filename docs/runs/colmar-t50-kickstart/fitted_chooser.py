"""Diagnostic (session 34), not a method: the map-only primitive chooser that map_features.py fitted to the GT
oracle's labels (its conditional-logit "fit hint+counts (linear)", weights read from map_features.json), played
as a policy: each agent takes the valid primitive of highest fitted logit from the planner hint and the ray fan's
counts, all from the team map. With `frontier`, the control: the planner alone, through the same episode loop.
Run: .venv/bin/python docs/runs/colmar-t50-kickstart/fitted_chooser.py MAP_FEATURES.json OUT.jsonl [SCENES
[FIRST [BUDGET [frontier]]]] (default procedural-eval:8, T = 50; x 3 seeds, N = 2, two processes)."""
import json
import sys
from dataclasses import replace
from functools import partial
from multiprocessing import Pool

import numpy as np
import torch

import colmar.rollout as rollout
from colmar.baselines.frontier import FrontierPolicy
from colmar.baselines.greedy import RayFan, candidate_poses, candidate_validity
from colmar.env import EnvConfig
from colmar.scenes.spec import parse_scene_specs

sys.path.insert(0, "docs/runs/colmar-t50-kickstart")
from map_features import model_inputs, primitive_features, surface_masks  # noqa: E402


class FittedChooser:
    name = "fitted-chooser"

    def __init__(self, fit: dict):
        self.weight = torch.tensor(fit["weight"])
        self.bias = torch.tensor(fit["bias"]) + fit["bias_shared"]
        self.planner = FrontierPolicy()
        self.fan = None

    def reset(self, env, seed):
        self.planner.reset(env, seed)
        self.fan = RayFan(env.camera, env.scene.grid)

    def act(self, env, observations):
        hints = self.planner.act(env, None)
        masks = surface_masks(env.team_map.occupancy.state)
        committed, actions = {}, {}
        for index, agent in enumerate(env.agents):
            candidates = candidate_poses(env, env.poses[index])
            valid = candidate_validity(env, index, candidates, committed)
            features = primitive_features(env, self.fan, candidates, valid, hints[agent], masks)
            logits = (model_inputs(features[None])[0] @ self.weight + self.bias).numpy()
            action = int(np.where(valid, logits, -np.inf).argmax())
            committed[index] = candidates[action, :3]
            actions[agent] = action
        return actions


def _episode(args):
    make, source, seed, budget = args
    rollout.make_policy = lambda method: make()
    return rollout.run_episode(make().name, [source], replace(EnvConfig(), num_agents=2, budget=budget), seed)


def main() -> None:
    fit = json.load(open(sys.argv[1]))["linear_fit"]
    scenes = parse_scene_specs(sys.argv[3] if len(sys.argv) > 3 else "procedural-eval:8")
    first = int(sys.argv[4]) if len(sys.argv) > 4 else 0
    budget = int(sys.argv[5]) if len(sys.argv) > 5 else 50
    make = FrontierPolicy if sys.argv[6:7] == ["frontier"] else partial(FittedChooser, fit)  # picklable makers
    jobs = [(make, source, seed, budget) for source in scenes[first:] for seed in range(3)]
    with Pool(2) as pool:
        rows = pool.map(_episode, jobs)
    with open(sys.argv[2], "w") as out:
        out.writelines(json.dumps(row) + "\n" for row in rows)
    print(f"{rows[0]['method']}: coverage {np.mean([row['coverage'] for row in rows]):.2f} over {len(rows)} episodes")


if __name__ == "__main__":
    main()
