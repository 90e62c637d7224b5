"""Diagnostic (session 28), not a method: the frontier planner steered by a GT goal chooser. Each replanning agent
takes, of the planner's top 4 clusters, the one whose view at the goal, facing the planner's view target, newly sees
the most unseen GT samples (agents in turn; samples an earlier agent's view sees are not counted again).
Run: .venv/bin/python docs/runs/colmar-goals/gt_goal_chooser.py OUT.jsonl (procedural-eval:8 x 3 seeds, N = 2,
T = 100, two processes; 1.5 min)."""
import json
import sys
from dataclasses import replace
from multiprocessing import Pool

import colmar.rollout as rollout
from colmar.baselines.hints import FrontierGoals
from colmar.baselines.oracle import goal_view_choices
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
        return dict(zip(env.agents, self.goals.primitives(env, goal_view_choices(env, self.goals)).tolist()))


def episode(args):
    source, seed = args
    rollout.make_policy = lambda method: GoalOracle()
    return rollout.run_episode("goal-oracle", [source], replace(EnvConfig(), num_agents=2, budget=100), seed)


if __name__ == "__main__":
    jobs = [(source, seed) for source in parse_scene_specs("procedural-eval:8") for seed in range(3)]
    with Pool(2) as pool:
        rows = pool.map(episode, jobs)
    with open(sys.argv[1], "w") as out:
        out.writelines(json.dumps(row) + "\n" for row in rows)
