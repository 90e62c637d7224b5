"""A scene: a z-up metric triangle mesh with colours, its flight volume and GT surface samples."""

from __future__ import annotations

import hashlib
from dataclasses import asdict, dataclass
from functools import cached_property

import numpy as np
import trimesh
from scipy import ndimage

from colmar.errors import SceneError
from colmar.mapping.occupancy import GridSpec
from colmar.scenes.cache import cache_key, cached_arrays
from colmar.sensing.renderer import MeshRenderer


@dataclass(frozen=True)
class SceneParams:
    """How a mesh is turned into a simulation scene (all cached per mesh content)."""

    agent_radius: float = 0.15
    cell_size: float = 0.1
    gt_samples_per_m2: float = 10_000.0  # one per cm^2
    gt_max_samples: int = 200_000
    gt_seed: int = 0


MAX_EXTENT_M = 100.0  # a side longer than this is not one indoor scene (a mesh in mm or cm, most likely)
MAX_GRID_CELLS = 30_000_000  # occupancy cells; the flight volume and maps are built over all of them


def check_scene_size(name: str, bounds: np.ndarray, cell_size: float) -> None:
    """Before anything is allocated from the bounds: a one-line SceneError for a scene far too large."""
    extent = bounds[1] - bounds[0]
    size = " x ".join(f"{side:,.1f}" for side in extent)
    if extent.max() > MAX_EXTENT_M:
        raise SceneError(f"{name}: {size} m is too large for an indoor scene (at most {MAX_EXTENT_M:.0f} m a side); "
                         f"a mesh in millimetres needs --scale 0.001, in centimetres --scale 0.01")
    cells = int(np.prod(np.ceil(extent / cell_size) + 2))
    if cells > MAX_GRID_CELLS:
        raise SceneError(f"{name}: {size} m makes {cells:,} occupancy cells of {cell_size} m (at most "
                         f"{MAX_GRID_CELLS:,}); check its units (--scale) or use a coarser env.map.cell_size")


class Scene:
    """Everything about one environment that does not change during an episode."""

    def __init__(self, name: str, mesh: trimesh.Trimesh, params: SceneParams = SceneParams(),
                 gt_points: np.ndarray | None = None):
        if len(mesh.faces) == 0:
            raise SceneError(f"{name}: mesh has no triangles")
        self.name = name
        self.mesh = mesh
        self.params = params
        self.bounds = np.asarray(mesh.bounds, dtype=np.float64)
        check_scene_size(name, self.bounds, params.cell_size)
        colors = mesh.visual.vertex_colors if mesh.visual.kind == "vertex" else None
        if colors is None:
            colors = np.full((len(mesh.vertices), 4), 180, dtype=np.uint8)
        self.renderer = MeshRenderer(mesh.vertices, mesh.faces, colors)
        self._given_gt_points = gt_points
        self.grid = GridSpec.from_bounds(self.bounds[0], self.bounds[1], params.cell_size, padding=params.cell_size)
        flight = self._flight_volume()
        self.flight_mask: np.ndarray = flight["mask"]
        if not self.flight_mask.any():
            raise SceneError(
                f"{name}: no free space to fly in (no indoor cell with clearance >= {params.agent_radius} m)")
        z_cells = np.flatnonzero(self.flight_mask.any(axis=(0, 1)))
        self.flight_band = (int(z_cells[0]), int(z_cells[-1]) + 1)  # z-index range [lo, hi)

    @cached_property
    def floor_height(self) -> float:
        """z of the floor under the flight volume: the median first hit straight down from its cells (a mesh's
        lowest point may be a slab's underside, and its normals may face either way)."""
        cells = np.argwhere(self.flight_mask)
        centres = self.grid.origin + (cells[:: max(1, len(cells) // 2000)] + 0.5) * self.grid.cell_size
        down = np.broadcast_to(np.array([0.0, 0.0, -1.0]), centres.shape)
        t = self.renderer.first_hit(centres, down)
        hit = np.isfinite(t)
        return float(np.median(centres[hit, 2] - t[hit])) if hit.any() else float(self.bounds[0, 2])

    @cached_property
    def content_hash(self) -> str:
        digest = hashlib.sha256()
        digest.update(np.ascontiguousarray(self.mesh.vertices, dtype=np.float32).tobytes())
        digest.update(np.ascontiguousarray(self.mesh.faces, dtype=np.int64).tobytes())
        return digest.hexdigest()

    def _cached(self, kind: str, extra: dict, compute):
        return cached_arrays(cache_key(kind, self.content_hash, {**asdict(self.params), **extra}), compute)

    def _flight_volume(self) -> dict[str, np.ndarray]:
        def compute():
            centers = self.grid.cell_centers().reshape(-1, 3)
            clear = self.renderer.distance(centers) >= self.params.agent_radius
            candidates = centers[clear]
            up = np.tile([0.0, 0.0, 1.0], (len(candidates), 1))
            # Indoors: geometry straight above and below (no sky, no space under a backdrop).
            indoors = np.isfinite(self.renderer.first_hit(candidates, up)) & \
                np.isfinite(self.renderer.first_hit(candidates, -up))
            free = np.zeros(len(centers), dtype=bool)
            free[np.flatnonzero(clear)[indoors]] = True
            free = free.reshape(self.grid.shape)
            labels, count = ndimage.label(free)  # 6-connectivity
            if count == 0:
                return {"mask": free}
            sizes = np.bincount(labels.ravel())[1:]
            return {"mask": labels == (1 + int(np.argmax(sizes)))}
        return self._cached("flight", {}, compute)

    @cached_property
    def gt_points(self) -> np.ndarray:
        """(M, 3) float64 ground-truth surface samples at the configured density (seeded)."""
        if self._given_gt_points is not None:
            return np.asarray(self._given_gt_points, dtype=np.float64)

        def compute():
            count = int(min(self.params.gt_max_samples, max(1000, self.mesh.area * self.params.gt_samples_per_m2)))
            points, _ = trimesh.sample.sample_surface(self.mesh, count, seed=self.params.gt_seed)
            return {"points": np.asarray(points, dtype=np.float64)}
        return self._cached("gt", {}, compute)["points"]

    def in_flight_volume(self, points: np.ndarray) -> np.ndarray:
        flat = self.grid.flat_index(np.asarray(points, dtype=np.float64).reshape(-1, 3))
        inside = flat >= 0
        result = np.zeros(len(flat), dtype=bool)
        result[inside] = self.flight_mask.ravel()[flat[inside]]
        return result

    def clearance(self, points: np.ndarray) -> np.ndarray:
        return self.renderer.distance(points)

    def sample_start_poses(self, count: int, rng: np.random.Generator, min_separation: float = 0.5) -> np.ndarray:
        """(count, 5) collision-free poses (x, y, z, yaw, pitch=0) in the flight volume, pairwise apart."""
        cells = np.argwhere(self.flight_mask)
        centers = self.grid.origin + (cells + 0.5) * self.grid.cell_size
        order = rng.permutation(len(centers))
        if min_separation <= 0.0:
            chosen = centers[order[:count]]
        else:
            # Greedy over one seeded permutation: keep a cell if it is far from all kept ones.
            picked: list[int] = []
            for index in order:
                if not picked or np.linalg.norm(centers[picked] - centers[index], axis=1).min() >= min_separation:
                    picked.append(index)
                    if len(picked) == count:
                        break
            chosen = centers[picked]
        if len(chosen) < count:
            raise SceneError(f"{self.name}: cannot place {count} agents {min_separation} m apart in the flight volume")
        yaws = rng.uniform(-np.pi, np.pi, size=count)
        return np.column_stack([chosen, yaws, np.zeros(count)])

    def info(self) -> dict:
        cell_volume = self.grid.cell_size ** 3
        return {
            "name": self.name,
            "triangles": int(len(self.mesh.faces)),
            "bounds": self.bounds.tolist(),
            "flight_volume": {
                "cells": int(self.flight_mask.sum()),
                "cell_size": self.grid.cell_size,
                "cubic_metres": round(float(self.flight_mask.sum() * cell_volume), 3),
            },
            "gt_samples": int(len(self.gt_points)),
        }
