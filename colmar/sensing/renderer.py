"""Depth and RGB of a triangle mesh from pinhole cameras, by Open3D ray casting on the CPU.

All cameras of one call are cast in a single `RaycastingScene.cast_rays`, which
Open3D parallelises internally; per-camera calls would pay the dispatch cost N times.

Open3D casts on a TBB pool, which ignores OMP_NUM_THREADS and takes every core: a Ray
rollout worker reserved one core ran a second, TBB thread in CastRays beside its main one
(py-spy and gdb on a training run's workers: ~15 % of the main thread's CPU, partly spent
spinning in sched_yield), so two workers on two cores contended. `raycast_threads` caps
the casts by OMP_NUM_THREADS too (Ray sets it to an actor's CPUs): one knob for every pool.
"""

from __future__ import annotations

import dataclasses
import os

import numpy as np
import open3d as o3d

from colmar.geometry import PinholeCamera


def raycast_threads() -> int:
    """Threads of Open3D's ray casts: OMP_NUM_THREADS when set (a positive integer), else 0 (Open3D's choice,
    every core)."""
    value = os.environ.get("OMP_NUM_THREADS", "")
    return int(value) if value.isdigit() and int(value) > 0 else 0


class MeshRenderer:
    """Renders z-depth (metres, 0 = no hit within range) and vertex-colour RGB."""

    def __init__(self, vertices: np.ndarray, triangles: np.ndarray, vertex_colors: np.ndarray):
        self.vertices = np.ascontiguousarray(vertices, dtype=np.float32)
        self.triangles = np.ascontiguousarray(triangles, dtype=np.uint32)
        colors = np.asarray(vertex_colors)
        # Interpolate in float [0, 1]; RGBA inputs drop alpha.
        self.vertex_colors = (colors[:, :3].astype(np.float32) / 255.0) if colors.dtype == np.uint8 else colors[:, :3].astype(np.float32)
        self.raycasting_scene = o3d.t.geometry.RaycastingScene()
        self.raycasting_scene.add_triangles(o3d.core.Tensor(self.vertices), o3d.core.Tensor(self.triangles))
        self.threads = raycast_threads()

    def rays(self, camera: PinholeCamera, extrinsics: np.ndarray) -> np.ndarray:
        """(N, H, W, 6) float32 rays: camera centre and the unnormalised direction R^T K^-1 [u+.5, v+.5, 1]."""
        extrinsics = np.asarray(extrinsics, dtype=np.float64).reshape(-1, 4, 4)
        rotations, translations = extrinsics[:, :3, :3], extrinsics[:, :3, 3]
        centers = -np.einsum("nji,nj->ni", rotations, translations)
        pixel_rays = camera.pixel_rays()
        # d_i = sum_j p_j R_ji, i.e. p @ R: one matmul over all pixels (an einsum here was ~40x slower).
        directions = np.matmul(pixel_rays.reshape(1, -1, 3), rotations).reshape((-1, *pixel_rays.shape))
        origins = np.broadcast_to(centers[:, None, None, :], directions.shape)
        return np.concatenate([origins, directions], axis=-1).astype(np.float32)

    def render(self, camera: PinholeCamera, extrinsics: np.ndarray, with_color: bool = True, supersample: int = 1):
        """Depth (N, H, W) float32 and, if asked, RGB (N, H, W, 3) uint8; black where nothing is hit.

        `supersample` s (odd) casts s x s rays per pixel and box-filters their colour, as a real
        sensor integrates light over its pixel (a single ray per pixel aliases every edge). The
        depth stays the pixel centre's: with s odd, the middle sub-pixel ray is the centre ray.
        """
        if supersample != 1:
            return self._render_supersampled(camera, extrinsics, with_color, supersample)
        rays = self.rays(camera, extrinsics)
        hits = self.raycasting_scene.cast_rays(o3d.core.Tensor(rays), nthreads=self.threads)
        depth = hits["t_hit"].numpy()
        valid = np.isfinite(depth) & (depth <= camera.max_range)
        depth = np.where(valid, depth, 0.0).astype(np.float32)
        if not with_color:
            return depth, None
        return depth, self._shade(hits, valid)

    def _render_supersampled(self, camera: PinholeCamera, extrinsics: np.ndarray, with_color: bool, s: int):
        if s < 1 or s % 2 == 0:
            raise ValueError(f"supersample must be an odd positive integer (its middle ray is the pixel centre), got {s}")
        fine = dataclasses.replace(camera, width=camera.width * s, height=camera.height * s)
        depth, rgb = self.render(fine, extrinsics, with_color)
        centre = depth[:, s // 2::s, s // 2::s]
        if rgb is None:
            return centre, None
        blocks = rgb.reshape(len(rgb), camera.height, s, camera.width, s, 3).astype(np.float32)
        return centre, np.clip(np.rint(blocks.mean(axis=(2, 4))), 0, 255).astype(np.uint8)

    def _shade(self, hits, valid: np.ndarray) -> np.ndarray:
        # Open3D's primitive_uvs (u, v) weight vertices 1 and 2; vertex 0 gets 1 - u - v.
        triangle_ids = np.where(valid, hits["primitive_ids"].numpy(), 0).astype(np.int64)
        uv = hits["primitive_uvs"].numpy()
        corners = self.triangles[triangle_ids]
        weights = np.stack([1.0 - uv[..., 0] - uv[..., 1], uv[..., 0], uv[..., 1]], axis=-1)
        rgb = np.einsum("...k,...kc->...c", weights, self.vertex_colors[corners])
        rgb = np.where(valid[..., None], rgb, 0.0)
        return np.clip(np.rint(rgb * 255.0), 0, 255).astype(np.uint8)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Unsigned distance (M,) from each point to the mesh surface."""
        query = o3d.core.Tensor(np.ascontiguousarray(points, dtype=np.float32).reshape(-1, 3))
        return self.raycasting_scene.compute_distance(query, nthreads=self.threads).numpy()

    def first_hit(self, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """Ray parameter t (M,) of the first hit along origin + t*direction, inf where none."""
        rays = np.concatenate([origins, directions], axis=-1).astype(np.float32).reshape(-1, 6)
        return self.raycasting_scene.cast_rays(o3d.core.Tensor(rays), nthreads=self.threads)["t_hit"].numpy()
