"""Oracle next-best-view: greedy on the TRUE coverage gain. A reference with GT access, NOT a baseline.

For each agent and each primitive, the GT mesh is rendered at the candidate pose
(`scene.renderer.render`) and the policy counts the GT surface samples that view
would newly see under the coverage metric's own test (`CoverageTracker`: projects to
a valid pixel with |z - D(u, v)| <= tau). Only samples not yet seen count (and, when
the tracker has an observable set, only observable ones); at most `max_samples`
of them, a fixed stride subset, keep a step cheap. The count never touches the
tracker (`count_new_visible` reimplements its projection test on a copy of the
candidates). Agents choose one after another, agent order rotating every step;
samples an earlier agent's chosen view sees are not counted again. Invalid moves
and ties are handled as in `greedy`.

`deviation_gains` is the same count for two views per agent, the primitive taken and
the planner's hint: the privileged reward of `teacher.deviation_weight` in training.
`goal_view_choices` is the same greedy rule over goals: of each replanning agent's
candidate clusters (`FrontierGoals`), the one whose view at the goal, facing the
planner's view target, newly sees the most: the teacher of a goal policy
(`teacher.method: oracle` with `policy.actions: frontier-goals`).
"""

from __future__ import annotations

import numpy as np

from colmar.baselines.greedy import candidate_poses, candidate_validity
from colmar.env.collision import blocked_by_scene
from colmar.geometry import PinholeCamera, extrinsic_matrices


def count_new_visible(points: np.ndarray, depths: np.ndarray, camera: PinholeCamera, extrinsics: np.ndarray,
                      tau: float) -> np.ndarray:
    """(K, M) bool: which of the (M, 3) points each of K z-depth views (K, H, W) sees (CoverageTracker's test)."""
    k = camera.intrinsic
    rotations, translations = extrinsics[:, :3, :3], extrinsics[:, :3, 3]
    cam = np.einsum("kij,mj->kmi", rotations, points) + translations[:, None, :]  # (K, M, 3)
    z = cam[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.floor(k[0, 0] * cam[..., 0] / z + k[0, 2])
        v = np.floor(k[1, 1] * cam[..., 1] / z + k[1, 2])
    inside = (z > 0) & (u >= 0) & (u < camera.width) & (v >= 0) & (v < camera.height)
    pixel = np.where(inside, v * camera.width + u, 0).astype(np.int64)
    measured = np.take_along_axis(depths.reshape(len(depths), -1), pixel, axis=1)
    return inside & (measured > 0) & (np.abs(z - measured) <= tau)


def unseen_samples(tracker, max_samples: int) -> tuple[np.ndarray, float]:
    """The (M, 3) GT samples not yet seen (observable ones, where the tracker knows them), a fixed stride
    subset of at most `max_samples`, and the coverage points (%) one of them stands for."""
    wanted = ~tracker.seen if tracker.observable is None else (~tracker.seen & tracker.observable)
    index = np.flatnonzero(wanted)
    stride = max(1, int(np.ceil(len(index) / max_samples)))
    total = len(tracker.gt_points) if tracker.observable is None else int(np.count_nonzero(tracker.observable))
    return tracker.gt_points[index[::stride]], 100.0 * stride / max(total, 1)


def newly_visible(env, poses: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(K, M) bool: which of `points` the GT view from each of the (K, 5) poses would see."""
    extrinsics = extrinsic_matrices(poses)
    depths, _ = env.scene.renderer.render(env.camera, extrinsics, with_color=False)
    return count_new_visible(points, depths, env.camera, extrinsics, env.coverage.tau)


def deviation_gains(env, actions: np.ndarray, hints: np.ndarray, max_samples: int = 30_000) -> np.ndarray:
    """(N,) for each agent whose action is not its hint: the coverage points (%) the view after its action
    would newly see minus what the view after the hint's would, each alone from the current state (a move
    the scene blocks keeps the pose); 0 where the agent follows the hint. Training only: it reads GT."""
    gains = np.zeros(len(actions))
    deviating = np.flatnonzero(np.asarray(actions) != np.asarray(hints))
    if not len(deviating):
        return gains
    points, points_per_sample = unseen_samples(env.coverage, max_samples)
    for agent_index in deviating:
        pose = env.poses[agent_index]
        candidates = candidate_poses(env, pose)[[actions[agent_index], hints[agent_index]]]
        blocked = blocked_by_scene(env.scene, np.repeat(pose[None, :3], 2, axis=0), candidates[:, :3],
                                   env.config.agent_radius)
        candidates[blocked] = pose
        taken, suggested = newly_visible(env, candidates, points).sum(axis=1)
        gains[agent_index] = (int(taken) - int(suggested)) * points_per_sample
    return gains


def goal_view_choices(env, goals, max_samples: int = 30_000) -> np.ndarray:
    """(N,) for the state `goals.observe(env)` last saw: each replanning agent's candidate (index into its
    ranking) whose goal view newly sees the most unseen GT samples; agents in turn, samples an earlier agent's
    chosen view sees not counted again; ties and agents without a decision take 0, the planner's own choice."""
    choices = np.zeros(len(env.agents), np.int64)
    decisions = {index: poses for index, poses in goals.candidate_views(env).items() if len(poses) > 1}
    if not decisions:
        return choices
    points, _ = unseen_samples(env.coverage, max_samples)
    available = np.ones(len(points), dtype=bool)
    for index, poses in decisions.items():
        seen = newly_visible(env, poses, points) & available
        choices[index] = int(np.argmax(seen.sum(axis=1)))
        available &= ~seen[choices[index]]
    return choices


class OraclePolicy:
    """Greedy on true coverage gain, with GT access (reference only; see the module docstring)."""

    name = "oracle"
    uses_ground_truth = True

    def __init__(self, max_samples: int = 30_000):
        self.max_samples = max_samples
        self._rng = np.random.default_rng(0)
        self._turn = 0

    def reset(self, env, seed: int) -> None:
        self._rng = np.random.default_rng([seed, 0x4F52434C])
        self._turn = 0

    def act(self, env, observations: dict) -> dict[str, int]:
        points, _ = unseen_samples(env.coverage, self.max_samples)
        available = np.ones(len(points), dtype=bool)
        n = len(env.agents)
        committed: dict[int, np.ndarray] = {}
        actions = {}
        order = [(self._turn + k) % n for k in range(n)]
        self._turn += 1
        for agent_index in order:
            candidates = candidate_poses(env, env.poses[agent_index])
            seen = newly_visible(env, candidates, points) & available
            gains = seen.sum(axis=1).astype(np.float64)
            gains[~candidate_validity(env, agent_index, candidates, committed)] = -np.inf
            best = np.flatnonzero(gains == gains.max())
            action = int(self._rng.choice(best))
            available &= ~seen[action]
            committed[agent_index] = candidates[action, :3]
            actions[env.agents[agent_index]] = action
        return actions
