"""The COLMAR reward as pure functions (DESIGN.md, Reward).

    r_i = w_ucov * g_ucov_i + b_team - p_stag_i - p_col_i - p_crowd_i

Every function takes arrays over agents and returns arrays over agents, so each
term can be tested on constructed cases and reported separately in `infos`.
"""

from __future__ import annotations

import numpy as np

from colmar.env.config import RewardConfig


def gained_pixels(depth_before: np.ndarray, depth_after: np.ndarray, margin: float) -> np.ndarray:
    """(N, H, W) pixels the fusion gained: newly valid, or now nearer by more than `margin` (one voxel).

    The margin keeps TSDF averaging jitter on re-fused views from counting as gain.
    """
    valid_after = depth_after > 0
    newly_valid = valid_after & ~(depth_before > 0)
    nearer = valid_after & (depth_before > 0) & (depth_after < depth_before - margin)
    return newly_valid | nearer


def local_coverage_gain(gained: np.ndarray) -> np.ndarray:
    """g_lcov: the fraction of each agent's pixels that were gained."""
    return gained.reshape(len(gained), -1).mean(axis=1)


def overlap_factors(cells_per_agent: list[np.ndarray]) -> np.ndarray:
    """overlap_i: mean, over the cells agent i gained, of how many agents gained that cell (1 if none)."""
    unique_cells = [np.unique(cells) for cells in cells_per_agent]
    if not any(len(cells) for cells in unique_cells):
        return np.ones(len(unique_cells))
    all_cells, counts = np.unique(np.concatenate(unique_cells), return_counts=True)
    overlaps = np.ones(len(unique_cells))
    for agent, cells in enumerate(unique_cells):
        if len(cells):
            overlaps[agent] = counts[np.searchsorted(all_cells, cells)].mean()
    return overlaps


def unique_coverage_gain(local_gain: np.ndarray, entered_new_cell: np.ndarray, overlap: np.ndarray,
                         config: RewardConfig) -> np.ndarray:
    """g_ucov = (g_lcov + b_new * 1[new cell]) / overlap; without the unique-coverage switch, no division."""
    gain = local_gain + config.b_new * entered_new_cell.astype(np.float64)
    return gain / overlap if config.unique_coverage else gain


def team_bonus(newly_occupied_cells: int, n_alive: int, config: RewardConfig) -> float:
    """b_team = w_team * n_new / n_alive, n_new in units of team_cell_scale cells."""
    if not config.team_bonus or n_alive == 0:
        return 0.0
    return config.w_team * (newly_occupied_cells / config.team_cell_scale) / n_alive


def team_bonus_shares(newly_occupied: np.ndarray, hits_per_agent: list[np.ndarray], config: RewardConfig) -> np.ndarray:
    """b_team_i under marginal credit: each newly occupied cell's w_team / team_cell_scale split evenly among the
    agents whose frame hit it (its Shapley value in the team's union of cells); the team's total is b_team's."""
    shares = np.zeros(len(hits_per_agent))
    if not config.team_bonus or not len(newly_occupied):
        return shares
    hit_by = np.stack([np.isin(newly_occupied, hits) for hits in hits_per_agent])  # (N, n_new)
    hitters = np.maximum(hit_by.sum(axis=0), 1)  # a cell no frame hit (none should be) counts for nobody
    return config.w_team * (hit_by / hitters).sum(axis=1) / config.team_cell_scale


def stagnation_penalty(pose_unchanged: np.ndarray, window_displacement: np.ndarray, gained_any: np.ndarray,
                       translated: np.ndarray, config: RewardConfig) -> np.ndarray:
    """p_stag when the pose did not change, or on weak motion: a translation step whose net
    displacement over the window is under the threshold and that gained nothing. A turn in
    place to look is not weak motion."""
    weak_motion = translated & (window_displacement < config.stag_min_displacement) & ~gained_any
    return np.where(pose_unchanged | weak_motion, config.p_stag, 0.0)


def collision_penalty(blocked: np.ndarray, config: RewardConfig) -> np.ndarray:
    return np.where(blocked, config.p_col, 0.0)


def crowding_penalty(positions: np.ndarray, config: RewardConfig) -> np.ndarray:
    """p_crowd = p * max(0, 1 - d_nn / radius), d_nn the distance to the nearest teammate."""
    if len(positions) < 2:
        return np.zeros(len(positions))
    distances = np.linalg.norm(positions[:, None] - positions[None], axis=-1)
    np.fill_diagonal(distances, np.inf)
    nearest = distances.min(axis=1)
    return config.p_crowd * np.maximum(0.0, 1.0 - nearest / config.crowd_radius)


def combine_terms(unique_gain: np.ndarray, bonus: float | np.ndarray, stagnation: np.ndarray, collision: np.ndarray,
                  crowding: np.ndarray, config: RewardConfig) -> dict[str, np.ndarray]:
    """All terms as arrays over agents plus their total; penalties are zero when switched off. `bonus` is the
    shared team bonus, or one share per agent."""
    n = len(unique_gain)
    if not config.penalties:
        stagnation, collision, crowding = np.zeros(n), np.zeros(n), np.zeros(n)
    terms = {
        "coverage": config.w_ucov * unique_gain,
        "team": np.broadcast_to(np.asarray(bonus, dtype=np.float64), (n,)).copy(),
        "stagnation": -stagnation,
        "collision": -collision,
        "crowding": -crowding,
    }
    terms["total"] = sum(terms.values())
    return terms
