"""Diagnostic (session 28), not a method: the frontier planner steered by a GT goal chooser. Each replanning agent
takes, of the planner's top 4 clusters, the one whose view at the goal, facing the planner's view target, newly sees
the most unseen GT samples (agents in turn; samples an earlier agent's view sees are not counted again).
Run: .venv/bin/python docs/runs/colmar-goals/gt_goal_chooser.py OUT.jsonl [SCENES [FIRST [BUDGET [own]]]] (default
procedural-eval:8 from its first scene, T = 100; x 3 seeds, N = 2, two processes; 1.5 min per 24 episodes). With
`own`, the control: the same planner always taking its own goal (candidate 0).
`map_goal_chooser.py` is the same with a map-only count."""
import json
import sys
from dataclasses import replace
from multiprocessing import Pool

import numpy as np

import colmar.rollout as rollout
from colmar.baselines.hints import FrontierGoals
from colmar.baselines.oracle import goal_view_choices
from colmar.env import EnvConfig
from colmar.scenes.spec import parse_scene_specs


class GoalChooser:
    """The frontier planner of `FrontierGoals(4)`, its goal at each replan picked by `choose(env, goals)`."""

    name = "goal-oracle"

    def __init__(self):
        self.goals = FrontierGoals(4)

    def reset(self, env, seed):
        self.goals.reset(env, seed)

    def choose(self, env, goals):
        return goal_view_choices(env, goals)

    def act(self, env, observations):
        self.goals.observe(env)
        return dict(zip(env.agents, self.goals.primitives(env, self.choose(env, self.goals)).tolist()))


class OwnGoalControl(GoalChooser):
    """The same planner through `FrontierGoals`, always its own first-ranked goal."""

    name = "own-goal"

    def choose(self, env, goals):
        return np.zeros(len(env.agents), np.int64)


def _episode(args):
    chooser, source, seed, budget = args
    rollout.make_policy = lambda method: chooser()
    return rollout.run_episode(chooser.name, [source], replace(EnvConfig(), num_agents=2, budget=budget), seed)


def main(chooser) -> None:
    scenes = parse_scene_specs(sys.argv[2] if len(sys.argv) > 2 else "procedural-eval:8")
    first = int(sys.argv[3]) if len(sys.argv) > 3 else 0
    budget = int(sys.argv[4]) if len(sys.argv) > 4 else 100
    jobs = [(chooser, source, seed, budget) for source in scenes[first:] for seed in range(3)]
    with Pool(2) as pool:
        rows = pool.map(_episode, jobs)
    with open(sys.argv[1], "w") as out:
        out.writelines(json.dumps(row) + "\n" for row in rows)


if __name__ == "__main__":
    main(OwnGoalControl if sys.argv[5:6] == ["own"] else GoalChooser)
