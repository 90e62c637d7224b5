"""Fixed held-out test views per scene for the photometric metrics (DESIGN.md, Metrics).

The views depend only on the scene (its flight volume and mesh) and a seed, never on a
policy: seeded positions in the flight volume with seeded yaw and a small pitch, kept when
the rendered depth is at least MIN_VALID valid and its median at least MIN_MEDIAN_DEPTH,
i.e. the camera faces surfaces from some distance.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from colmar.errors import SceneError
from colmar.geometry import PinholeCamera, backproject, extrinsic_matrices

MIN_VALID = 0.8
MIN_MEDIAN_DEPTH = 1.0
MAX_PITCH = np.deg2rad(20.0)
MIN_SEPARATION = 0.3  # metres between chosen view positions, relaxed when the volume is small
CANDIDATES_PER_ROUND = 64
ROUNDS = 16


def test_views(scene, camera: PinholeCamera, count: int = 8, seed: int = 0) -> np.ndarray:
    """(count, 4, 4) float64 world->camera extrinsics of the scene's held-out views (seeded)."""
    if count <= 0:
        return np.zeros((0, 4, 4))
    rng = np.random.default_rng([seed, 0x7E57])
    cells = np.argwhere(scene.flight_mask)
    cell = scene.grid.cell_size
    chosen_poses: list[np.ndarray] = []
    for _ in range(ROUNDS):
        picks = cells[rng.integers(0, len(cells), CANDIDATES_PER_ROUND)]
        positions = scene.grid.origin + (picks + rng.uniform(0.25, 0.75, size=picks.shape)) * cell
        yaws = rng.uniform(-np.pi, np.pi, CANDIDATES_PER_ROUND)
        pitches = rng.uniform(-MAX_PITCH, MAX_PITCH, CANDIDATES_PER_ROUND)
        poses = np.column_stack([positions, yaws, pitches])
        depth, _ = scene.renderer.render(camera, extrinsic_matrices(poses), with_color=False)
        for pose, image in zip(poses, depth):
            valid = image > 0
            if valid.mean() < MIN_VALID or np.median(image[valid]) < MIN_MEDIAN_DEPTH:
                continue
            if chosen_poses and \
                    np.linalg.norm(np.asarray(chosen_poses)[:, :3] - pose[:3], axis=1).min() < MIN_SEPARATION:
                continue
            chosen_poses.append(pose)
            if len(chosen_poses) == count:
                return extrinsic_matrices(np.asarray(chosen_poses))
    raise SceneError(f"{scene.name}: found only {len(chosen_poses)} of {count} test views facing surfaces "
                     f"(>= {MIN_VALID:.0%} valid, median depth >= {MIN_MEDIAN_DEPTH} m)")


test_views.__test__ = False  # not a pytest test, whatever imports it


def render_test_views(scene, camera: PinholeCamera, count: int = 8, seed: int = 0) -> list:
    """GT views [(rgb uint8 HxWx3, depth float32 HxW, extrinsic 4x4, camera)] of `test_views`."""
    extrinsics = test_views(scene, camera, count, seed)
    depth, rgb = scene.renderer.render(camera, extrinsics)
    return [(rgb[i], depth[i], extrinsics[i], camera) for i in range(len(extrinsics))]


def observed_masks(views, observed_points: np.ndarray, radius: float = 0.1) -> np.ndarray:
    """(V, H, W) bool: GT pixels whose back-projected surface point lies within `radius` of an
    observed point (e.g. the episode's back-projected RGB-D or its TSDF cloud)."""
    masks = []
    tree = cKDTree(np.asarray(observed_points, dtype=np.float64).reshape(-1, 3)) if len(observed_points) else None
    for _, depth, extrinsic, camera in views:
        depth = np.asarray(depth)
        mask = np.zeros(depth.shape, dtype=bool)
        valid = depth > 0
        if tree is not None and valid.any():
            points = backproject(depth, camera, np.asarray(extrinsic, dtype=np.float64))
            distance, _ = tree.query(points, k=1, distance_upper_bound=radius)
            mask[valid] = np.isfinite(distance)
        masks.append(mask)
    return np.asarray(masks)
