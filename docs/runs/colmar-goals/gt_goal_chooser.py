"""Diagnostic (session 28), not a method: the frontier planner steered by a GT goal chooser. Each replanning agent
takes, of the planner's top 4 clusters, the one whose view at the goal, facing the planner's view target, newly sees
the most unseen GT samples (agents in turn; samples an earlier agent's view sees are not counted again).
Run: .venv/bin/python docs/runs/colmar-goals/gt_goal_chooser.py OUT.jsonl (procedural-eval:8 x 3 seeds, N = 2,
T = 100, two processes; 1.5 min)."""
import json, sys
from dataclasses import replace
from multiprocessing import Pool
import numpy as np
import colmar.rollout as rollout
from colmar.baselines.hints import FrontierGoals
from colmar.baselines.oracle import newly_visible, unseen_samples
from colmar.env import EnvConfig
from colmar.scenes.spec import parse_scene_specs


class GoalOracle:
    name = "goal-oracle"

    def __init__(self):
        self.goals = FrontierGoals(4)

    def reset(self, env, seed):
        self.goals.reset(env, seed)

    def act(self, env, observations):
        self.goals.observe(env)
        planner, grid = self.goals.planner, env.scene.grid
        choices = np.zeros(len(env.agents), np.int64)
        points, _ = unseen_samples(env.coverage, 30_000)
        available = np.ones(len(points), bool)
        max_pitch = np.deg2rad(env.config.max_pitch_deg)
        for index, ranking in self.goals._rankings.items():
            if ranking is None or len(ranking.targets) < 2:
                continue
            poses = []
            for target in ranking.targets[:4]:
                goal = int(ranking.nearest[target])
                point = grid.origin + (np.array(np.unravel_index(goal, grid.shape)) + 0.5) * grid.cell_size
                view = planner._view_target(env, ranking.labels, int(target), goal)
                delta = view - point
                horizontal = np.hypot(delta[0], delta[1])
                poses.append([*point, np.arctan2(delta[1], delta[0]),
                              np.clip(np.arctan2(delta[2], horizontal), -max_pitch, max_pitch)])
            seen = newly_visible(env, np.array(poses), points) & available
            choices[index] = int(np.argmax(seen.sum(axis=1)))
            available &= ~seen[choices[index]]
        return dict(zip(env.agents, self.goals.primitives(env, choices).tolist()))


def episode(args):
    source, seed = args
    rollout.make_policy = lambda method: GoalOracle()
    row = rollout.run_episode("goal-oracle", [source], replace(EnvConfig(), num_agents=2, budget=100), seed)
    return row


if __name__ == "__main__":
    sources = parse_scene_specs("procedural-eval:8")
    jobs = [(s, seed) for s in sources for seed in range(3)]
    with Pool(2) as pool:
        rows = pool.map(episode, jobs)
    with open(sys.argv[1], "w") as f:
        for row in rows:
            f.write(json.dumps(row) + "\n")
