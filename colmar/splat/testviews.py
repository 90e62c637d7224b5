"""Fixed held-out test views per scene for the photometric metrics (DESIGN.md, Metrics).

The views depend only on the scene (its flight volume and mesh) and a seed, never on a
policy: seeded positions in the flight volume with seeded yaw and a small pitch, kept when
the rendered depth is at least MIN_VALID valid and its median at least MIN_MEDIAN_DEPTH,
i.e. the camera faces surfaces from some distance.

PSNR is reported over all pixels and over the pixels the episode observed
(`observed_masks`): those whose GT surface point one of the episode's RGB-D views saw
(a depth-consistent projection). A pixel within 10 cm of an observed point is not enough:
that marked unseen walls next to seen corners as observed (living-room, frontier, N=2:
one test view 93 % "observed", 89 % seen).
"""

from __future__ import annotations

import numpy as np

from colmar.errors import SceneError
from colmar.geometry import PinholeCamera, backproject, extrinsic_matrices
from colmar.splat.views import ViewSet

# Per-view PSNR on one living-room fit spreads with a standard deviation of ~4.6 dB (13-33 dB:
# a view low beside an unseen wall vs one of a well-seen wall), so the mean of 8 views has a
# standard error of ~1.6 dB, too coarse to compare fits or methods; 32 views: ~0.8 dB.
TEST_VIEW_COUNT = 32
TEST_VIEW_SEED = 0
MIN_VALID = 0.8
MIN_MEDIAN_DEPTH = 1.0
MAX_PITCH = np.deg2rad(20.0)
MIN_SEPARATION = 0.3  # metres between chosen view positions
CANDIDATES_PER_ROUND = 64
ROUNDS = 16


def test_views(scene, camera: PinholeCamera, count: int = TEST_VIEW_COUNT, seed: int = TEST_VIEW_SEED) -> np.ndarray:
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


def render_test_views(scene, camera: PinholeCamera, count: int = TEST_VIEW_COUNT, seed: int = TEST_VIEW_SEED,
                      supersample: int = 1) -> ViewSet:
    """The GT views of `test_views`, rendered as the episode's views were (`supersample`: see
    MeshRenderer.render)."""
    extrinsics = test_views(scene, camera, count, seed)
    depth, rgb = scene.renderer.render(camera, extrinsics, supersample=supersample)
    return ViewSet(rgb, depth, np.asarray(extrinsics, dtype=np.float64), camera)


def observed_masks(views: ViewSet, episode_views: ViewSet, depth_tolerance: float = 0.05,
                   min_tolerance: float = 0.02) -> np.ndarray:
    """(V, H, W) bool: GT pixels of `views` whose surface point some episode view saw.

    A pixel's GT surface point counts as seen by an episode view when it projects inside that view, in front of it, onto a valid depth that agrees within
    max(min_tolerance, depth_tolerance x depth) metres (the slack of one pixel on a surface seen
    at up to ~80 degrees). GT pixels without a surface (depth 0) are never observed.
    """
    masks = []
    for depth, extrinsic in zip(views.depth, views.viewmats):
        valid = depth > 0
        points = backproject(depth, views.camera, extrinsic)
        seen = np.zeros(len(points), dtype=bool)
        for seen_depth, seen_extrinsic in zip(episode_views.depth, episode_views.viewmats):
            seen |= _seen_by(points, seen_depth, seen_extrinsic, episode_views.camera, depth_tolerance, min_tolerance)
        mask = np.zeros(depth.shape, dtype=bool)
        mask[valid] = seen
        masks.append(mask)
    return np.asarray(masks)


def _seen_by(points: np.ndarray, depth: np.ndarray, extrinsic: np.ndarray, camera: PinholeCamera,
             depth_tolerance: float, min_tolerance: float) -> np.ndarray:
    """(M,) bool: world `points` that this depth view saw (see `observed_masks`)."""
    local = points @ extrinsic[:3, :3].T + extrinsic[:3, 3]
    z = local[:, 2]
    ahead = z > 1e-6
    z_safe = np.where(ahead, z, 1.0)
    u = np.floor(camera.focal * local[:, 0] / z_safe + 0.5 * camera.width).astype(np.int64)
    v = np.floor(camera.focal * local[:, 1] / z_safe + 0.5 * camera.height).astype(np.int64)
    inside = ahead & (u >= 0) & (u < camera.width) & (v >= 0) & (v < camera.height)
    seen_depth = np.zeros(len(points))
    seen_depth[inside] = depth[v[inside], u[inside]]
    return inside & (seen_depth > 0) & (np.abs(seen_depth - z) <= np.maximum(min_tolerance, depth_tolerance * z))
