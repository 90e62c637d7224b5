"""Diagnostic (session 29), not a method: `gt_goal_chooser.py` with a map-only count. Each replanning agent takes,
of the planner's top 4 clusters, the one whose goal view's ray fan (the greedy baseline's `RayFan`: 16 x 16 rays
through the team map's occupancy grid, stopping at occupied cells) passes the most unknown cells; agents in turn,
cells an earlier agent's chosen view passes not counted again. What a learned goal policy could read from the map.
Run: .venv/bin/python docs/runs/colmar-goals/map_goal_chooser.py OUT.jsonl [SCENES [FIRST]] (as gt_goal_chooser.py)."""
import numpy as np
from gt_goal_chooser import GoalChooser, main

from colmar.baselines.greedy import RayFan


class MapGoalChooser(GoalChooser):
    name = "map-goal-chooser"

    def reset(self, env, seed):
        super().reset(env, seed)
        self.fan = RayFan(env.camera, env.scene.grid)

    def choose(self, env, goals):
        choices = np.zeros(len(env.agents), np.int64)
        claimed = np.zeros(env.scene.grid.num_cells, dtype=bool)
        for index, poses in goals.candidate_views(env).items():
            if len(poses) < 2:
                continue
            visible = self.fan.visible_unknown(env.team_map.occupancy.state, poses)
            choices[index] = int(np.argmax([len(cells) - np.count_nonzero(claimed[cells]) for cells in visible]))
            claimed[visible[choices[index]]] = True
        return choices


if __name__ == "__main__":
    main(MapGoalChooser)
