import math
import os
import time
from pathlib import Path

import numpy as np
import pytest

from colmar.geometry import PinholeCamera, Pose, backproject, camera_center, extrinsic_matrices, extrinsic_matrix
from colmar.metrics import reconstruction
from colmar.metrics import (
    CoverageTracker,
    accuracy_percent,
    chamfer_cm,
    collision_rate,
    coverage_curve_auc,
    observable_mask,
    observable_poses,
    reconstruction_metrics,
)
from colmar.scenes.scene import Scene, SceneParams
from tests.conftest import box_room

PARAMS = SceneParams(gt_max_samples=60_000)  # ~480 samples per m^2 in the 6 x 5 x 3 m room
CAMERA = PinholeCamera()  # 64 x 64, 90 deg


@pytest.fixture(scope="module")
def room():
    return Scene("room", box_room(), PARAMS)


@pytest.fixture(scope="module")
def room_with_block():
    # Block: x in [1.1, 1.9], y in [0.6, 1.4], z in [0, 1].
    return Scene("room-block", box_room(obstacle=True), PARAMS)


def view(scene, camera, pose: Pose):
    extrinsic = extrinsic_matrix(pose)[None]
    depth, _ = scene.renderer.render(camera, extrinsic, with_color=False)
    return depth, extrinsic


def plane(n=200, size=1.0, z=0.0):
    u = (np.arange(n) + 0.5) * size / n
    xx, yy = np.meshgrid(u, u)
    return np.column_stack([xx.ravel(), yy.ravel(), np.full(n * n, z)])


# --- accuracy / Chamfer ---------------------------------------------------------------

def test_identical_clouds_are_perfect():
    points = plane(50)
    metrics = reconstruction_metrics(points, points)
    assert metrics["accuracy"] == 100.0 and metrics["completeness"] == 100.0
    assert metrics["chamfer_cm"] == 0.0 and metrics["rec_to_gt_cm"] == 0.0 and metrics["gt_to_rec_cm"] == 0.0
    assert accuracy_percent(points, points) == 100.0
    assert chamfer_cm(points, points) == 0.0


def test_plane_shifted_10cm_along_its_normal():
    gt = plane(200)
    rec = gt + [0.0, 0.0, 0.10]
    metrics = reconstruction_metrics(rec, gt, tau=0.05)
    assert metrics["accuracy"] == 0.0
    assert metrics["chamfer_cm"] == pytest.approx(10.0, abs=0.1)
    assert metrics["rec_to_gt_cm"] == pytest.approx(10.0, abs=0.1)
    assert metrics["gt_to_rec_cm"] == pytest.approx(10.0, abs=0.1)
    assert accuracy_percent(rec, gt, tau=0.05) == 0.0
    assert accuracy_percent(rec, gt, tau=0.11) == 100.0
    assert chamfer_cm(rec, gt) == pytest.approx(10.0, abs=0.1)


def test_distances_have_named_directions():
    # A reconstruction covering half the plane, exactly on it: accurate but only half complete.
    gt = plane(100)
    rec = gt[gt[:, 0] < 0.5]
    metrics = reconstruction_metrics(rec, gt)
    assert metrics["accuracy"] == 100.0 and metrics["rec_to_gt_cm"] == 0.0
    assert metrics["gt_to_rec_cm"] > 10.0  # GT points up to 50 cm from the nearest reconstructed one
    assert metrics["completeness"] == pytest.approx(50.0 + 5.0, abs=1.0)  # half, plus a 5 cm band


def test_kdtree_distances_match_brute_force():
    rng = np.random.default_rng(0)
    rec, gt = rng.uniform(0, 1, (300, 3)), rng.uniform(0, 1, (500, 3))
    pairwise = np.linalg.norm(rec[:, None] - gt[None], axis=-1)
    rec_to_gt, gt_to_rec = pairwise.min(axis=1), pairwise.min(axis=0)
    metrics = reconstruction_metrics(rec, gt, tau=0.05, workers=-1)
    assert metrics["rec_to_gt_cm"] == pytest.approx(100 * rec_to_gt.mean())
    assert metrics["gt_to_rec_cm"] == pytest.approx(100 * gt_to_rec.mean())
    assert metrics["accuracy"] == pytest.approx(100 * np.mean(rec_to_gt <= 0.05))
    assert accuracy_percent(rec, gt, tau=0.05) == pytest.approx(metrics["accuracy"])
    assert metrics["completeness"] == pytest.approx(100 * np.mean(gt_to_rec <= 0.05))


def test_empty_reconstruction_and_bad_shapes():
    gt = plane(10)
    metrics = reconstruction_metrics(np.zeros((0, 3)), gt)
    assert metrics["accuracy"] == 0.0 and metrics["completeness"] == 0.0
    assert math.isnan(metrics["chamfer_cm"]) and math.isnan(metrics["rec_to_gt_cm"])
    assert accuracy_percent(np.zeros((0, 3)), gt) == 0.0
    assert math.isnan(chamfer_cm(np.zeros((0, 3)), gt))
    with pytest.raises(ValueError, match=r"rec_points must have shape \(N, 3\), got \(5, 2\)"):
        reconstruction_metrics(np.zeros((5, 2)), gt)
    with pytest.raises(ValueError, match="gt_points"):
        accuracy_percent(gt, np.zeros(3))
    with pytest.raises(ValueError, match="gt_points is empty"):
        chamfer_cm(gt, np.zeros((0, 3)))


# --- collision rate, coverage curve -----------------------------------------------------

def test_collision_rate():
    assert collision_rate(3, 12) == 0.25
    assert collision_rate(0, 0) == 0.0
    with pytest.raises(ValueError, match="agent_steps"):
        collision_rate(-1, 4)
    with pytest.raises(ValueError, match="cannot exceed"):
        collision_rate(5, 4)


def test_coverage_curve_auc_is_the_mean_percent():
    assert coverage_curve_auc([0.0, 50.0, 100.0, 100.0]) == 62.5
    assert coverage_curve_auc(np.full(7, 100.0)) == 100.0
    assert coverage_curve_auc([]) == 0.0
    with pytest.raises(ValueError, match=r"coverages must be a 1-D.*\(2, 2\)"):
        coverage_curve_auc([[1.0, 2.0], [3.0, 4.0]])


# --- coverage ---------------------------------------------------------------------------

def test_projection_matches_backprojected_pixel_centres(room):
    depth, extrinsic = view(room, CAMERA, Pose(0.0, 0.0, 1.5, yaw=0.4, pitch=-0.3))
    points = backproject(depth[0], CAMERA, extrinsic[0])  # one point on every valid pixel's centre ray
    tracker = CoverageTracker(points)
    assert tracker.update(depth[0], CAMERA, extrinsic[0]) == len(points)  # single (H, W) + (4, 4) form
    # Moved along their pixel rays to 6 cm off the measured z-depth (same pixel), they are not seen.
    z = depth[0][depth[0] > 0][:, None]
    center = camera_center(extrinsic[0])
    for shift in (0.06, -0.06):
        off = CoverageTracker(center + (points - center) * (z + shift) / z)
        assert off.update(depth, CAMERA, extrinsic) == 0
    near = CoverageTracker(center + (points - center) * (z + 0.04) / z)
    assert near.update(depth, CAMERA, extrinsic) == len(points)


def test_one_camera_sees_the_wall_in_its_frustum_only(room):
    camera = PinholeCamera(hfov_deg=60.0)
    depth, extrinsic = view(room, camera, Pose(1.0, 0.0, 1.5, yaw=0.0))  # 2 m from the +x wall, facing it
    gt = room.gt_points
    tracker = CoverageTracker(gt)
    new = tracker.update(depth, camera, extrinsic)
    half = 2.0 * np.tan(np.deg2rad(30.0))  # frustum half-width on the wall
    on_wall = np.abs(gt[:, 0] - 3.0) < 1e-6
    offset = np.maximum(np.abs(gt[:, 1]), np.abs(gt[:, 2] - 1.5))
    inside = on_wall & (offset < half - 0.02)
    outside = ~on_wall | (offset > half + 0.02)  # other walls, floor, ceiling, behind the camera
    assert inside.sum() > 1000
    assert tracker.seen[inside].all()
    assert not tracker.seen[outside].any()
    assert new == tracker.num_seen
    assert tracker.update(depth, camera, extrinsic) == 0  # same view again adds nothing
    assert 0.0 < tracker.coverage() == tracker.coverage_all() < 10.0


def test_occluded_samples_are_not_seen(room_with_block):
    gt = room_with_block.gt_points
    depth, extrinsic = view(room_with_block, CAMERA, Pose(-1.0, 1.0, 0.5, yaw=0.0))  # block between camera and wall
    tracker = CoverageTracker(gt)
    tracker.update(depth, CAMERA, extrinsic)
    on_wall = np.abs(gt[:, 0] - 3.0) < 1e-6
    shadowed = on_wall & (np.abs(gt[:, 1] - 1.0) < 0.3) & (gt[:, 2] > 0.05) & (gt[:, 2] < 0.9)
    open_wall = on_wall & (np.abs(gt[:, 1] - 1.0) > 1.0) & (np.abs(gt[:, 1] - 1.0) < 1.4) & \
        (gt[:, 2] > 1.5) & (gt[:, 2] < 2.5)
    block_front = (np.abs(gt[:, 0] - 1.1) < 1e-6) & (np.abs(gt[:, 1] - 1.0) < 0.4) & (gt[:, 2] < 1.0)
    assert shadowed.sum() > 50 and open_wall.sum() > 50
    assert not tracker.seen[shadowed].any()
    assert tracker.seen[open_wall].all()
    assert tracker.seen[block_front].mean() > 0.9


def test_coverage_never_decreases(room_with_block):
    poses = observable_poses(room_with_block, 40, seed=3)
    extrinsics = extrinsic_matrices(poses)
    depths, _ = room_with_block.renderer.render(CAMERA, extrinsics, with_color=False)
    tracker = CoverageTracker(room_with_block.gt_points)
    previous_seen, previous = tracker.seen.copy(), tracker.coverage()
    order = np.random.default_rng(7).permutation(len(poses))
    for start in range(0, len(order), 3):
        batch = order[start:start + 3]
        new = tracker.update(depths[batch], CAMERA, extrinsics[batch])
        assert tracker.coverage() >= previous
        assert (tracker.seen | previous_seen).sum() == tracker.seen.sum()  # nothing forgotten
        assert tracker.num_seen - previous_seen.sum() == new
        previous_seen, previous = tracker.seen.copy(), tracker.coverage()
    assert previous > 50.0
    tracker.reset()
    assert tracker.num_seen == 0 and tracker.coverage() == 0.0
    assert tracker.update(depths, CAMERA, extrinsics) == previous_seen.sum()  # order does not matter


def test_frustum_culling_sees_what_projecting_every_sample_sees(room_with_block, monkeypatch):
    poses = observable_poses(room_with_block, 60, seed=5)
    extrinsics = extrinsic_matrices(poses)
    depths, _ = room_with_block.renderer.render(CAMERA, extrinsics, with_color=False)
    depths[7] = 0.0  # a view without any valid pixel
    culled = CoverageTracker(room_with_block.gt_points)
    monkeypatch.setattr(reconstruction, "BUCKET_SIZE", np.inf)  # one bucket: every sample is projected
    everything = CoverageTracker(room_with_block.gt_points)
    assert everything._num_buckets == 1 and culled._num_buckets > 100
    for start in range(0, len(poses), 2):
        batch = slice(start, start + 2)
        assert culled.update(depths[batch], CAMERA, extrinsics[batch]) == \
            everything.update(depths[batch], CAMERA, extrinsics[batch])
        np.testing.assert_array_equal(culled.seen, everything.seen)
    assert culled.coverage() > 50.0


def test_observable_set_is_reached_from_its_own_poses(room_with_block):
    scene = room_with_block
    observable = observable_mask(scene, CAMERA, n_poses=300, seed=0)
    assert observable.dtype == bool and observable.shape == (len(scene.gt_points),)
    assert 0.9 * len(observable) < observable.sum() < len(observable)  # e.g. the floor under the block is hidden
    tracker = CoverageTracker(scene.gt_points, observable=observable)
    extrinsics = extrinsic_matrices(observable_poses(scene, 300, seed=0))
    for start in range(0, 8, 4):
        depths, _ = scene.renderer.render(CAMERA, extrinsics[start:start + 4], with_color=False)
        tracker.update(depths, CAMERA, extrinsics[start:start + 4])
        assert tracker.coverage_all() <= tracker.coverage()
    for start in range(8, len(extrinsics), 50):
        depths, _ = scene.renderer.render(CAMERA, extrinsics[start:start + 50], with_color=False)
        tracker.update(depths, CAMERA, extrinsics[start:start + 50])
    assert tracker.coverage() == 100.0
    np.testing.assert_array_equal(tracker.seen, observable)
    assert tracker.coverage_all() == pytest.approx(100.0 * observable.mean())


def test_observable_poses_are_seeded_and_in_the_flight_volume(room):
    poses = observable_poses(room, 500, seed=4)
    assert poses.shape == (500, 5)
    np.testing.assert_array_equal(poses, observable_poses(room, 500, seed=4))
    assert not np.array_equal(poses, observable_poses(room, 500, seed=5))
    assert room.in_flight_volume(poses[:, :3]).all()
    assert (poses[:, 3] >= -np.pi).all() and (poses[:, 3] < np.pi).all()
    assert np.abs(poses[:, 4]).max() <= np.deg2rad(45.0)
    # Same positions and yaws as Scene.sample_start_poses with no separation.
    np.testing.assert_allclose(poses[:50, :4], room.sample_start_poses(50, np.random.default_rng(4), 0.0)[:, :4])


def test_observable_mask_is_cached_and_deterministic(room):
    cache = Path(os.environ["COLMAR_CACHE_DIR"])
    before = set(cache.glob("observable-*.npz"))
    start = time.perf_counter()
    first = observable_mask(room, CAMERA, n_poses=200, seed=11)
    computed = time.perf_counter() - start
    created = set(cache.glob("observable-*.npz")) - before
    assert len(created) == 1
    start = time.perf_counter()
    second = observable_mask(room, CAMERA, n_poses=200, seed=11)
    assert time.perf_counter() - start < computed
    np.testing.assert_array_equal(first, second)
    created.pop().unlink()  # recomputing from scratch gives the same set
    np.testing.assert_array_equal(first, observable_mask(room, CAMERA, n_poses=200, seed=11))
    # Another seed or camera is another entry.
    observable_mask(room, PinholeCamera(hfov_deg=60.0), n_poses=200, seed=11)
    observable_mask(room, CAMERA, n_poses=200, seed=12)
    assert len(set(cache.glob("observable-*.npz")) - before) == 3


def test_coverage_argument_errors(room):
    gt = room.gt_points
    depth, extrinsic = view(room, CAMERA, Pose(0.0, 0.0, 1.5, yaw=0.0))
    tracker = CoverageTracker(gt)
    with pytest.raises(ValueError, match=r"depths must have shape \(N, 64, 64\).*\(1, 32, 32\)"):
        tracker.update(np.zeros((1, 32, 32), np.float32), CAMERA, extrinsic)
    with pytest.raises(ValueError, match=r"extrinsics must have shape \(1, 4, 4\).*\(2, 4, 4\)"):
        tracker.update(depth, CAMERA, np.tile(extrinsic, (2, 1, 1)))
    with pytest.raises(ValueError, match=r"observable must be a bool mask of shape"):
        CoverageTracker(gt, observable=np.ones(10, dtype=bool))
    with pytest.raises(ValueError, match=r"gt_points must have shape \(N, 3\)"):
        CoverageTracker(gt[:, :2])
    assert tracker.update(np.zeros((0, 64, 64), np.float32), CAMERA, np.zeros((0, 4, 4))) == 0


def test_coverage_buckets_are_the_lexicographic_cube_ids():
    from colmar.metrics.reconstruction import BUCKET_SIZE, _bucket_ids

    points = np.random.default_rng(0).uniform(-3.2, 7.9, size=(5000, 3))
    _, expected = np.unique(np.floor(points / BUCKET_SIZE), axis=0, return_inverse=True)
    np.testing.assert_array_equal(_bucket_ids(points), expected.reshape(-1))
    assert _bucket_ids(np.zeros((0, 3))).shape == (0,)
