"""Greedy next-best-view on the team map: each agent takes the primitive whose view sees most unknown cells.

Expected gain of a candidate pose, from the CURRENT TEAM MAP ONLY: cast a coarse
fan of rays (16 x 16 over the sensor's field of view, up to its range) through the
occupancy grid, one sample per half cell; a ray stops at the first OCCUPIED cell
(or when it leaves the grid), and the gain is the number of distinct UNKNOWN cells
the fan passes through. Unknown cells are treated as transparent: an optimistic
estimate, the usual one for volumetric information gain.

Invalid moves get -inf: a translation whose swept path the environment's own
collision check would block (`blocked_by_scene`: mesh clearance and flight volume,
a local proximity check, not a map of the scene), or one that comes within 2r of a
teammate's already-chosen path or current position. Rotations are always valid.

Coordination: agents choose one after another (agent order rotates every step so
no agent is always first). The cells an earlier agent's chosen view will reveal are
*claimed*; a later agent counts a claimed cell with weight `claim_discount`
(default 0: a teammate already covers it). Ties -- most often "nothing visible is
unknown" -- are broken uniformly at random by the policy's seeded generator.
"""

from __future__ import annotations

import numba
import numpy as np

from colmar.env.collision import segment_segment_distance, blocked_by_scene
from colmar.env.primitives import apply_primitives
from colmar.geometry import extrinsic_matrices
from colmar.mapping.occupancy import OCCUPIED, UNKNOWN


def candidate_poses(env, pose: np.ndarray) -> np.ndarray:
    """(A, 5) pose after each of the A primitives of the action space, from one (5,) pose."""
    config = env.config
    n_actions = env.action_space(env.possible_agents[0]).n
    return apply_primitives(np.repeat(pose[None], n_actions, axis=0), np.arange(n_actions), config.translation_step,
                            np.deg2rad(config.rotation_step_deg), np.deg2rad(config.max_pitch_deg))


def candidate_validity(env, index: int, candidates: np.ndarray, committed: dict[int, np.ndarray]) -> np.ndarray:
    """(A,) True where agent `index` may move to candidate position: scene check plus teammates.

    `committed` maps teammates that already chose to their chosen end positions; the others
    are assumed to stay where they are.
    """
    radius = env.config.agent_radius
    start = env.poses[index, :3]
    ends = candidates[:, :3]
    moving = np.linalg.norm(ends - start, axis=1) > 1e-9
    valid = ~blocked_by_scene(env.scene, np.repeat(start[None], len(ends), axis=0), ends, radius)
    for other in range(len(env.poses)):
        if other == index:
            continue
        other_start = env.poses[other, :3]
        other_end = committed.get(other, other_start)
        for a in np.flatnonzero(moving & valid):
            if segment_segment_distance(start, ends[a], other_start, other_end) < 2.0 * radius:
                valid[a] = False
    return valid


class RayFan:
    """Coarse ray fan of the sensor through the occupancy grid: unknown cells visible from poses."""

    def __init__(self, camera, grid, rays: int = 16, step_cells: float = 0.5):
        self.grid = grid
        # Pixel-centre directions of a rays x rays sub-grid of the image, camera frame, unit length.
        u = (np.arange(rays) + 0.5) * camera.width / rays
        v = (np.arange(rays) + 0.5) * camera.height / rays
        uu, vv = np.meshgrid(u, v)
        f = camera.focal
        directions = np.stack([(uu - 0.5 * camera.width) / f, (vv - 0.5 * camera.height) / f, np.ones_like(uu)], -1)
        self.directions = (directions / np.linalg.norm(directions, axis=-1, keepdims=True)).reshape(-1, 3)
        diagonal = np.linalg.norm(np.asarray(grid.shape) * grid.cell_size)
        reach = min(camera.max_range, diagonal)
        self.distances = (np.arange(int(np.ceil(reach / (step_cells * grid.cell_size)))) + 0.5) * \
            step_cells * grid.cell_size

    def _rays(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World ray directions (K, R, 3), origins in cell units (K, 3) and sample steps in cells (S,), float32."""
        rotations = extrinsic_matrices(poses)[:, :3, :3]
        world = np.einsum("rj,kji->kri", self.directions, rotations).astype(np.float32)
        origin_cells = ((poses[:, :3] - self.grid.origin) / self.grid.cell_size).astype(np.float32)
        return world, origin_cells, (self.distances / self.grid.cell_size).astype(np.float32)

    def visible_unknown(self, state: np.ndarray, poses: np.ndarray) -> list[np.ndarray]:
        """For each (K, 5) pose, the sorted distinct flat indices of UNKNOWN cells its fan passes through.

        A compiled march (numba) that stops each ray at its first occupied or outside sample; the same
        samples, in the same float32 arithmetic, as `visible_unknown_reference`, ~10x faster.
        """
        world, origin_cells, steps = self._rays(poses)
        hits, counts = _march_fan(state.reshape(-1), np.asarray(self.grid.shape, dtype=np.int64), world,
                                  origin_cells, steps, UNKNOWN, OCCUPIED)
        ends = np.cumsum(counts)
        return [np.unique(hits[end - count:end]) for count, end in zip(counts, ends)]

    def visible_unknown_reference(self, state: np.ndarray, poses: np.ndarray) -> list[np.ndarray]:
        """`visible_unknown` in plain numpy: every sample of every ray, then the stop rule on the whole array."""
        world, origin_cells, steps = self._rays(poses)
        nx, ny, nz = self.grid.shape
        flat = np.zeros((len(poses), len(self.directions), len(steps)), dtype=np.int32)
        inside = np.ones(flat.shape, dtype=bool)
        for axis, size in enumerate((nx, ny, nz)):
            position = world[:, :, None, axis] * steps
            position += origin_cells[:, None, None, axis]
            inside &= position >= 0.0
            inside &= position < size
            np.clip(position, 0.0, size - 1, out=position)
            flat *= np.int32(size)
            flat += position.astype(np.int32)  # truncation is floor on the clipped, non-negative positions
        cells = state.reshape(-1)[flat]
        # A ray is alive until its first occupied sample or its first step outside the grid.
        stopped = np.cumsum((cells == OCCUPIED) | ~inside, axis=2) > 0
        hit = (cells == UNKNOWN) & ~stopped
        result = []
        for k in range(len(poses)):
            result.append(np.unique(flat[k][hit[k]]))
        return result


@numba.njit(cache=True)
def _march_fan(state, shape, world, origin_cells, steps, unknown, occupied):
    """The flat indices of the UNKNOWN samples of K x R rays (with repeats), concatenated pose by pose,
    and how many each pose has. A ray ends at its first sample outside the grid or on an OCCUPIED cell."""
    poses, rays, count = world.shape[0], world.shape[1], steps.shape[0]
    hits = np.empty(poses * rays * count, dtype=np.int64)
    counts = np.zeros(poses, dtype=np.int64)
    total = 0
    for k in range(poses):
        for r in range(rays):
            for s in range(count):
                flat = 0
                inside = True
                for axis in range(3):
                    position = world[k, r, axis] * steps[s] + origin_cells[k, axis]
                    if position < 0.0 or position >= shape[axis]:
                        inside = False
                        break
                    flat = flat * shape[axis] + np.int64(position)
                if not inside:
                    break
                cell = state[flat]
                if cell == occupied:
                    break
                if cell == unknown:
                    hits[total] = flat
                    total += 1
                    counts[k] += 1
    return hits[:total], counts


class GreedyPolicy:
    """One-step greedy on map information gain (see the module docstring)."""

    name = "greedy"

    def __init__(self, rays: int = 16, claim_discount: float = 0.0):
        self.rays = rays
        self.claim_discount = claim_discount
        self._rng = np.random.default_rng(0)
        self._fan = None
        self._turn = 0

    def reset(self, env, seed: int) -> None:
        self._rng = np.random.default_rng([seed, 0x47524459])
        self._fan = RayFan(env.camera, env.scene.grid, self.rays)
        self._turn = 0

    def gains(self, env, candidates: np.ndarray, claimed: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
        visible = self._fan.visible_unknown(env.team_map.occupancy.state, candidates)
        gains = np.array([len(cells) - (1.0 - self.claim_discount) * np.count_nonzero(claimed[cells])
                          for cells in visible], dtype=np.float64)
        return gains, visible

    def act(self, env, observations: dict) -> dict[str, int]:
        if self._fan is None or self._fan.grid is not env.scene.grid:
            self.reset(env, 0)
        n = len(env.agents)
        claimed = np.zeros(env.scene.grid.num_cells, dtype=bool)
        committed: dict[int, np.ndarray] = {}
        actions = {}
        order = [(self._turn + k) % n for k in range(n)]
        self._turn += 1
        for index in order:
            candidates = candidate_poses(env, env.poses[index])
            gains, visible = self.gains(env, candidates, claimed)
            gains[~candidate_validity(env, index, candidates, committed)] = -np.inf
            best = np.flatnonzero(gains == gains.max())
            action = int(self._rng.choice(best))
            claimed[visible[action]] = True
            committed[index] = candidates[action, :3]
            actions[env.agents[index]] = action
        return actions
