"""Occupancy / frontier grid on constructed scenes with exact expectations.

Timing (not a test): `taskset -c 0 env OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
OPENBLAS_NUM_THREADS=1 .venv/bin/python -m tests.test_occupancy` from the repo root.
"""

from __future__ import annotations

import time

import numpy as np
import open3d as o3d
import pytest

from colmar.geometry import PinholeCamera, Pose, camera_center, extrinsic_matrix
from colmar.mapping.occupancy import (
    FREE,
    OCCUPIED,
    TOP_FREE,
    TOP_FRONTIER,
    TOP_OCCUPIED,
    TOP_UNKNOWN,
    UNKNOWN,
    GridSpec,
    OccupancyGrid,
    VisitMap,
    frontier_mask,
    frontier_ratio,
    top_down,
    updated_frontier,
)

CELL = 0.1
# 6 x 5 x 3 m room grid, cell (0, 0, 0) at the world origin.
ROOM = GridSpec(origin=np.zeros(3), shape=(60, 50, 30), cell_size=CELL)
# Narrow camera so the whole frustum up to the wall stays inside ROOM.
CAM = PinholeCamera(width=32, height=24, hfov_deg=60.0, max_range=8.0)
# Camera in the centre of cell (5, 25, 15), looking along +x at the wall plane x = 3.05
# (the middle of cell layer ix = 30), so every pixel's z-depth is exactly 2.5 m.
POSE = Pose(0.55, 2.55, 1.55, yaw=0.0, pitch=0.0)
WALL_X = 3.05
WALL_IX = 30


def wall_depth(wall_x: float = WALL_X, camera: PinholeCamera = CAM) -> np.ndarray:
    return np.full((camera.height, camera.width), wall_x - POSE.x, dtype=np.float32)


def wall_hit_cells(wall_x: float = WALL_X) -> np.ndarray:
    """Analytic flat indices of the cells holding the wall points of every pixel."""
    u = np.arange(CAM.width) + 0.5
    v = np.arange(CAM.height) + 0.5
    depth = wall_x - POSE.x
    # Camera right is -y and down is -z at yaw 0, pitch 0.
    y = POSE.y - depth * (u - CAM.width / 2) / CAM.focal
    z = POSE.z - depth * (v - CAM.height / 2) / CAM.focal
    iy, iz = np.floor(y / CELL).astype(int), np.floor(z / CELL).astype(int)
    ix = int(np.floor(wall_x / CELL))
    flat = {np.ravel_multi_index((ix, a, b), ROOM.shape) for a in iy for b in iz}
    return np.array(sorted(flat), dtype=np.int64)


def cell_corner_pixels(ix, iy, iz):
    """Pixel coordinates (u, v) and forward distance of the 8 corners of each cell (..., 8)."""
    offsets = np.array([[a, b, c] for a in (0, 1) for b in (0, 1) for c in (0, 1)])
    corners = (np.stack([ix, iy, iz], axis=-1)[..., None, :] + offsets) * CELL
    forward = corners[..., 0] - POSE.x
    with np.errstate(divide="ignore", invalid="ignore"):
        u = CAM.width / 2 + CAM.focal * (POSE.y - corners[..., 1]) / forward
        v = CAM.height / 2 + CAM.focal * (POSE.z - corners[..., 2]) / forward
    return u, v, forward


def all_indices(shape):
    return np.meshgrid(*[np.arange(n) for n in shape], indexing="ij")


# ---------------------------------------------------------------- GridSpec


def test_grid_spec_from_bounds_and_indexing():
    spec = GridSpec.from_bounds([0.0, 0.0, 0.0], [6.0, 5.0, 3.0], cell_size=0.1, padding=0.2)
    assert spec.shape == (64, 54, 34)
    np.testing.assert_allclose(spec.origin, [-0.2, -0.2, -0.2])
    points = np.array([[-0.2, -0.2, -0.2], [-0.21, 0.0, 0.0], [0.05, 0.05, 0.05], [6.2, 0.0, 0.0]])
    np.testing.assert_array_equal(spec.world_to_index(points), [[0, 0, 0], [-1, 2, 2], [2, 2, 2], [64, 2, 2]])
    np.testing.assert_array_equal(spec.contains(spec.world_to_index(points)), [True, False, True, False])
    np.testing.assert_array_equal(spec.flat_index(points), [0, -1, (2 * 54 + 2) * 34 + 2, -1])
    centers = spec.cell_centers()
    assert centers.shape == (64, 54, 34, 3)
    np.testing.assert_allclose(centers[2, 3, 4], [0.05, 0.15, 0.25])
    np.testing.assert_array_equal(spec.world_to_index(centers.reshape(-1, 3)), np.argwhere(np.ones(spec.shape)))
    flat = spec.flat_index(points[[0, 2]])
    np.testing.assert_allclose(spec.flat_centers(flat), [centers[0, 0, 0], centers[2, 2, 2]])


def test_bad_shapes_raise_with_argument_and_shape():
    grid = OccupancyGrid(ROOM)
    extrinsic = extrinsic_matrix(POSE)
    with pytest.raises(ValueError, match=r"depth must have shape \(24, 32\), got \(32, 24\)"):
        grid.integrate(np.zeros((32, 24), np.float32), CAM, extrinsic)
    with pytest.raises(ValueError, match="depth must be a float array.*int64"):
        grid.integrate(np.zeros((24, 32), np.int64), CAM, extrinsic)
    with pytest.raises(ValueError, match=r"extrinsic must have shape \(4, 4\), got \(3, 4\)"):
        grid.integrate(wall_depth(), CAM, extrinsic[:3])
    with pytest.raises(ValueError, match=r"extrinsics must have shape \(2, 4, 4\), got \(1, 4, 4\)"):
        grid.integrate_many(np.stack([wall_depth()] * 2), CAM, extrinsic[None])
    with pytest.raises(ValueError, match=r"mask must be bool of shape \(24, 32\)"):
        grid.cells_hit(wall_depth(), CAM, extrinsic, mask=np.ones((24, 32), np.uint8))
    with pytest.raises(ValueError, match=r"points must have shape \(M, 3\), got \(4,\)"):
        ROOM.flat_index(np.zeros(4))
    with pytest.raises(ValueError, match=r"flight_mask must be a 3-D array of shape \(60, 50, 30\), got \(60, 50\)"):
        frontier_mask(grid.state, np.ones((60, 50), bool))
    with pytest.raises(ValueError, match="state must have dtype uint8, got int64"):
        frontier_mask(grid.state.astype(np.int64), np.ones(ROOM.shape, bool))
    with pytest.raises(ValueError, match=r"positions must have shape \(M, 3\), got \(2, 2\)"):
        VisitMap((0.0, 0.0), (4, 4)).visit(np.zeros((2, 2)))


# ---------------------------------------------------------------- integrate


def test_wall_carves_free_space_marks_wall_and_leaves_the_rest_unknown():
    grid = OccupancyGrid(ROOM)
    new = grid.integrate(wall_depth(), CAM, extrinsic_matrix(POSE))
    expected_hits = wall_hit_cells()
    np.testing.assert_array_equal(new, expected_hits)
    occupied = np.flatnonzero(grid.state == OCCUPIED)
    np.testing.assert_array_equal(occupied, expected_hits)
    assert np.all(grid.state[WALL_IX + 1 :] == UNKNOWN), "cells behind the wall must stay unknown"
    assert grid.state[5, 25, 15] == FREE, "the camera's own cell is free"

    ix, iy, iz = all_indices(ROOM.shape)
    u, v, forward = cell_corner_pixels(ix, iy, iz)
    # Inside: the cell's near face lies within the cone of pixel-centre rays, so some
    # ray enters it, and every ray is carved past x = 3.0 (the wall layer's near face).
    near = [0, 1, 2, 3]  # corners with the smaller x
    inside = (
        (ix > 5)
        & (ix < WALL_IX)
        & np.all((u[..., near] >= 0.5) & (u[..., near] <= CAM.width - 0.5), axis=-1)
        & np.all((v[..., near] >= 0.5) & (v[..., near] <= CAM.height - 0.5), axis=-1)
    )
    # Outside: the whole cell lies beyond one bounding plane of that cone.
    outside = (
        np.all(forward <= 0, axis=-1)
        | np.all(u < 0.5, axis=-1)
        | np.all(u > CAM.width - 0.5, axis=-1)
        | np.all(v < 0.5, axis=-1)
        | np.all(v > CAM.height - 0.5, axis=-1)
    )
    assert inside.sum() > 3000 and outside.sum() > 40000
    assert np.all(grid.state[inside] == FREE)
    assert np.all(grid.state[outside] == UNKNOWN)

    np.testing.assert_array_equal(grid.integrate(wall_depth(), CAM, extrinsic_matrix(POSE)), [])


def test_carving_is_exact_along_an_oblique_ray():
    """One valid pixel frees exactly the cells its segment passes through, up to half a cell short."""
    pose = Pose(1.23, 2.07, 1.31, yaw=0.4, pitch=0.3)
    extrinsic = extrinsic_matrix(pose)
    depth = np.zeros((CAM.height, CAM.width), np.float32)
    depth[5, 27] = 2.7
    grid = OccupancyGrid(ROOM)
    grid.integrate(depth, CAM, extrinsic)
    center = camera_center(extrinsic)
    ray = CAM.pixel_rays()[5, 27]
    hit = center + (ray * 2.7) @ extrinsic[:3, :3]
    length = np.linalg.norm(hit - center)
    # Dense reference: 1e-5 m steps along the segment, stopped half a cell short.
    s = np.arange(0.0, length - 0.5 * CELL, 1e-5)
    samples = center + s[:, None] * (hit - center) / length
    expected = np.unique(ROOM.flat_index(samples))
    hit_cell = ROOM.flat_index(hit[None])
    np.testing.assert_array_equal(np.flatnonzero(grid.state == FREE), np.setdiff1d(expected, hit_cell))
    np.testing.assert_array_equal(np.flatnonzero(grid.state == OCCUPIED), hit_cell)


def test_carving_stops_half_a_cell_before_the_surface():
    """A ray ending just past a cell edge must not free the cell it clips on the way in."""
    yaw, pitch = 0.6, 0.2
    ray = CAM.pixel_rays()[12, 16] @ extrinsic_matrix(Pose(0.0, 0.0, 0.0, yaw, pitch))[:3, :3]
    hit = np.array([3.01, 2.01, 1.55])  # 1 cm past the x = 3.0 and y = 2.0 cell faces
    center = hit - 2.0 * ray
    extrinsic = extrinsic_matrix(Pose(*center, yaw, pitch))
    depth = np.zeros((CAM.height, CAM.width), np.float32)
    depth[12, 16] = 2.0
    grid = OccupancyGrid(ROOM)
    np.testing.assert_array_equal(grid.integrate(depth, CAM, extrinsic), ROOM.flat_index(hit[None]))
    # Both faces are crossed in the last 0.05 m, through (29, 20) or (30, 19) at z 15.
    assert grid.state[29, 19, 15] == FREE
    assert grid.state[30, 20, 15] == OCCUPIED
    assert grid.state[29, 20, 15] == UNKNOWN and grid.state[30, 19, 15] == UNKNOWN


def test_occupied_is_never_freed_by_a_later_ray():
    grid = OccupancyGrid(ROOM)
    first_wall = grid.integrate(wall_depth(), CAM, extrinsic_matrix(POSE))
    # The wall "moves" back to x = 3.85: every ray now passes through the old wall cells.
    new = grid.integrate(wall_depth(3.85), CAM, extrinsic_matrix(POSE))
    np.testing.assert_array_equal(new, wall_hit_cells(3.85))
    assert np.all(grid.state.reshape(-1)[first_wall] == OCCUPIED)
    np.testing.assert_array_equal(np.flatnonzero(grid.state == OCCUPIED), np.union1d(first_wall, new))
    assert np.count_nonzero(grid.state[WALL_IX + 1 : 38] == FREE) > 0


def test_invalid_depth_carves_nothing():
    grid = OccupancyGrid(ROOM)
    bad = np.zeros((CAM.height, CAM.width), np.float32)
    bad[0, :3] = [np.nan, np.inf, CAM.max_range + 1.0]
    np.testing.assert_array_equal(grid.integrate(bad, CAM, extrinsic_matrix(POSE)), [])
    assert np.all(grid.state == UNKNOWN)
    extrinsics = np.stack([extrinsic_matrix(POSE)] * 2)
    np.testing.assert_array_equal(grid.integrate_many(np.stack([bad, bad]), CAM, extrinsics), [])
    no_frames = np.zeros((0, CAM.height, CAM.width), np.float32)
    np.testing.assert_array_equal(grid.integrate_many(no_frames, CAM, extrinsics[:0]), [])
    assert np.all(grid.state == UNKNOWN)


def test_rays_leaving_the_grid_are_clipped():
    """A camera outside the grid looking through it, at a wall beyond it, carves only the crossed cells."""
    spec = GridSpec(origin=[1.0, 1.5, 1.0], shape=(10, 20, 10), cell_size=CELL)
    grid = OccupancyGrid(spec)
    new = grid.integrate(wall_depth(), CAM, extrinsic_matrix(POSE))  # wall x = 3.05 is past x = 2.0
    assert len(new) == 0 and np.all(grid.state != OCCUPIED)
    # The central rows of the grid (y, z well inside the frustum) are free through the whole x extent.
    assert np.all(grid.state[:, 8:12, 4:6] == FREE)
    reference = OccupancyGrid(ROOM)
    reference.integrate(wall_depth(), CAM, extrinsic_matrix(POSE))
    # Same free cells as the big grid's state over that window.
    np.testing.assert_array_equal(grid.state == FREE, reference.state[10:20, 15:35, 10:20] == FREE)


def test_cells_hit_honours_mask():
    grid = OccupancyGrid(ROOM)
    extrinsic = extrinsic_matrix(POSE)
    np.testing.assert_array_equal(grid.cells_hit(wall_depth(), CAM, extrinsic), wall_hit_cells())
    mask = np.zeros((CAM.height, CAM.width), bool)
    mask[12, 16] = True  # camera-frame ray (0.5 / f, 0.5 / f, 1); right is -y, down is -z
    y = POSE.y - 2.5 * 0.5 / CAM.focal
    z = POSE.z - 2.5 * 0.5 / CAM.focal
    expected = ROOM.flat_index(np.array([[WALL_X, y, z]]))
    np.testing.assert_array_equal(grid.cells_hit(wall_depth(), CAM, extrinsic, mask=mask), expected)
    assert np.all(grid.state == UNKNOWN), "cells_hit must not change the map"


def render_box_room(
    camera: PinholeCamera, extrinsics: np.ndarray, lo=(0.05, 0.05, 0.05), hi=(5.95, 4.95, 2.95)
) -> np.ndarray:
    """(N, H, W) float32 z-depth of a box room, rendered with Open3D (misses -> 0)."""
    box = o3d.geometry.TriangleMesh.create_box(*(np.subtract(hi, lo)))
    box.translate(lo)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(box))
    depths = []
    for extrinsic in extrinsics:
        rays = o3d.t.geometry.RaycastingScene.create_rays_pinhole(
            o3d.core.Tensor(camera.intrinsic), o3d.core.Tensor(extrinsic), camera.width, camera.height
        )
        t_hit = scene.cast_rays(rays)["t_hit"].numpy()
        depths.append(np.where(np.isfinite(t_hit), t_hit, 0.0).astype(np.float32))
    return np.stack(depths)


def random_extrinsics(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo, hi = [0.5, 0.5, 0.5, -np.pi, -0.7], [5.5, 4.5, 2.5, np.pi, 0.7]
    return np.stack([extrinsic_matrix(Pose.from_array(rng.uniform(lo, hi))) for _ in range(n)])


def test_open3d_box_room_batch_equals_sequential():
    camera = PinholeCamera()
    extrinsics = random_extrinsics(4)
    depths = render_box_room(camera, extrinsics)
    sequential = OccupancyGrid(ROOM)
    new_each = [sequential.integrate(d, camera, e) for d, e in zip(depths, extrinsics)]
    batch = OccupancyGrid(ROOM)
    new_all = batch.integrate_many(depths, camera, extrinsics)
    np.testing.assert_array_equal(batch.state, sequential.state)
    np.testing.assert_array_equal(new_all, np.unique(np.concatenate(new_each)))
    hits = np.unique(np.concatenate([batch.cells_hit(d, camera, e) for d, e in zip(depths, extrinsics)]))
    np.testing.assert_array_equal(np.flatnonzero(batch.state == OCCUPIED), hits)
    # Room surfaces sit mid-cell in the outer layers, so only those layers can be occupied.
    ix, iy, iz = np.nonzero(batch.state == OCCUPIED)
    shell = (ix == 0) | (ix == 59) | (iy == 0) | (iy == 49) | (iz == 0) | (iz == 29)
    assert shell.all() and len(ix) > 500
    assert np.count_nonzero(batch.state[1:-1, 1:-1, 1:-1] == FREE) > 20000


def test_the_compiled_carve_frees_the_cells_the_numpy_reference_frees(monkeypatch):
    """The numba carve is the reference's arithmetic one ray at a time: the same map, cell for cell."""
    camera = PinholeCamera(width=96, height=72)
    extrinsics = random_extrinsics(12, seed=4)
    depths = render_box_room(camera, extrinsics)
    compiled = OccupancyGrid(ROOM)
    compiled.integrate_many(depths, camera, extrinsics)
    monkeypatch.setattr(OccupancyGrid, "_carve", OccupancyGrid._carve_reference)
    reference = OccupancyGrid(ROOM)
    reference.integrate_many(depths, camera, extrinsics)
    np.testing.assert_array_equal(compiled.state, reference.state)
    assert np.count_nonzero(reference.state == FREE) > 20000


def test_the_compiled_carve_matches_the_reference_on_rays_the_room_never_casts():
    """Cameras outside the grid and on cell faces, rays along an axis, points at the camera: still equal."""
    rng = np.random.default_rng(3)
    grid = OccupancyGrid(ROOM)
    lo, hi = ROOM.origin - 1.0, ROOM.origin + np.asarray(ROOM.shape) * ROOM.cell_size + 1.0
    for trial in range(30):
        center = rng.uniform(lo, hi)
        if trial % 2:
            center = np.round(center, 1)  # on cell faces
        points = rng.uniform(lo, hi, (600, 3))
        points[:100, 1:] = center[1:]  # along x
        points[100:200, 0] = center[0]  # in a plane of constant x
        points[200:220] = center  # no ray
        points[300:400] = np.round(points[300:400], 1)
        compiled, reference = np.zeros(ROOM.num_cells, np.uint8), np.zeros(ROOM.num_cells, np.uint8)
        grid._carve(center, points, compiled)
        with np.errstate(invalid="ignore"):  # the reference's NaN direction of a point at the camera
            grid._carve_reference(center, points, reference)
        np.testing.assert_array_equal(compiled, reference)
    assert np.count_nonzero(reference) > 1000


def test_integrate_many_returns_each_frames_hit_cells():
    """What marginal credit's team bonus reads: the cells each frame hit, as `cells_hit` finds them."""
    camera = PinholeCamera()
    extrinsics = random_extrinsics(3, seed=1)
    depths = render_box_room(camera, extrinsics)
    new, hits_per_frame = OccupancyGrid(ROOM).integrate_many(depths, camera, extrinsics, return_hits=True)
    reference = OccupancyGrid(ROOM)
    assert len(hits_per_frame) == 3
    for hits, depth, extrinsic in zip(hits_per_frame, depths, extrinsics):
        np.testing.assert_array_equal(np.unique(hits), reference.cells_hit(depth, camera, extrinsic))
    np.testing.assert_array_equal(new, np.unique(np.concatenate(hits_per_frame)))
    assert len(new) > 100


# ---------------------------------------------------------------- frontier


def slab_state(shape=(10, 8, 6), axis: int = 0, free_until: int = 5) -> np.ndarray:
    state = np.zeros(shape, np.uint8)
    index = [slice(None)] * 3
    index[axis] = slice(0, free_until)
    state[tuple(index)] = FREE
    return state


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_free_slab_next_to_unknown_has_frontier_on_the_boundary_only(axis):
    # Free on the low side of `axis`, unknown above: np.roll would also flag index 0
    # (its wrapped neighbour, the last layer, is unknown).
    shape = (10, 8, 6)
    state = slab_state(shape, axis)
    frontier = frontier_mask(state, np.ones(shape, bool))
    expected = np.zeros(shape, bool)
    index = [slice(None)] * 3
    index[axis] = 4
    expected[tuple(index)] = True
    np.testing.assert_array_equal(frontier, expected)


def test_small_clusters_are_ignored_with_26_connectivity():
    flight = np.ones((9, 9, 9), bool)
    state = np.zeros((9, 9, 9), np.uint8)
    state[1, 1, 1:4] = FREE  # 3 cells
    assert not frontier_mask(state, flight).any()
    state[2, 2, 4:6] = FREE  # 2 more, touching (1, 1, 3) only at a corner: one 5-cluster
    np.testing.assert_array_equal(np.argwhere(frontier_mask(state, flight)), np.argwhere(state == FREE))
    assert not frontier_mask(state, flight, min_cluster=6).any()
    line = np.zeros((9, 9, 9), np.uint8)
    line[6, 6, 1:5] = FREE  # 4 cells in a line: under 5
    assert not frontier_mask(line, flight).any()


def test_cells_outside_the_flight_volume_are_never_frontier():
    shape = (10, 8, 6)
    state = slab_state(shape)
    flight = np.ones(shape, bool)
    flight[:, :2] = False
    frontier = frontier_mask(state, flight)
    assert not frontier[:, :2].any()
    assert frontier[4, 2:].all() and frontier.sum() == 6 * 6
    # Unknown cells outside the flight volume do not make frontier either.
    flight = np.zeros(shape, bool)
    flight[:5] = True
    assert not frontier_mask(state, flight).any()
    # The boundary layer itself outside the flight volume: it has unknown in-flight
    # neighbours but is not frontier, and the layer behind it has no unknown neighbour.
    flight = np.ones(shape, bool)
    flight[4] = False
    assert not frontier_mask(state, flight).any()


@pytest.mark.parametrize("min_cluster", [1, 5, 8])
def test_updated_frontier_equals_the_full_recompute_after_random_edits(min_cluster):
    # Sparse unknown cells among free and occupied ones: many clusters of 1-7 cells, which
    # edits merge and split, so small-cluster removal is exercised on both sides of min_cluster.
    rng = np.random.default_rng(min_cluster)
    shape = (24, 20, 12)
    flight = rng.random(shape) > 0.05
    state = rng.choice([UNKNOWN, FREE, OCCUPIED], size=shape, p=[0.04, 0.66, 0.3]).astype(np.uint8)
    frontier = frontier_mask(state, flight, min_cluster)
    for _ in range(80):
        before = state.copy()
        corner = rng.integers(0, shape)
        box = tuple(slice(c, c + s) for c, s in zip(corner, rng.integers(1, 4, 3)))  # clipped at the far faces
        edit = rng.random(state[box].shape) < 0.5
        state[box][edit] = rng.choice([UNKNOWN, FREE, OCCUPIED], size=int(edit.sum()))
        previous = frontier.copy()
        frontier = updated_frontier(frontier, state, flight, np.flatnonzero(before != state), min_cluster)
        np.testing.assert_array_equal(frontier, frontier_mask(state, flight, min_cluster))
    np.testing.assert_array_equal(updated_frontier(frontier, state, flight, np.zeros(0, np.int64), min_cluster),
                                  frontier)
    assert previous is not frontier  # a new mask each time: a caller may hold the old one


def test_updated_frontier_drops_a_cluster_cut_below_min_cluster_at_its_far_end():
    flight = np.ones((12, 9, 9), bool)
    state = np.zeros((12, 9, 9), np.uint8)
    state[2:7, 4, 4] = FREE  # a line of 5 cells, all next to unknown: one cluster of 5
    frontier = frontier_mask(state, flight)
    assert frontier.sum() == 5
    before = state.copy()
    state[2, 4, 4] = OCCUPIED  # 4 left: the cell 4 away from the edit drops too
    frontier = updated_frontier(frontier, state, flight, np.flatnonzero(before != state))
    assert not frontier.any()


def test_frontier_ratio():
    shape = (10, 8, 6)
    state = slab_state(shape)
    flight = np.ones(shape, bool)
    frontier = frontier_mask(state, flight)
    assert frontier_ratio(state, frontier, flight) == pytest.approx(48 / 240)
    assert frontier_ratio(np.zeros(shape, np.uint8), np.zeros(shape, bool), flight) == 0.0


# ---------------------------------------------------------------- top-down


def test_top_down_priorities():
    state = np.zeros((5, 1, 4), np.uint8)
    frontier = np.zeros((5, 1, 4), bool)
    # column 0: unknown only
    state[1, 0, :2] = FREE  # column 1: free + unknown
    state[2, 0, :] = FREE
    frontier[2, 0, 1] = True  # column 2: free + frontier
    state[3, 0, :] = FREE
    frontier[3, 0, 0] = True
    state[3, 0, 2] = OCCUPIED  # column 3: occupied beats frontier and free
    state[4, 0, 3] = OCCUPIED  # column 4: occupied only above the slab
    state[4, 0, 0] = FREE
    top = top_down(state, frontier, 0, 3)
    assert top.dtype == np.uint8 and top.shape == (5, 1)
    np.testing.assert_array_equal(top[:, 0], [TOP_UNKNOWN, TOP_FREE, TOP_FRONTIER, TOP_OCCUPIED, TOP_FREE])
    np.testing.assert_array_equal(top_down(state, frontier, 3, 4)[:, 0], [0, 0, 1, 1, 3])
    with pytest.raises(ValueError, match="z_lo"):
        top_down(state, frontier, 2, 2)


def test_top_down_is_each_columns_highest_priority_on_random_grids():
    rng = np.random.default_rng(4)
    state = rng.choice([UNKNOWN, FREE, OCCUPIED], size=(7, 6, 9)).astype(np.uint8)
    frontier = rng.random(state.shape) < 0.3  # on any state: the priorities still decide
    priority = np.where(state == OCCUPIED, TOP_OCCUPIED,
                        np.where(frontier, TOP_FRONTIER, np.where(state == FREE, TOP_FREE, TOP_UNKNOWN)))
    for z_lo, z_hi in ((0, 9), (2, 5), (8, 9)):
        np.testing.assert_array_equal(top_down(state, frontier, z_lo, z_hi), priority[:, :, z_lo:z_hi].max(axis=2))


# ---------------------------------------------------------------- visit map


def test_visit_map_first_and_second_visit():
    visits = VisitMap((0.0, 0.0), (12, 10), cell_size=0.5)
    fresh = visits.visit([[0.2, 0.2, 1.0], [0.4, 0.1, 1.5], [1.2, 0.2, 1.0], [-0.1, 0.0, 1.0]])
    # Two positions in one fresh cell are both True; off-map positions are False.
    np.testing.assert_array_equal(fresh, [True, True, True, False])
    fresh = visits.visit([[0.3, 0.3, 2.0], [1.1, 0.4, 1.0], [2.6, 4.9, 1.0]])
    np.testing.assert_array_equal(fresh, [False, False, True])
    np.testing.assert_array_equal(np.argwhere(visits.visited), [[0, 0], [2, 0], [5, 9]])
    visits.reset()
    assert not visits.visited.any()
    np.testing.assert_array_equal(visits.visit([[0.2, 0.2, 1.0]]), [True])


def test_visit_map_resampled_to_the_occupancy_grid():
    visits = VisitMap.for_grid(ROOM)
    assert visits.visited.shape == (12, 10)
    visits.visit([[0.7, 1.2, 1.0]])  # visit cell (1, 2): x in [0.5, 1.0), y in [1.0, 1.5)
    top = visits.resample_to(ROOM.shape[:2], ROOM.cell_size, ROOM.origin[:2])
    assert top.dtype == np.uint8 and top.shape == (60, 50)
    expected = np.zeros((60, 50), np.uint8)
    expected[5:10, 10:15] = 1
    np.testing.assert_array_equal(top, expected)
    # A target grid sticking out of the visit map reads 0 there.
    shifted = visits.resample_to((4, 4), 0.5, (-1.0, 0.0))
    np.testing.assert_array_equal(np.argwhere(shifted), [[3, 2]])


# ---------------------------------------------------------------- timing (manual)


def _time_integrate(frames: int = 50, repeats: int = 10) -> None:
    camera = PinholeCamera()  # 64 x 64, hfov 90, range 8 m
    extrinsics = random_extrinsics(frames, seed=1)
    depths = render_box_room(camera, extrinsics, lo=(0.0, 0.0, 0.0), hi=(6.0, 5.0, 3.0))
    grid = OccupancyGrid(GridSpec.from_bounds([0.0, 0.0, 0.0], [6.0, 5.0, 3.0], 0.1))
    per_frame = []
    for _ in range(repeats):
        grid.reset()
        start = time.perf_counter()
        for depth, extrinsic in zip(depths, extrinsics):
            grid.integrate(depth, camera, extrinsic)
        per_frame.append((time.perf_counter() - start) / frames * 1e3)
    batch = []
    for _ in range(repeats * 5):
        grid.reset()
        start = time.perf_counter()
        grid.integrate_many(depths[:4], camera, extrinsics[:4])
        batch.append((time.perf_counter() - start) * 1e3)
    print(f"grid {grid.spec.shape}, {frames} frames 64x64 hfov 90 in a 6x5x3 m room")
    print(f"integrate: {min(per_frame):.2f} ms/frame best, {np.median(per_frame):.2f} median")
    print(f"integrate_many(4 frames): {min(batch):.2f} ms best, {np.median(batch):.2f} median")


if __name__ == "__main__":
    _time_integrate()
