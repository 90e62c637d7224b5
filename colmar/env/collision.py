"""Simultaneous move resolution: swept paths against the mesh, the flight volume and teammates.

A move is valid when every sample of its straight path (spaced at most r/4) keeps
distance >= r to the mesh and lies in the flight volume. Two agents whose paths
come within 2r are both blocked; a blocked agent's path shrinks to its start
point, which can block others, so blocking repeats until nothing changes. The
result is the same for every ordering of the agents.
"""

from __future__ import annotations

import numpy as np


def path_samples(starts: np.ndarray, ends: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Points along each segment, endpoints included, at most `spacing` apart: (points (K,3), owner (K,))."""
    lengths = np.linalg.norm(ends - starts, axis=1)
    counts = np.maximum(1, np.ceil(lengths / spacing).astype(np.int64)) + 1
    owner = np.repeat(np.arange(len(starts)), counts)
    offsets = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    fraction = offsets / np.repeat(counts - 1, counts)
    points = starts[owner] + fraction[:, None] * (ends - starts)[owner]
    return points, owner


def segment_distances(starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """(N, N) minimum distance between every pair of segments (closed form, clamped)."""
    n = len(starts)
    distances = np.full((n, n), np.inf)
    for i in range(n):
        for j in range(i + 1, n):
            distances[i, j] = distances[j, i] = segment_segment_distance(starts[i], ends[i], starts[j], ends[j])
    return distances


def segment_segment_distance(p0, p1, q0, q1) -> float:
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a, e, f = d1 @ d1, d2 @ d2, d2 @ r
    if a < 1e-12 and e < 1e-12:
        return float(np.linalg.norm(r))
    if a < 1e-12:
        s, t = 0.0, np.clip(f / e, 0.0, 1.0)
    else:
        c = d1 @ r
        if e < 1e-12:
            s, t = np.clip(-c / a, 0.0, 1.0), 0.0
        else:
            b = d1 @ d2
            denominator = a * e - b * b
            s = np.clip((b * f - c * e) / denominator, 0.0, 1.0) if denominator > 1e-12 else 0.0
            t = (b * s + f) / e
            if t < 0.0:
                s, t = np.clip(-c / a, 0.0, 1.0), 0.0
            elif t > 1.0:
                s, t = np.clip((b - c) / a, 0.0, 1.0), 1.0
    return float(np.linalg.norm(p0 + s * d1 - (q0 + t * d2)))


def blocked_by_scene(scene, starts: np.ndarray, ends: np.ndarray, radius: float) -> np.ndarray:
    """(N,) True where the swept path leaves the flight volume or comes closer than r to the mesh."""
    moving = np.linalg.norm(ends - starts, axis=1) > 1e-9
    blocked = np.zeros(len(starts), dtype=bool)
    if not moving.any():
        return blocked
    points, owner = path_samples(starts[moving], ends[moving], radius / 4.0)
    bad = (scene.clearance(points) < radius) | ~scene.in_flight_volume(points)
    blocked[np.flatnonzero(moving)] = np.bincount(owner, weights=bad, minlength=int(moving.sum())) > 0
    return blocked


def near_teammates(starts: np.ndarray, ends: np.ndarray, owners: np.ndarray, positions: np.ndarray,
                   radius: float) -> np.ndarray:
    """(K,) True where path k (starts[k] -> ends[k], of agent owners[k]) comes within 2r of another agent's
    current position (positions (N, 3)): the move that simultaneous resolution blocks when that teammate stays."""
    direction = ends - starts
    length2 = np.maximum((direction ** 2).sum(axis=1), 1e-12)
    offsets = positions[None, :, :] - starts[:, None, :]  # (K, N, 3)
    along = np.clip((offsets * direction[:, None, :]).sum(axis=2) / length2[:, None], 0.0, 1.0)
    distances = np.linalg.norm(offsets - along[..., None] * direction[:, None, :], axis=2)
    distances[np.arange(len(starts)), owners] = np.inf  # an agent's own position
    moving = np.linalg.norm(direction, axis=1) > 1e-9
    return moving & (distances.min(axis=1) < 2.0 * radius)


def resolve_moves(scene, starts: np.ndarray, proposals: np.ndarray, radius: float) -> np.ndarray:
    """(N,) blocked mask for simultaneous moves from `starts` to `proposals` (positions, (N, 3))."""
    blocked = blocked_by_scene(scene, starts, proposals, radius)
    while True:
        ends = np.where(blocked[:, None], starts, proposals)
        close = segment_distances(starts, ends) < 2.0 * radius
        # A pair too close blocks both agents, but only agents that were trying to move.
        newly = close.any(axis=1) & ~blocked & (np.linalg.norm(proposals - starts, axis=1) > 1e-9)
        if not newly.any():
            return blocked
        blocked |= newly
