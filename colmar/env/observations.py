"""Per-agent observations built from the one fused team map (DESIGN.md, Observations).

Spatial channels, all resampled to map_size x map_size and stacked:
    0       depth / max_range
    1..4    ego occupancy crop rotated to the heading: free, occupied, frontier, unknown
    5..8    global top-down team map: visited, free, occupied, frontier
    9, 10   own position, teammates' positions (on the global map)
Temporal: the current pose descriptor (position normalised to [-1, 1] by the scene
bounds, sin/cos yaw, sin/cos pitch) and the last `pose_history` descriptors.

Resampling is nearest-neighbour through index tables computed once per scene, so a
step costs a few gathers.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from colmar.env.config import EnvConfig
from colmar.env.primitives import num_primitives
from colmar.mapping.occupancy import TOP_FREE, TOP_FRONTIER, TOP_OCCUPIED, TOP_UNKNOWN

DEPTH_CHANNEL = 0
EGO_CHANNELS = (1, 2, 3, 4)
GLOBAL_CHANNELS = (5, 6, 7, 8, 9, 10)
TEAMMATE_CHANNEL = 10
LOCAL_CHANNELS = (DEPTH_CHANNEL, *EGO_CHANNELS)
NUM_SPATIAL_CHANNELS = 11
POSE_SIZE = 7
_EGO_CODES = (TOP_FREE, TOP_OCCUPIED, TOP_FRONTIER, TOP_UNKNOWN)


def observation_space(config: EnvConfig) -> spaces.Dict:
    size, history = config.observation.map_size, config.observation.pose_history
    parts = {
        "spatial": spaces.Box(0.0, 1.0, (NUM_SPATIAL_CHANNELS, size, size), np.float32),
        "pose": spaces.Box(-1.0, 1.0, (POSE_SIZE,), np.float32),
        "pose_history": spaces.Box(-1.0, 1.0, (history, POSE_SIZE), np.float32),
    }
    if config.action_mask:
        parts["action_mask"] = spaces.Box(0.0, 1.0, (num_primitives(config.stay_action),), np.float32)
    return spaces.Dict(parts)


def pose_descriptors(poses: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """(N, 7) float32: position scaled to [-1, 1] over the scene bounds, sin/cos of yaw and pitch."""
    lo, hi = bounds
    position = np.clip(2.0 * (poses[:, :3] - lo) / np.maximum(hi - lo, 1e-6) - 1.0, -1.0, 1.0)
    yaw, pitch = poses[:, 3], poses[:, 4]
    return np.column_stack([position, np.sin(yaw), np.cos(yaw), np.sin(pitch), np.cos(pitch)]).astype(np.float32)


class ObservationBuilder:
    """Precomputes the resampling tables of one scene and builds stacked observations."""

    def __init__(self, grid, bounds: np.ndarray, config: EnvConfig):
        self.grid, self.bounds, self.config = grid, np.asarray(bounds), config
        size = config.observation.map_size
        nx, ny = grid.shape[:2]
        # Global map: the longer floor-plan side fills the image; the rest reads as unknown.
        cells_per_pixel = max(nx, ny) / size
        centers = (np.arange(size) + 0.5) * cells_per_pixel
        self._global_x = np.floor(centers).astype(np.int64)
        self._global_y = np.floor(centers).astype(np.int64)
        self._global_valid = (self._global_x[:, None] < nx) & (self._global_y[None, :] < ny)
        self._global_x = np.minimum(self._global_x, nx - 1)
        self._global_y = np.minimum(self._global_y, ny - 1)
        self._cells_per_pixel = cells_per_pixel
        # Ego crop: row 0 is farthest ahead, column 0 farthest left.
        resolution = config.observation.ego_extent / size
        offsets = (size / 2.0 - np.arange(size) - 0.5) * resolution
        self._ego_forward = np.repeat(offsets[:, None], size, axis=1)
        self._ego_left = np.repeat(offsets[None, :], size, axis=0)
        depth_rows = np.floor((np.arange(size) + 0.5) * config.sensor.height / size).astype(np.int64)
        depth_cols = np.floor((np.arange(size) + 0.5) * config.sensor.width / size).astype(np.int64)
        self._depth_index = np.ix_(depth_rows, depth_cols)

    def global_pixel(self, positions: np.ndarray) -> np.ndarray:
        """(N, 2) pixel of each position on the global map."""
        cells = np.floor((positions[:, :2] - self.grid.origin[:2]) / self.grid.cell_size)
        pixels = np.floor(cells / self._cells_per_pixel).astype(np.int64)
        return np.clip(pixels, 0, self.config.observation.map_size - 1)

    def ego_crops(self, top: np.ndarray, poses: np.ndarray) -> np.ndarray:
        """(N, S, S) top-down codes around each agent, rotated so that ahead is up."""
        yaw = poses[:, 3][:, None, None]
        world_x = poses[:, 0][:, None, None] + self._ego_forward * np.cos(yaw) - self._ego_left * np.sin(yaw)
        world_y = poses[:, 1][:, None, None] + self._ego_forward * np.sin(yaw) + self._ego_left * np.cos(yaw)
        ix = np.floor((world_x - self.grid.origin[0]) / self.grid.cell_size).astype(np.int64)
        iy = np.floor((world_y - self.grid.origin[1]) / self.grid.cell_size).astype(np.int64)
        inside = (ix >= 0) & (ix < top.shape[0]) & (iy >= 0) & (iy < top.shape[1])
        codes = top[np.clip(ix, 0, top.shape[0] - 1), np.clip(iy, 0, top.shape[1] - 1)]
        return np.where(inside, codes, TOP_UNKNOWN)

    def spatial(self, depths: np.ndarray, top: np.ndarray, visited: np.ndarray, poses: np.ndarray) -> np.ndarray:
        """(N, 11, S, S) float32 spatial stacks for all agents."""
        n, size = len(poses), self.config.observation.map_size
        out = np.zeros((n, NUM_SPATIAL_CHANNELS, size, size), dtype=np.float32)
        out[:, DEPTH_CHANNEL] = depths[(slice(None), *self._depth_index)] / self.config.sensor.max_range
        crops = self.ego_crops(top, poses)
        for channel, code in zip(EGO_CHANNELS, _EGO_CODES):
            out[:, channel] = crops == code
        team_map = top[np.ix_(self._global_x, self._global_y)]
        team_visited = visited[np.ix_(self._global_x, self._global_y)]
        shared = np.stack([team_visited > 0, team_map == TOP_FREE, team_map == TOP_OCCUPIED,
                           team_map == TOP_FRONTIER]) & self._global_valid
        out[:, 5:9] = shared
        pixels = self.global_pixel(poses)
        everyone = np.zeros((size, size), dtype=np.float32)
        everyone[pixels[:, 0], pixels[:, 1]] = 1.0
        for agent, (row, col) in enumerate(pixels):
            out[agent, 9, row, col] = 1.0
            others = everyone.copy()
            if (pixels == pixels[agent]).all(axis=1).sum() == 1:
                others[row, col] = 0.0  # only this agent stands on that pixel
            out[agent, TEAMMATE_CHANNEL] = others
        return out
