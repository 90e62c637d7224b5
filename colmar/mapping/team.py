"""The one map a team shares: TSDF surface, occupancy/frontier grid and visit cells.

`fuse_step` follows DESIGN.md's step semantics: every agent's `d_before` is
rendered from the map as it was, all frames are fused, then every `d_after` is
rendered from the updated map (for marginal credit, one agent at a time). Each
render is bounded by the blocks the agent's own frame touches (its frustum),
which is what keeps a step cheap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from colmar.geometry import PinholeCamera
from colmar.mapping.occupancy import OccupancyGrid, VisitMap, frontier_ratio, top_down, updated_frontier
from colmar.mapping.tsdf import TSDFConfig, TSDFMap
from colmar.stages import stage


@dataclass
class FusionResult:
    depth_before: np.ndarray  # (N, h, w) TSDF render before the step's fusion, at the render camera's size
    depth_after: np.ndarray  # (N, h, w) TSDF render after it
    newly_occupied: np.ndarray  # flat occupancy indices that became occupied
    hits_per_frame: list[np.ndarray]  # each agent's frame's in-grid occupancy hit cells (flat, may repeat)


class TeamMap:
    def __init__(self, scene, tsdf_config: TSDFConfig, visit_cell_size: float = 0.5, min_frontier_cluster: int = 5,
                 tsdf: TSDFMap | None = None):
        """`tsdf`: a map to reuse (an env keeps one across its scenes; `reset` clears it), else a new one."""
        self.scene = scene
        self.tsdf = tsdf if tsdf is not None else TSDFMap(tsdf_config)
        self.occupancy = OccupancyGrid(scene.grid)
        self.visits = VisitMap.for_grid(scene.grid, visit_cell_size)
        self.min_frontier_cluster = min_frontier_cluster
        self.frontier = np.zeros(scene.grid.shape, dtype=bool)

    def reset(self) -> None:
        self.tsdf.reset()
        self.occupancy.reset()
        self.visits.reset()
        self.frontier[:] = False

    def fuse_step(self, depths: np.ndarray, rgbs: np.ndarray, camera: PinholeCamera,
                  extrinsics: np.ndarray, render_camera: PinholeCamera | None = None,
                  order: np.ndarray | None = None) -> FusionResult:
        """Fuse the (N, H, W) frames taken with `camera`; `render_camera` (default `camera`: the same pose and
        field of view, possibly fewer pixels) is what d_before and d_after are rendered with. With `order` (a
        permutation of the agents), frames are fused one at a time in that order and each agent's d_before and
        d_after bracket its own frame only: the same renders and integrations, in another sequence."""
        render_camera = render_camera or camera
        with stage("env.tsdf"):
            frames = [self.tsdf.frame(depth, camera, extrinsic) for depth, extrinsic in zip(depths, extrinsics)]
            if order is None:
                before = self._rendered_depths(render_camera, extrinsics, frames)
                for frame, rgb in zip(frames, rgbs):
                    self.tsdf.integrate_frame(frame, rgb, camera)
                after = self._rendered_depths(render_camera, extrinsics, frames)
            else:
                before, after = [None] * len(frames), [None] * len(frames)
                for agent in order:
                    before[agent] = self._rendered_depth(render_camera, extrinsics[agent], frames[agent])
                    self.tsdf.integrate_frame(frames[agent], rgbs[agent], camera)
                    after[agent] = self._rendered_depth(render_camera, extrinsics[agent], frames[agent])
                before, after = np.stack(before), np.stack(after)
        with stage("env.occupancy"):
            state_before = self.occupancy.state.copy()
            newly_occupied, hits_per_frame = self.occupancy.integrate_many(depths, camera, extrinsics, return_hits=True)
        with stage("env.frontier"):
            changed = np.flatnonzero(state_before != self.occupancy.state)
            self.frontier = updated_frontier(self.frontier, self.occupancy.state, self.scene.flight_mask, changed,
                                             self.min_frontier_cluster)
        return FusionResult(before, after, newly_occupied, hits_per_frame)

    def _rendered_depths(self, camera: PinholeCamera, extrinsics: np.ndarray, frames) -> np.ndarray:
        return np.stack([self._rendered_depth(camera, extrinsic, frame) for extrinsic, frame in zip(extrinsics, frames)])

    def _rendered_depth(self, camera: PinholeCamera, extrinsic: np.ndarray, frame) -> np.ndarray:
        return self.tsdf.render(camera, extrinsic, frame.blocks, with_color=False)[0]

    def top_down(self) -> np.ndarray:
        return top_down(self.occupancy.state, self.frontier, *self.scene.flight_band)

    def visited_on_grid(self) -> np.ndarray:
        grid = self.scene.grid
        return self.visits.resample_to(grid.shape[:2], grid.cell_size, grid.origin[:2])

    def frontier_ratio(self) -> float:
        return frontier_ratio(self.occupancy.state, self.frontier, self.scene.flight_mask)

    @property
    def frontier_cells(self) -> int:
        return int(np.count_nonzero(self.frontier))
