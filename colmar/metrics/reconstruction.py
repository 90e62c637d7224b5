"""Geometric metrics of DESIGN.md: coverage, accuracy, Chamfer, collision rate, coverage AUC.

Conventions: percentages are 0-100, distances are in the unit their name says,
and every distance names its direction (``rec_to_gt``: from each reconstructed
point to its nearest GT sample; ``gt_to_rec``: the other way).

Coverage. A GT surface sample becomes *seen*, permanently, once it projects to a
valid pixel of some agent's z-depth image with |z_cam - D(u, v)| <= tau:

    p_cam = R p + t,  z = p_cam.z > 0,  u = fx x / z + cx,  v = fy y / z + cy,
    pixel (floor(u), floor(v)) inside the image,

which is the pixel whose ray is K^-1 [u + 0.5, v + 0.5, 1] (PinholeCamera.pixel_rays).
"""

from __future__ import annotations

import copy
import hashlib
from typing import Sequence

import numpy as np
from scipy.spatial import cKDTree

from colmar.geometry import MAX_PITCH_RAD, PinholeCamera, extrinsic_matrices

DEFAULT_TAU = 0.05  # metres, tau_cov and the accuracy threshold
# Side (m) of the cubes CoverageTracker culls against each view's frustum: at 0.5 m a room
# has a few hundred, cheap to test, each small enough to cull tightly.
BUCKET_SIZE = 0.5
CULL_SLACK = 1e-3  # metres added to every culling bound, far above float32 rounding of the samples
_RENDER_BATCH = 32  # poses rendered together in observable_mask


def _points(name: str, points) -> np.ndarray:
    array = np.asarray(points, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {array.shape}")
    return array


class CoverageTracker:
    """Which GT samples some depth image has seen so far; coverage only ever grows.

    Each update tests only the samples not yet seen: the tracker keeps a float32
    working copy of the unseen samples and compacts it once a tenth of it is stale.
    The working copy is sorted into BUCKET_SIZE cubes, and a view projects only the
    samples of the cubes whose bounding sphere can meet its frustum up to its farthest
    depth (+ tau): on living-room at 64x64 an update costs 0.3 ms per view instead of 4.
    """

    def __init__(self, gt_points, tau: float = DEFAULT_TAU, observable=None):
        self.gt_points = _points("gt_points", gt_points)
        if not tau > 0:
            raise ValueError(f"tau must be positive, got {tau}")
        self.tau = float(tau)
        count = len(self.gt_points)
        if observable is None:
            self.observable = None
        else:
            observable = np.asarray(observable)
            if observable.dtype != bool or observable.shape != (count,):
                raise ValueError(
                    f"observable must be a bool mask of shape ({count},), got {observable.dtype} {observable.shape}")
            self.observable = observable.copy()
        bucket = _bucket_ids(self.gt_points)
        self._order = np.argsort(bucket, kind="stable")  # gt indices, bucket by bucket
        self._all_buckets = bucket[self._order]
        self._num_buckets = int(self._all_buckets[-1]) + 1 if count else 0
        sorted_points = self.gt_points[self._order]
        firsts = np.searchsorted(self._all_buckets, np.arange(self._num_buckets))
        lo = np.minimum.reduceat(sorted_points, firsts) if count else np.zeros((0, 3))
        hi = np.maximum.reduceat(sorted_points, firsts) if count else np.zeros((0, 3))
        self._bucket_centres = 0.5 * (lo + hi)
        self._bucket_radii = 0.5 * np.linalg.norm(hi - lo, axis=1)
        self._all_points_h = np.ones((4, count), dtype=np.float32)  # homogeneous (4, M), bucket by bucket
        self._all_points_h[:3] = sorted_points.T
        self.reset()

    def episode_copy(self) -> "CoverageTracker":
        """A tracker of its own seen-state that shares this one's GT samples, buckets and observable set
        (which nothing writes to), reset."""
        twin = copy.copy(self)
        twin.reset()
        return twin

    def reset(self) -> None:
        """Forget everything seen (start of an episode)."""
        self.seen = np.zeros(len(self.gt_points), dtype=bool)
        self._set_working_set(self._all_points_h, self._order, self._all_buckets)

    def _set_working_set(self, points_h: np.ndarray, index: np.ndarray, buckets: np.ndarray) -> None:
        self._work_points = points_h  # (4, K) homogeneous candidates, float32, bucket by bucket
        self._work_index = index  # their indices into gt_points
        self._work_buckets = buckets  # their (non-decreasing) buckets
        self._bucket_offsets = np.searchsorted(buckets, np.arange(self._num_buckets + 1))
        self._work_seen = np.zeros(index.size, dtype=bool)  # candidates seen since the last compaction
        self._stale = 0

    @property
    def num_seen(self) -> int:
        return int(np.count_nonzero(self.seen))

    def coverage(self) -> float:
        """% of the observable samples seen (of all samples when observable is None); 0.0 if none is observable."""
        if self.observable is None:
            return self.coverage_all()
        total = int(np.count_nonzero(self.observable))
        return 100.0 * np.count_nonzero(self.seen & self.observable) / total if total else 0.0

    def coverage_all(self) -> float:
        """% of all GT samples seen."""
        return 100.0 * self.num_seen / len(self.seen) if len(self.seen) else 0.0

    def update(self, depths, camera: PinholeCamera, extrinsics) -> int:
        """Mark what z-depth images (N, H, W) from world->camera `extrinsics` (N, 4, 4) see; returns how many are new.

        A single (H, W) image with a (4, 4) extrinsic is accepted too. Depth 0 marks an invalid pixel.
        """
        depths, extrinsics = _check_views(depths, camera, extrinsics)
        if len(depths) == 0 or self._work_index.size == 0:
            return 0
        hit = np.zeros(self._work_index.size, dtype=bool)
        for depth, extrinsic in zip(depths, extrinsics):
            self._mark_visible(hit, depth, camera, extrinsic)
        hit &= ~self._work_seen
        new = np.flatnonzero(hit)
        if new.size == 0:
            return 0
        self._work_seen[new] = True
        self.seen[self._work_index[new]] = True
        self._stale += new.size
        if self._stale * 10 >= self._work_index.size:  # compact once a tenth of the candidates is seen
            keep = np.flatnonzero(~self._work_seen)  # take() keeps the bucket order
            self._set_working_set(self._work_points.take(keep, axis=1),  # ~10x faster than [:, bool_mask]
                                  self._work_index.take(keep), self._work_buckets.take(keep))
        return int(new.size)

    def _candidates(self, matrix: np.ndarray, far: float) -> np.ndarray:
        """Working-set positions in the buckets whose bounding sphere may hold a sample with
        |x'| < z, |y'| < z and z <= far under the (3, 4) projection `matrix` (see _mark_visible)."""
        x, y, z = matrix[:, :3] @ self._bucket_centres.T + matrix[:, 3:]
        # A sphere of radius r moves each projected coordinate by at most r times its row norm.
        reach_x, reach_y, reach_z = np.linalg.norm(matrix[:, :3], axis=1)[:, None] * self._bucket_radii + CULL_SLACK
        keep = (np.abs(x) < z + reach_x + reach_z) & (np.abs(y) < z + reach_y + reach_z)
        keep &= (z > -reach_z) & (z < far + reach_z)
        starts = self._bucket_offsets[:-1][keep]
        counts = self._bucket_offsets[1:][keep] - starts
        # Concatenated aranges of the kept buckets' [start, start + count) ranges.
        return np.arange(int(counts.sum())) + np.repeat(starts - (np.cumsum(counts) - counts), counts)

    def _mark_visible(self, hit: np.ndarray, depth: np.ndarray, camera: PinholeCamera, extrinsic: np.ndarray):
        """Set hit[k] for every working-set sample that this view sees."""
        height, width = depth.shape
        far = float(np.max(depth, where=np.isfinite(depth), initial=0.0))
        if far <= 0.0:
            return  # no valid pixel
        half_w, half_h = 0.5 * width, 0.5 * height
        k = camera.intrinsic
        # Project to (x', y', z) with x' = (u - W/2) z / (W/2), y' = (v - H/2) z / (H/2): the image is |x'|, |y'| < z.
        normalise = np.array([[k[0, 0] / half_w, 0.0, (k[0, 2] - half_w) / half_w],
                              [0.0, k[1, 1] / half_h, (k[1, 2] - half_h) / half_h],
                              [0.0, 0.0, 1.0]])
        matrix = normalise @ extrinsic[:3, :]  # (3, 4)
        candidates = self._candidates(matrix, far + self.tau)
        x, y, z = matrix.astype(np.float32) @ self._work_points.take(candidates, axis=1)
        inside = np.abs(x) < z  # z > 0 follows from the strict test
        inside &= np.abs(y) < z
        position = np.flatnonzero(inside)
        if position.size == 0:
            return
        zs = z.take(position)
        inverse = np.reciprocal(zs)
        # (x'/z + 1) W/2 lies in (0, W): truncation is floor; min() guards rounding onto W.
        u = ((x.take(position) * inverse + 1.0) * half_w).astype(np.intp)
        v = ((y.take(position) * inverse + 1.0) * half_h).astype(np.intp)
        np.minimum(u, width - 1, out=u)
        np.minimum(v, height - 1, out=v)
        v *= width
        v += u
        measured = depth.reshape(-1).take(v)
        seen = np.abs(zs - measured) <= self.tau
        seen &= measured > 0
        hit[candidates.take(position[seen])] = True


def _bucket_ids(points: np.ndarray) -> np.ndarray:
    """(M,) dense id of each point's BUCKET_SIZE cube, the cubes numbered in lexicographic (x, y, z) order.

    The same ids as np.unique(floor(points / BUCKET_SIZE), axis=0, return_inverse=True), ~8x faster:
    the integer cube coordinates are raveled into one int64 key (C order keeps the lexicographic
    order), so the unique runs on a 1-D array instead of rows.
    """
    if len(points) == 0:
        return np.zeros(0, dtype=np.intp)
    cubes = np.floor(points / BUCKET_SIZE).astype(np.int64)
    cubes -= cubes.min(axis=0)
    keys = np.ravel_multi_index(tuple(cubes.T), tuple(cubes.max(axis=0) + 1))
    return np.unique(keys, return_inverse=True)[1].reshape(-1)


def _check_views(depths, camera: PinholeCamera, extrinsics) -> tuple[np.ndarray, np.ndarray]:
    depths = np.asarray(depths)
    extrinsics = np.asarray(extrinsics, dtype=np.float64)
    if depths.ndim == 2:
        depths = depths[None]
    if extrinsics.shape == (4, 4):
        extrinsics = extrinsics[None]
    if depths.ndim != 3 or depths.shape[1:] != (camera.height, camera.width):
        raise ValueError(f"depths must have shape (N, {camera.height}, {camera.width}) for this camera, "
                         f"got {np.shape(depths)}")
    if extrinsics.ndim != 3 or extrinsics.shape[1:] != (4, 4) or len(extrinsics) != len(depths):
        raise ValueError(f"extrinsics must have shape ({len(depths)}, 4, 4) to match depths, got {extrinsics.shape}")
    return depths, extrinsics


def observable_poses(scene, n_poses: int = 2000, seed: int = 0) -> np.ndarray:
    """(n_poses, 5) seeded poses in the scene's flight volume: yaw uniform in [-pi, pi), pitch in [-45, 45] deg.

    Positions and yaws are what `scene.sample_start_poses(n_poses, default_rng(seed), min_separation=0.0)`
    returns (the first n_poses of one seeded permutation of flight-cell centres, then the yaws), computed
    without its O(n^2) separation loop; a flight volume with fewer cells than n_poses reuses cells.
    """
    if n_poses <= 0:
        raise ValueError(f"n_poses must be positive, got {n_poses}")
    rng = np.random.default_rng(seed)
    cells = np.argwhere(scene.flight_mask)
    centers = scene.grid.origin + (cells + 0.5) * scene.grid.cell_size
    order = rng.permutation(len(centers))
    if len(order) < n_poses:
        order = np.concatenate([order, rng.integers(0, len(centers), size=n_poses - len(order))])
    positions = centers[order[:n_poses]]
    yaws = rng.uniform(-np.pi, np.pi, size=n_poses)
    pitches = rng.uniform(-MAX_PITCH_RAD, MAX_PITCH_RAD, size=n_poses)
    return np.column_stack([positions, yaws, pitches])


def observable_mask(scene, camera: PinholeCamera, n_poses: int = 2000, seed: int = 0,
                    tau: float = DEFAULT_TAU) -> np.ndarray:
    """Bool (M,) mask of the GT samples seen from at least one of `observable_poses(scene, n_poses, seed)`.

    Cached on disk per scene (mesh content, scene params, GT samples, camera, n_poses, seed, tau),
    so every call after the first is a file read.
    """
    gt_points = scene.gt_points
    gt_digest = hashlib.sha256(np.ascontiguousarray(gt_points, dtype=np.float64).tobytes()).hexdigest()[:16]
    params = {"camera": [camera.width, camera.height, camera.hfov_deg, camera.max_range],
              "n_poses": int(n_poses), "seed": int(seed), "tau": float(tau), "gt": gt_digest}

    def compute():
        tracker = CoverageTracker(gt_points, tau=tau)
        extrinsics = extrinsic_matrices(observable_poses(scene, n_poses, seed))
        for start in range(0, len(extrinsics), _RENDER_BATCH):
            batch = extrinsics[start:start + _RENDER_BATCH]
            depths, _ = scene.renderer.render(camera, batch, with_color=False)
            tracker.update(depths, camera, batch)
        return {"mask": tracker.seen}

    return scene._cached("observable", params, compute)["mask"].astype(bool)


def reconstruction_metrics(rec_points, gt_points, tau: float = DEFAULT_TAU, workers: int = 1) -> dict[str, float]:
    """Accuracy and Chamfer of a reconstructed cloud against GT samples (pass the observable ones), one KD-tree each way.

    Returns accuracy (% of rec points within tau of GT, rec->GT), completeness (% of GT within tau of rec,
    GT->rec), rec_to_gt_cm and gt_to_rec_cm (mean nearest-neighbour distances) and
    chamfer_cm = (rec_to_gt_cm + gt_to_rec_cm) / 2. An empty reconstruction gives accuracy and completeness
    0.0 and NaN for every distance. `workers` is passed to cKDTree.query (-1: all cores).
    """
    rec = _points("rec_points", rec_points)
    gt = _points("gt_points", gt_points)
    if len(gt) == 0:
        raise ValueError("gt_points is empty: there is no surface to measure against")
    if not tau > 0:
        raise ValueError(f"tau must be positive, got {tau}")
    if len(rec) == 0:
        nan = float("nan")
        return {"accuracy": 0.0, "completeness": 0.0, "chamfer_cm": nan, "rec_to_gt_cm": nan, "gt_to_rec_cm": nan}
    rec_to_gt = cKDTree(gt).query(rec, workers=workers)[0]
    gt_to_rec = cKDTree(rec).query(gt, workers=workers)[0]
    rec_to_gt_cm = 100.0 * float(rec_to_gt.mean())
    gt_to_rec_cm = 100.0 * float(gt_to_rec.mean())
    return {
        "accuracy": 100.0 * float(np.count_nonzero(rec_to_gt <= tau)) / len(rec),
        "completeness": 100.0 * float(np.count_nonzero(gt_to_rec <= tau)) / len(gt),
        "chamfer_cm": 0.5 * (rec_to_gt_cm + gt_to_rec_cm),
        "rec_to_gt_cm": rec_to_gt_cm,
        "gt_to_rec_cm": gt_to_rec_cm,
    }


def accuracy_percent(rec_points, gt_points, tau: float = DEFAULT_TAU, workers: int = 1) -> float:
    """% of reconstructed points within tau of the nearest GT sample (rec->GT); 0.0 for an empty reconstruction."""
    rec = _points("rec_points", rec_points)
    gt = _points("gt_points", gt_points)
    if len(gt) == 0:
        raise ValueError("gt_points is empty: there is no surface to measure against")
    if len(rec) == 0:
        return 0.0
    distance = cKDTree(gt).query(rec, distance_upper_bound=tau * (1 + 1e-9), workers=workers)[0]
    return 100.0 * float(np.count_nonzero(distance <= tau)) / len(rec)


def chamfer_cm(rec_points, gt_points, workers: int = 1) -> float:
    """Chamfer distance in cm, (mean d(rec->GT) + mean d(GT->rec)) / 2; NaN for an empty reconstruction."""
    return reconstruction_metrics(rec_points, gt_points, workers=workers)["chamfer_cm"]


def collision_rate(blocked, agent_steps) -> float:
    """Blocked moves per agent-step, a fraction in [0, 1]; 0.0 when there were no agent-steps."""
    blocked, agent_steps = int(blocked), int(agent_steps)
    if blocked < 0 or agent_steps < 0:
        raise ValueError(f"blocked and agent_steps must be >= 0, got {blocked} and {agent_steps}")
    if blocked > agent_steps:
        raise ValueError(f"blocked ({blocked}) cannot exceed agent_steps ({agent_steps})")
    return blocked / agent_steps if agent_steps else 0.0


def coverage_curve_auc(coverages: Sequence[float]) -> float:
    """Normalised area under a coverage-vs-step curve: the plain mean of the per-step coverage %, in %.

    (The mean, not the trapezoid rule: every step weighs the same, so 100 means full coverage from the
    first step and episodes of different lengths compare directly.) An empty curve gives 0.0.
    """
    curve = np.asarray(coverages, dtype=np.float64)
    if curve.ndim != 1:
        raise ValueError(f"coverages must be a 1-D sequence of per-step %, got shape {curve.shape}")
    return float(curve.mean()) if curve.size else 0.0
