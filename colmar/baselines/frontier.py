"""Coordinated frontier exploration (Yamauchi; Burgard et al.'s coordination) on the team map.

Planning (per agent, on the CURRENT TEAM MAP; no ground truth):

- Frontier clusters: `team_map.frontier` (known-free flight cells with an unknown
  neighbour) minus cells this agent gave up on, labelled 26-connected; clusters under
  `min_cluster` (5) cells are ignored.
- Path cost: Dijkstra over the known-FREE cells of the flight volume, 26-connected,
  edge length in metres; the cost of a cluster is its nearest cell's.
- Utility = size / (path cost + 0.5 m). Agents plan one after another, and a cluster
  that holds, or lies within 1 m of, a teammate's current goal is excluded (unless
  nothing else is left). On a periodic replan the agent's current cluster gets a 1.5x
  hysteresis bonus so targets do not flicker.

Acting (one primitive per step):

- Travel: the waypoint is the path cell ~0.3 m ahead of the closest path cell. If its
  bearing is off by more than 22.5 deg, yaw toward it; otherwise climb/descend when it
  is more than 0.12 m above/below, else move forward. A blocked move (the env's own
  collision check `blocked_by_scene` plus teammates' chosen paths, a local proximity
  check) falls back to the strafe/vertical move that best closes the distance, then to
  a turn and a replan.
- Near the goal (within 0.3 m): face the unknown cells next to the frontier around the
  goal (yaw, then pitch, to within 8 deg). If the goal is still a frontier once faced, the
  agent gives up on that part of the cluster (cells within 0.5 m of the goal) and replans.
- Replan every `replan_every` (10) steps, when the goal is no longer a frontier cell,
  when the path ends, or after a blocked move. With no reachable cluster the agent turns
  in place to look around.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from colmar.baselines.greedy import candidate_poses, candidate_validity
from colmar.env.primitives import PRIMITIVES, wrap_angle
from colmar.mapping.occupancy import FREE, UNKNOWN

ACTION = {name: index for index, (name, _, _) in enumerate(PRIMITIVES)}
STRUCTURE_26 = np.ones((3, 3, 3), dtype=bool)
STRUCTURE_6 = ndimage.generate_binary_structure(3, 1)
# Half of the 26-neighbourhood: every undirected edge once.
HALF_OFFSETS = [(dx, dy, dz) for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)
                if (dx, dy, dz) > (0, 0, 0)]
BORDER_PENALTY = 3.0


@dataclass
class _AgentPlan:
    goal: int | None = None  # flat index of the goal cell
    path: np.ndarray | None = None  # (L, 3) world points, start to goal
    view_target: np.ndarray | None = None  # world point to face at the goal
    cursor: int = 0
    age: int = 0
    given_up: set = field(default_factory=set)


@dataclass
class GoalRanking:
    """One agent's candidate clusters at a replan (`FrontierPolicy.rank`); per-label arrays have count + 1 rows."""

    targets: np.ndarray  # (K,) cluster labels: the planner's choice, then by (claimed, -utility)
    labels: np.ndarray  # the grid's cluster labels (0: not a frontier cell)
    nearest: np.ndarray  # flat index of each cluster's nearest cell
    predecessor: np.ndarray  # Dijkstra predecessors from the agent's cell
    sizes: np.ndarray  # cells per cluster
    cost: np.ndarray  # path cost to each cluster's nearest cell, metres
    utility: np.ndarray  # size / (cost + 0.5), with the current cluster's hysteresis bonus
    claimed: np.ndarray  # bool: holds, or lies within claim_radius of, a teammate's goal
    current: int  # the label of the agent's current goal's cluster (0: none)


def geodesic_distances(traversable: np.ndarray, source: int, cell_size: float,
                       penalty: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Dijkstra over 26-connected traversable cells from flat cell `source`, on the implicit grid graph.

    An edge costs its length times the mean of its end cells' `penalty` (default 1).

    Returns (distance in metres per flat cell, inf where unreachable; predecessor flat cell per flat
    cell, -1 at the source and at unreachable cells). `geodesic_distances_reference` is the same on an
    explicit scipy graph (about 10x slower: it builds the graph on every call).
    """
    penalty = np.ones(traversable.shape) if penalty is None else penalty
    return _grid_dijkstra(np.ascontiguousarray(traversable), int(source), float(cell_size),
                          np.ascontiguousarray(penalty, dtype=np.float64))


@numba.njit(cache=True)
def _grid_dijkstra(traversable, source, cell_size, penalty):
    nx, ny, nz = traversable.shape
    size = nx * ny * nz
    flat_free = traversable.reshape(-1)
    flat_penalty = penalty.reshape(-1)
    distance = np.full(size, np.inf)
    predecessor = np.full(size, -1, dtype=np.int64)
    done = np.zeros(size, dtype=np.bool_)
    # A binary min-heap with lazy deletion: a cell may sit in it several times, stale entries are skipped.
    capacity = 4 * int(flat_free.sum()) + 16  # grown by doubling; a few pushes per cell is typical
    heap_key = np.empty(capacity)
    heap_cell = np.empty(capacity, dtype=np.int64)
    count = 0
    distance[source] = 0.0
    heap_key[0], heap_cell[0], count = 0.0, source, 1
    while count:
        key, cell = heap_key[0], heap_cell[0]
        count -= 1
        last_key, last_cell = heap_key[count], heap_cell[count]
        hole = 0
        while True:  # sift the last entry down from the root
            child = 2 * hole + 1
            if child >= count:
                break
            if child + 1 < count and heap_key[child + 1] < heap_key[child]:
                child += 1
            if heap_key[child] >= last_key:
                break
            heap_key[hole], heap_cell[hole] = heap_key[child], heap_cell[child]
            hole = child
        heap_key[hole], heap_cell[hole] = last_key, last_cell
        if done[cell]:
            continue
        done[cell] = True
        x, rest = cell // (ny * nz), cell % (ny * nz)
        y, z = rest // nz, rest % nz
        for dx in range(-1, 2):
            for dy in range(-1, 2):
                for dz in range(-1, 2):
                    if dx == 0 and dy == 0 and dz == 0:
                        continue
                    u, v, w = x + dx, y + dy, z + dz
                    if u < 0 or u >= nx or v < 0 or v >= ny or w < 0 or w >= nz:
                        continue
                    neighbour = (u * ny + v) * nz + w
                    if not flat_free[neighbour] or done[neighbour]:
                        continue
                    step = cell_size * np.sqrt(abs(dx) + abs(dy) + abs(dz)) * 0.5 * (
                        flat_penalty[cell] + flat_penalty[neighbour])
                    if key + step < distance[neighbour]:
                        distance[neighbour] = key + step
                        predecessor[neighbour] = cell
                        if count == len(heap_key):
                            heap_key = np.concatenate((heap_key, np.empty(len(heap_key))))
                            heap_cell = np.concatenate((heap_cell, np.empty(len(heap_cell), dtype=np.int64)))
                        hole = count  # sift the new entry up
                        count += 1
                        while hole > 0 and heap_key[(hole - 1) // 2] > key + step:
                            parent = (hole - 1) // 2
                            heap_key[hole], heap_cell[hole] = heap_key[parent], heap_cell[parent]
                            hole = parent
                        heap_key[hole], heap_cell[hole] = key + step, neighbour
    return distance, predecessor


def geodesic_distances_reference(traversable: np.ndarray, source: int, cell_size: float,
                                 penalty: np.ndarray | None = None) -> np.ndarray:
    """The distances of `geodesic_distances` from scipy's Dijkstra on an explicit sparse graph."""
    shape = traversable.shape
    flat_mask = traversable.reshape(-1)
    nodes = np.flatnonzero(flat_mask)
    node_of = np.full(flat_mask.size, -1, dtype=np.int64)
    node_of[nodes] = np.arange(len(nodes))
    ix, iy, iz = np.unravel_index(nodes, shape)
    node_penalty = np.ones(len(nodes)) if penalty is None else penalty.reshape(-1)[nodes].astype(np.float64)
    rows, cols, weights = [], [], []
    for dx, dy, dz in HALF_OFFSETS:
        inside = (ix + dx >= 0) & (ix + dx < shape[0]) & (iy + dy >= 0) & (iy + dy < shape[1]) & \
            (iz + dz < shape[2]) & (iz + dz >= 0)
        a = np.flatnonzero(inside)
        b = nodes[a] + (dx * shape[1] + dy) * shape[2] + dz
        keep = flat_mask[b]
        a, b = a[keep], node_of[b[keep]]
        rows.append(a)
        cols.append(b)
        weights.append(cell_size * np.sqrt(abs(dx) + abs(dy) + abs(dz)) * 0.5 * (node_penalty[a] + node_penalty[b]))
    graph = coo_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                       shape=(len(nodes), len(nodes))).tocsr()
    distance = dijkstra(graph, directed=False, indices=int(node_of[source]))
    per_cell = np.full(flat_mask.size, np.inf)
    per_cell[nodes] = distance
    return per_cell


class FrontierPolicy:
    """Coordinated frontier exploration (see the module docstring)."""

    name = "frontier"

    def __init__(self, replan_every: int = 10, min_cluster: int = 5, claim_radius: float = 1.0,
                 hysteresis: float = 1.5, lookahead_cells: int = 3):
        self.replan_every = replan_every
        self.min_cluster = min_cluster
        self.claim_radius = claim_radius
        self.hysteresis = hysteresis
        self.lookahead_cells = lookahead_cells
        self._rng = np.random.default_rng(0)
        self._plans: list[_AgentPlan] = []
        self._last_poses = None
        self._last_actions = None
        self._grid = None
        self._border = None

    def reset(self, env, seed: int) -> None:
        self._rng = np.random.default_rng([seed, 0x46524E54])
        self._plans = [_AgentPlan() for _ in env.possible_agents]
        self._last_poses = None
        self._last_actions = None
        self._grid = env.scene.grid
        self._border = None

    def goal(self, index: int) -> int | None:
        """The flat cell agent `index` is heading for (None: no goal)."""
        return self._plans[index].goal

    # ------------------------------------------------------------------ planning
    def _penalty(self, env) -> np.ndarray:
        """Per-cell path cost factor: BORDER_PENALTY next to the flight volume's edge, where moves get blocked."""
        if self._border is None:
            flight = env.scene.flight_mask
            interior = ndimage.binary_erosion(flight, structure=STRUCTURE_6,
                                              border_value=0)
            self._border = np.where(flight & ~interior, BORDER_PENALTY, 1.0)
        return self._border

    def _plan(self, env, index: int, keep_current: bool) -> None:
        self._commit(env, index, self.rank(env, index, keep_current), 0)

    def rank(self, env, index: int, keep_current: bool) -> GoalRanking | None:
        """Agent `index`'s reachable frontier clusters from the current team map, the planner's own choice
        first, then the others by (claimed by a teammate, -utility); None when there is none. Reads, never
        changes, the plans (its one side effect is the tie-break's draw from the planner's random stream)."""
        plan = self._plans[index]
        grid = env.scene.grid
        state = env.team_map.occupancy.state
        flight = env.scene.flight_mask
        position = env.poses[index, :3]
        source = int(grid.flat_index(position[None])[0])
        traversable = (state == FREE) & flight
        traversable.reshape(-1)[source] = True  # the agent's own cell
        distance, predecessor = geodesic_distances(traversable, source, grid.cell_size, self._penalty(env))

        frontier = env.team_map.frontier.copy()
        if plan.given_up:
            frontier.reshape(-1)[np.fromiter(plan.given_up, dtype=np.int64)] = False
        labels, count = ndimage.label(frontier, structure=STRUCTURE_26)
        flat_labels = labels.reshape(-1)
        if count == 0:
            return None
        cells = np.flatnonzero(flat_labels)
        cell_labels = flat_labels[cells]
        sizes = np.bincount(cell_labels, minlength=count + 1).astype(np.float64)
        # Nearest cell of each cluster.
        cost = np.full(count + 1, np.inf)
        np.minimum.at(cost, cell_labels, distance[cells])
        order = np.lexsort((cells, distance[cells], cell_labels))  # per label: nearest first, ties by index
        first = order[np.r_[True, cell_labels[order][1:] != cell_labels[order][:-1]]]
        nearest = np.zeros(count + 1, dtype=np.int64)
        nearest[cell_labels[first]] = cells[first]
        utility = sizes / (cost + 0.5)
        utility[0] = -np.inf
        utility[(sizes < self.min_cluster) | ~np.isfinite(cost)] = -np.inf
        current = int(flat_labels[plan.goal]) if plan.goal is not None else 0
        if keep_current and current:
            utility[current] *= self.hysteresis
        # Coordination: clusters that teammates are heading for.
        claimed = np.zeros(count + 1, dtype=bool)
        goal_points = grid.flat_centers(nearest)
        for other, other_plan in enumerate(self._plans):
            if other == index or other_plan.goal is None or other >= len(env.agents):
                continue
            claimed[flat_labels[other_plan.goal]] = True
            other_point = grid.flat_centers([other_plan.goal])[0]
            claimed |= np.linalg.norm(goal_points - other_point, axis=1) < self.claim_radius
        claimed[0] = False
        open_utility = np.where(claimed, -np.inf, utility)
        chosen_utility = open_utility if np.isfinite(open_utility).any() else utility
        if not np.isfinite(chosen_utility).any():
            return None
        best = np.flatnonzero(chosen_utility == chosen_utility.max())
        target = int(best[0]) if len(best) == 1 else int(self._rng.choice(best))
        others = np.flatnonzero(np.isfinite(utility))
        others = others[others != target]
        others = others[np.lexsort((others, -utility[others], claimed[others]))]
        return GoalRanking(targets=np.r_[target, others].astype(np.int64), labels=labels, nearest=nearest,
                           predecessor=predecessor, sizes=sizes, cost=cost, utility=utility, claimed=claimed,
                           current=current)

    def _commit(self, env, index: int, ranking: GoalRanking | None, choice: int) -> None:
        """Agent `index` heads for cluster `ranking.targets[choice]` (no goal when `ranking` is None)."""
        plan = self._plans[index]
        plan.goal, plan.path, plan.view_target, plan.cursor, plan.age = None, None, None, 0, 0
        if ranking is None:
            return
        grid = env.scene.grid
        target = int(ranking.targets[choice])
        goal = int(ranking.nearest[target])
        # Path: walk the predecessors back from the goal.
        chain = [goal]
        while ranking.predecessor[chain[-1]] >= 0:
            chain.append(int(ranking.predecessor[chain[-1]]))
        path_cells = np.array(chain[::-1])
        plan.goal = goal
        plan.path = grid.flat_centers(path_cells)
        plan.view_target = self.view_target(env, ranking.labels, target, goal)

    def view_target(self, env, labels: np.ndarray, target: int, goal: int) -> np.ndarray:
        """Centroid of the unknown flight cells next to cluster `target` of `labels`, near the goal (else all of
        them)."""
        grid = env.scene.grid
        # The one-cell dilation reaches one cell past the cluster's bounding box: only that box is worked on
        # (the same cells, in the same order, as on the whole grid).
        box = tuple(slice(max(axis.start - 1, 0), axis.stop + 1)
                    for axis in ndimage.find_objects(labels, max_label=target)[target - 1])
        unknown = (env.team_map.occupancy.state[box] == UNKNOWN) & env.scene.flight_mask[box]
        cluster = labels[box] == target
        near = ndimage.binary_dilation(cluster, structure=STRUCTURE_6) & unknown
        index = np.argwhere(near) + np.array([axis.start for axis in box])
        goal_index = np.array(np.unravel_index(goal, grid.shape))
        if len(index) == 0:
            return grid.origin + (goal_index + 0.5) * grid.cell_size
        close = np.linalg.norm(index - goal_index, axis=1) * grid.cell_size <= 1.0
        chosen = index[close] if close.any() else index
        return grid.origin + (chosen.mean(axis=0) + 0.5) * grid.cell_size

    def _give_up_near_goal(self, env, plan: _AgentPlan) -> None:
        grid = env.scene.grid
        frontier = np.argwhere(env.team_map.frontier)
        goal_index = np.array(np.unravel_index(plan.goal, grid.shape))
        close = np.linalg.norm(frontier - goal_index, axis=1) * grid.cell_size <= 0.5
        plan.given_up.update(np.ravel_multi_index(frontier[close].T, grid.shape).tolist())
        plan.given_up.add(int(plan.goal))

    # ------------------------------------------------------------------ acting
    @staticmethod
    def _turn_toward(error: float) -> int:
        return ACTION["yaw_left"] if error > 0 else ACTION["yaw_right"]

    def _face(self, env, index: int, plan: _AgentPlan) -> int | None:
        """A rotation toward the view target, or None when already facing it."""
        pose = env.poses[index]
        delta = plan.view_target - pose[:3]
        horizontal = float(np.hypot(delta[0], delta[1]))
        tolerance = np.deg2rad(8.0)
        if horizontal > 0.05:
            yaw_error = float(wrap_angle(np.arctan2(delta[1], delta[0]) - pose[3]))
            if abs(yaw_error) > tolerance:
                return self._turn_toward(yaw_error)
        max_pitch = np.deg2rad(env.config.max_pitch_deg)
        pitch = float(np.clip(np.arctan2(delta[2], horizontal), -max_pitch, max_pitch))
        pitch_error = pitch - pose[4]
        if abs(pitch_error) > tolerance:
            return ACTION["pitch_up"] if pitch_error > 0 else ACTION["pitch_down"]
        return None

    def _travel(self, env, index: int, plan: _AgentPlan, valid: np.ndarray, candidates: np.ndarray) -> int | None:
        pose = env.poses[index]
        position = pose[:3]
        window = plan.path[plan.cursor:plan.cursor + 8]
        plan.cursor += int(np.argmin(np.linalg.norm(window - position, axis=1)))
        waypoint = plan.path[min(plan.cursor + self.lookahead_cells, len(plan.path) - 1)]
        delta = waypoint - position
        yaw_error = float(wrap_angle(np.arctan2(delta[1], delta[0]) - pose[3]))
        horizontal = float(np.hypot(delta[0], delta[1]))
        if horizontal > 0.1 and abs(yaw_error) > np.deg2rad(22.5):
            return self._turn_toward(yaw_error)
        preferred = []
        if abs(delta[2]) > 0.12:
            preferred.append(ACTION["up"] if delta[2] > 0 else ACTION["down"])
        if horizontal > 0.1:
            preferred.append(ACTION["forward"])
        for action in preferred:
            if valid[action]:
                return action
        # Blocked: the valid translation that best closes the distance to the waypoint.
        translations = [ACTION[name] for name in ("forward", "backward", "left", "right", "up", "down")]
        remaining = np.linalg.norm(candidates[translations, :3] - waypoint, axis=1)
        remaining[~valid[translations]] = np.inf
        if np.isfinite(remaining).any() and remaining.min() < np.linalg.norm(delta) - 1e-6:
            return translations[int(np.argmin(remaining))]
        return None  # the waypoint cannot be approached with the primitives from here

    def act(self, env, observations: dict) -> dict[str, int]:
        return self.step_plans(env, self.replans(env), {}, {})

    def replans(self, env) -> dict[int, bool]:
        """The agents that replan in this step's `act`, each with `keep_current` (True for the periodic
        replan, whose current cluster gets the hysteresis bonus; False when its goal is gone, it has none,
        or its last move was blocked)."""
        if self._grid is not env.scene.grid or len(self._plans) != len(env.possible_agents):
            self.reset(env, 0)
        n = len(env.agents)
        moved = np.ones(n, dtype=bool)
        if self._last_poses is not None and len(self._last_poses) == n:
            translated = np.array([PRIMITIVES[a][1] != (0, 0, 0) for a in self._last_actions])
            moved = ~(translated & np.all(np.isclose(self._last_poses, env.poses), axis=1))
        replans = {}
        for index in range(n):
            plan = self._plans[index]
            vanished = plan.goal is not None and not env.team_map.frontier.reshape(-1)[plan.goal]
            if plan.goal is None or vanished or not moved[index]:
                replans[index] = False
            elif plan.age + 1 > self.replan_every:
                replans[index] = True
        return replans

    def step_plans(self, env, replans: dict[int, bool], rankings: dict[int, GoalRanking | None],
                   choices: dict[int, int]) -> dict[str, int]:
        """One step's primitives: agents act in turn, each replanning (`replans`) first. A ranking given in
        `rankings` (from `rank`, this same state) is committed to at `choices[index]` (default 0, the
        planner's own choice); an agent of `replans` without one ranks when its turn comes, after its
        teammates' new goals."""
        n = len(env.agents)
        actions = np.zeros(n, dtype=np.int64)
        committed: dict[int, np.ndarray] = {}
        for index in range(n):
            plan = self._plans[index]
            plan.age += 1
            if index in replans:
                ranking = rankings[index] if index in rankings else self.rank(env, index, replans[index])
                self._commit(env, index, ranking, choices.get(index, 0))
            candidates = candidate_poses(env, env.poses[index])
            valid = candidate_validity(env, index, candidates, committed)
            action = self._decide(env, index, plan, valid, candidates)
            actions[index] = action
            committed[index] = candidates[action, :3] if valid[action] else env.poses[index, :3]
        self._last_poses = env.poses.copy()
        self._last_actions = actions.copy()
        return {agent: int(actions[i]) for i, agent in enumerate(env.agents)}

    def _decide(self, env, index: int, plan: _AgentPlan, valid: np.ndarray, candidates: np.ndarray) -> int:
        for _ in range(3):  # give up on at most a couple of goals per step
            if plan.goal is None:
                return ACTION["yaw_left"]  # nothing reachable to explore: look around
            position = env.poses[index, :3]
            if np.linalg.norm(plan.path[-1] - position) <= 0.3:
                action = self._face(env, index, plan)
            else:
                action = self._travel(env, index, plan, valid, candidates)
            if action is not None:
                return action
            # Faced the frontier and it is still there, or its path cannot be followed: give up on it.
            self._give_up_near_goal(env, plan)
            self._plan(env, index, keep_current=False)
        return ACTION["yaw_left"]
