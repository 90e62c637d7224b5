"""Occupancy / frontier grid of DESIGN.md (Grids): 10 cm cells, free-space carving.

Cells are UNKNOWN, FREE or OCCUPIED. Each valid depth ray frees every cell it passes
through from the camera centre up to half a cell before its surface point (exact
traversal, one compiled loop over the rays beside its numpy reference), and the
surface cell becomes OCCUPIED. Occupied cells are never carved back to free. Flat
indices are C-order (x slowest, z fastest) into the (nx, ny, nz) state array.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from scipy import ndimage

from colmar.geometry import PinholeCamera, backproject, camera_center

UNKNOWN = np.uint8(0)
FREE = np.uint8(1)
OCCUPIED = np.uint8(2)

TOP_UNKNOWN = np.uint8(0)
TOP_FREE = np.uint8(1)
TOP_FRONTIER = np.uint8(2)
TOP_OCCUPIED = np.uint8(3)
_TOP_CODE = np.array([TOP_UNKNOWN, TOP_FREE, TOP_OCCUPIED], dtype=np.uint8)  # indexed by state
# RGB of each top-down code, for the figures and the viewer: unknown white, free light blue, frontier
# green, occupied red.
TOP_COLOURS = np.array([(255, 255, 255), (173, 217, 242), (26, 179, 51), (217, 26, 26)], np.uint8)

# Carving stops this many cells (Euclidean, along the ray) before the surface point,
# so the surface cell itself is not freed.
MARGIN_CELLS = 0.5
# Rays are clipped to the grid shrunk by this many cells, so float32 positions never
# round onto the far face (an index equal to the size would alias a neighbour row).
BOX_EPS = 1e-3
# Cell-boundary crossings are processed in batches of about this many: ~1 MB
# temporaries page-fault fresh memory from malloc each call and run ~2x slower.
CHUNK_EVENTS = 32768


def _unique(values: np.ndarray) -> np.ndarray:
    """Sorted unique values; np.unique's hash path is ~10x slower on these sizes."""
    values = np.sort(values)
    if len(values) == 0:
        return values
    return values[np.concatenate(([True], values[1:] != values[:-1]))]


def _points(name: str, points, dim: int) -> np.ndarray:
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise ValueError(f"{name} must have shape (M, {dim}), got {arr.shape}")
    return arr


@dataclass(eq=False)
class GridSpec:
    """Axis-aligned grid; `origin` is the min corner of cell (0, 0, 0) in world metres."""

    origin: np.ndarray
    shape: tuple[int, int, int]
    cell_size: float = 0.1

    def __post_init__(self):
        self.origin = np.asarray(self.origin, dtype=np.float64).reshape(-1)
        if self.origin.shape != (3,):
            raise ValueError(f"origin must have shape (3,), got {self.origin.shape}")
        shape = tuple(int(s) for s in self.shape)
        if len(shape) != 3 or min(shape) <= 0:
            raise ValueError(f"shape must be 3 positive ints, got {self.shape}")
        self.shape = shape
        if not self.cell_size > 0:
            raise ValueError(f"cell_size must be positive, got {self.cell_size}")
        self.cell_size = float(self.cell_size)

    @classmethod
    def from_bounds(cls, lo, hi, cell_size: float = 0.1, padding: float = 0.1) -> "GridSpec":
        """Grid covering [lo - padding, hi + padding]; padding keeps boundary surfaces inside."""
        lo = np.asarray(lo, dtype=np.float64)
        hi = np.asarray(hi, dtype=np.float64)
        if lo.shape != (3,) or hi.shape != (3,):
            raise ValueError(f"lo and hi must have shape (3,), got {lo.shape} and {hi.shape}")
        if np.any(hi <= lo):
            raise ValueError(f"hi must exceed lo on every axis, got lo={lo} hi={hi}")
        # Rounding first stops 6.0 / 0.1 = 60.000000001 from adding a spurious cell.
        cells = np.ceil(np.round((hi - lo + 2.0 * padding) / cell_size, 6)).astype(int)
        return cls(lo - padding, tuple(cells), cell_size)

    @property
    def num_cells(self) -> int:
        return int(np.prod(self.shape))

    def world_to_index(self, points) -> np.ndarray:
        """(M, 3) int64 cell indices of world points (they may lie outside the grid)."""
        points = _points("points", points, 3)
        return np.floor((points - self.origin) / self.cell_size).astype(np.int64)

    def contains(self, index) -> np.ndarray:
        """(M,) bool: which (M, 3) integer indices lie inside the grid."""
        index = np.asarray(index)
        if index.ndim != 2 or index.shape[1] != 3:
            raise ValueError(f"index must have shape (M, 3), got {index.shape}")
        ok = (index >= 0) & (index < np.asarray(self.shape))
        return ok[:, 0] & ok[:, 1] & ok[:, 2]

    def flat_index(self, points) -> np.ndarray:
        """(M,) int64 C-order flat index of each point's cell, -1 outside the grid."""
        index = self.world_to_index(points)
        _, ny, nz = self.shape
        flat = (index[:, 0] * ny + index[:, 1]) * nz + index[:, 2]
        return np.where(self.contains(index), flat, -1)

    def flat_centers(self, flat) -> np.ndarray:
        """(M, 3) world coordinates of the centres of the (M,) C-order flat cell indices `flat`."""
        return self.origin + (np.column_stack(np.unravel_index(np.asarray(flat, np.int64), self.shape)) + 0.5) * \
            self.cell_size

    def cell_centers(self) -> np.ndarray:
        """(nx, ny, nz, 3) world coordinates of every cell centre."""
        axes = [self.origin[a] + (np.arange(n) + 0.5) * self.cell_size for a, n in enumerate(self.shape)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)


def _check_frames(depths, camera: PinholeCamera, extrinsics) -> tuple[np.ndarray, np.ndarray]:
    depths = np.asarray(depths)
    extrinsics = np.asarray(extrinsics, dtype=np.float64)
    if depths.ndim != 3 or depths.shape[1:] != (camera.height, camera.width):
        raise ValueError(f"depths must have shape (N, {camera.height}, {camera.width}), got {depths.shape}")
    if not np.issubdtype(depths.dtype, np.floating):
        raise ValueError(f"depths must be a float array in metres, got dtype {depths.dtype}")
    if extrinsics.shape != (len(depths), 4, 4):
        raise ValueError(f"extrinsics must have shape ({len(depths)}, 4, 4), got {extrinsics.shape}")
    return depths, extrinsics


def _check_frame(depth, camera: PinholeCamera, extrinsic) -> tuple[np.ndarray, np.ndarray]:
    depth = np.asarray(depth)
    extrinsic = np.asarray(extrinsic)
    if depth.shape != (camera.height, camera.width):
        raise ValueError(f"depth must have shape ({camera.height}, {camera.width}), got {depth.shape}")
    if not np.issubdtype(depth.dtype, np.floating):
        raise ValueError(f"depth must be a float array in metres, got dtype {depth.dtype}")
    if extrinsic.shape != (4, 4):
        raise ValueError(f"extrinsic must have shape (4, 4), got {extrinsic.shape}")
    return _check_frames(depth[None], camera, extrinsic[None])


def _surface_points(depth: np.ndarray, camera: PinholeCamera, extrinsic: np.ndarray, mask=None) -> np.ndarray:
    """World points of the valid pixels. 0 marks invalid; NaN, inf and beyond-range are too."""
    valid = np.isfinite(depth) & (depth > 0) & (depth <= camera.max_range)
    if mask is not None:
        valid &= mask
    return backproject(np.where(valid, depth, 0.0), camera, extrinsic)


class OccupancyGrid:
    """Unknown / free / occupied cells over a `GridSpec`, fused by free-space carving."""

    def __init__(self, spec: GridSpec):
        if spec.num_cells >= 2**31:
            raise ValueError(f"grid of shape {spec.shape} has too many cells for int32 indexing")
        self.spec = spec
        self.state = np.zeros(spec.shape, dtype=np.uint8)

    def reset(self) -> None:
        self.state.fill(UNKNOWN)

    def integrate(self, depth: np.ndarray, camera: PinholeCamera, extrinsic: np.ndarray) -> np.ndarray:
        """Fuse one (H, W) z-depth frame; sorted int64 flat indices of cells newly OCCUPIED."""
        depths, extrinsics = _check_frame(depth, camera, extrinsic)
        return self._fuse(depths, camera, extrinsics)[0]

    def integrate_many(self, depths: np.ndarray, camera: PinholeCamera, extrinsics: np.ndarray,
                       return_hits: bool = False):
        """Fuse (N, H, W) frames at once; sorted union of the cells newly OCCUPIED. With `return_hits`, also the
        list of each frame's in-grid hit cells (flat indices, unsorted, may repeat: the set `cells_hit` gives)."""
        depths, extrinsics = _check_frames(depths, camera, extrinsics)
        new, hits_per_frame = self._fuse(depths, camera, extrinsics)
        return (new, hits_per_frame) if return_hits else new

    def cells_hit(self, depth: np.ndarray, camera: PinholeCamera, extrinsic: np.ndarray, mask=None) -> np.ndarray:
        """Sorted unique flat indices of the in-grid cells the (masked) valid pixels' points fall in."""
        depths, extrinsics = _check_frame(depth, camera, extrinsic)
        if mask is not None:
            mask = np.asarray(mask)
            if mask.shape != depths.shape[1:] or mask.dtype != bool:
                raise ValueError(f"mask must be bool of shape {depths.shape[1:]}, got {mask.dtype} {mask.shape}")
        flat = self.spec.flat_index(_surface_points(depths[0], camera, extrinsics[0], mask))
        return _unique(flat[flat >= 0])

    def _fuse(self, depths: np.ndarray, camera: PinholeCamera, extrinsics: np.ndarray
              ) -> tuple[np.ndarray, list[np.ndarray]]:
        """(sorted cells newly OCCUPIED, each frame's in-grid hit cells)."""
        state = self.state.reshape(-1)
        # Carved cells are scattered into a scratch mask (scatter alone is ~2x cheaper
        # than gather + max + scatter), merged with max so occupied stays occupied.
        carved = np.zeros_like(state)
        hits_per_frame = []
        for depth, extrinsic in zip(depths, extrinsics):
            points = _surface_points(depth, camera, extrinsic)
            self._carve(camera_center(extrinsic), points, carved)
            flat = self.spec.flat_index(points)
            hits_per_frame.append(flat[flat >= 0])
        np.maximum(state, carved, out=state)
        # Hits go last, so a surface seen by any frame of the batch wins over its carving.
        hit = _unique(np.concatenate([np.empty(0, dtype=np.int64), *hits_per_frame]))
        new = hit[state[hit] != OCCUPIED]
        state[hit] = OCCUPIED
        return new, hits_per_frame

    def _carve(self, center: np.ndarray, points: np.ndarray, carved: np.ndarray) -> None:
        """Set `carved` (flat) to FREE at every cell each ray center -> point passes through.

        Exact traversal, not fixed-step sampling: a ray's cells are its first cell plus the
        cell entered at each cell-boundary crossing. Sampling once per cell length skipped
        ~5 % of the cells a frame passes through, leaving interior holes that showed up as
        2-3x too many frontier cells. A ray runs over [t_lo, t_hi]: clipped to the grid and
        stopped MARGIN_CELLS before the surface. Compiled (`_carve_kernel`, one ray at a time);
        `_carve_reference` is the same arithmetic in numpy.
        """
        spec = self.spec
        start = (center - spec.origin) / spec.cell_size
        _carve_kernel(start, center, np.ascontiguousarray(points), spec.cell_size, spec.shape, carved, FREE)

    def _carve_reference(self, center: np.ndarray, points: np.ndarray, carved: np.ndarray) -> None:
        """`_carve` in numpy, the kernel's reference (tests check they carve the same cells). Work is on
        per-axis 1-D arrays: numpy broadcasting and masking over (3, M) arrays cost 3-5x more per element."""
        spec = self.spec
        # Cell units: a position's cell index is its floor.
        start = (center - spec.origin) / spec.cell_size
        delta = [(points[:, a] - center[a]) / spec.cell_size for a in range(3)]
        length = np.sqrt(delta[0] ** 2 + delta[1] ** 2 + delta[2] ** 2)
        direction = [d / length for d in delta]
        t_lo, t_hi = _clip_to_box(start, direction, spec.shape)
        t_hi = np.minimum(t_hi, length - MARGIN_CELLS)
        keep = t_hi >= t_lo
        if not keep.any():
            return
        t_lo, t_hi = t_lo[keep], t_hi[keep]
        direction = [d[keep] for d in direction]
        # Positions stay inside the clipped box, so float -> int truncation is floor.
        first = [(start[a] + t_lo * direction[a]).astype(np.int32) for a in range(3)]
        last = [(start[a] + t_hi * direction[a]).astype(np.int32) for a in range(3)]
        carved[self._flat(first)] = FREE
        # Segment (a, i), at columns a * m + i, holds ray i's crossings of axis-a cell
        # boundaries. Crossing j enters cell first + sign * (j + 1) along a, through the
        # boundary at t = t_first + j * t_step; the other axes' indices are the floor of
        # their position at that t. An axis a ray is parallel to has no crossings, so its
        # inf/nan terms are never read.
        m = len(t_lo)
        offset = np.empty((3, 3 * m), dtype=np.float32)
        slope = np.empty((3, 3 * m), dtype=np.float32)
        for a in range(3):
            sign = np.sign(direction[a])
            entered = first[a] + sign
            block = slice(a * m, (a + 1) * m)
            with np.errstate(divide="ignore", invalid="ignore"):
                t_first = (entered + (sign < 0) - start[a]) / direction[a]
                t_step = 1.0 / np.abs(direction[a])
                for c in range(3):
                    offset[c, block] = start[c] + t_first * direction[c]
                    slope[c, block] = t_step * direction[c]
            # The crossed axis's index is exactly entered + sign * j (small ints are exact in float32).
            offset[a, block] = entered
            slope[a, block] = sign
        counts = np.concatenate([np.abs(last[a] - first[a]) for a in range(3)])
        self._scatter_ragged(counts, offset, slope, carved)

    def _scatter_ragged(
        self, counts: np.ndarray, offset: np.ndarray, slope: np.ndarray, carved: np.ndarray
    ) -> None:
        """carved[cell(offset_i + j * slope_i)] = FREE for j < counts_i, for every segment i.

        The ragged j ranges come from repeat/cumsum instead of a per-segment loop, in
        batches of about CHUNK_EVENTS crossings to keep temporaries small.
        """
        ends = np.cumsum(counts)
        splits = np.searchsorted(ends, np.arange(CHUNK_EVENTS, ends[-1], CHUNK_EVENTS))
        for lo, hi in zip(np.concatenate(([0], splits)), np.concatenate((splits, [len(counts)]))):
            n = counts[lo:hi]
            j = np.arange(int(n.sum()), dtype=np.float32)
            j -= np.repeat((np.cumsum(n) - n).astype(np.float32), n)
            index = []
            for a in range(3):
                position = np.repeat(slope[a, lo:hi], n)
                position *= j
                position += np.repeat(offset[a, lo:hi], n)
                index.append(position.astype(np.int32))
            carved[self._flat(index)] = FREE

    def _flat(self, index) -> np.ndarray:
        """C-order flat index of in-grid (x, y, z) int32 index rows (int32 halves the traffic)."""
        _, ny, nz = self.spec.shape
        flat = index[0] * np.int32(ny)
        flat += index[1]
        flat *= np.int32(nz)
        flat += index[2]
        return flat


def _clip_to_box(start: np.ndarray, direction: list[np.ndarray], shape) -> tuple[np.ndarray, np.ndarray]:
    """Per ray, [t_lo, t_hi] (t_lo >= 0) where start + t * direction lies in [0, shape - BOX_EPS].

    `start` (3,) and per-axis unit `direction` rows are in cell units; an empty interval
    has t_hi < t_lo.
    """
    t_lo, t_hi = 0.0, np.inf
    for a in range(3):
        # A zero component gets a tiny slope: its slab then spans +-1e12 (no constraint)
        # when the start is between its faces, and excludes the ray otherwise.
        inverse = 1.0 / np.where(direction[a] == 0.0, 1e-12, direction[a])
        t0 = -start[a] * inverse
        t1 = (shape[a] - BOX_EPS - start[a]) * inverse
        t_lo = np.maximum(t_lo, np.minimum(t0, t1))
        t_hi = np.minimum(t_hi, np.maximum(t0, t1))
    return t_lo, t_hi


def _check_grid(name: str, array, shape: tuple[int, ...] | None, dtype) -> np.ndarray:
    array = np.asarray(array)
    if array.ndim != 3 or (shape is not None and array.shape != shape):
        raise ValueError(f"{name} must be a 3-D array of shape {shape or '(nx, ny, nz)'}, got {array.shape}")
    if array.dtype != dtype:
        raise ValueError(f"{name} must have dtype {np.dtype(dtype)}, got {array.dtype}")
    return array


def frontier_mask(state: np.ndarray, flight_mask: np.ndarray, min_cluster: int = 5) -> np.ndarray:
    """FREE cells in the flight volume with an UNKNOWN 6-neighbour in it, minus small clusters.

    Clusters are 26-connected; those under `min_cluster` cells are dropped (DESIGN.md).
    """
    state = _check_grid("state", state, None, np.uint8)
    flight_mask = _check_grid("flight_mask", flight_mask, state.shape, bool)
    return _frontier_in(state, flight_mask, tuple(slice(0, n) for n in state.shape), min_cluster)


def updated_frontier(frontier: np.ndarray, state: np.ndarray, flight_mask: np.ndarray, changed: np.ndarray,
                     min_cluster: int = 5) -> np.ndarray:
    """`frontier_mask(state, flight_mask, min_cluster)`, given `frontier`, the mask before the cells at flat
    indices `changed` changed state; recomputed only in the bounding box of the changes (plus margins).

    A change flips the raw frontier test of cells within 1 cell. A cell farther than min_cluster
    from those keeps its status: its cluster either touches no flipped cell (then it is the same
    cluster) or is big before and after (a small one touching them lies within min_cluster - 1 cells).
    Clusters are labelled min_cluster cells beyond that box, so every cluster under min_cluster
    cells inside it is whole, and a larger one shows at least min_cluster of its cells.
    """
    state = _check_grid("state", state, None, np.uint8)
    flight_mask = _check_grid("flight_mask", flight_mask, state.shape, bool)
    frontier = _check_grid("frontier", frontier, state.shape, bool).copy()
    if len(changed) == 0:
        return frontier
    index = np.unravel_index(changed, state.shape)
    reach = min_cluster + 1
    written = tuple(slice(max(0, int(i.min()) - reach), min(n, int(i.max()) + 1 + reach))
                    for i, n in zip(index, state.shape))
    labelled = _grown(written, min_cluster, state.shape)
    inner = tuple(slice(w.start - b.start, w.stop - b.start) for w, b in zip(written, labelled))
    frontier[written] = _frontier_in(state, flight_mask, labelled, min_cluster)[inner]
    return frontier


def _grown(box: tuple[slice, ...], cells: int, shape) -> tuple[slice, ...]:
    return tuple(slice(max(0, b.start - cells), min(n, b.stop + cells)) for b, n in zip(box, shape))


def _frontier_in(state: np.ndarray, flight_mask: np.ndarray, box: tuple[slice, ...], min_cluster: int) -> np.ndarray:
    """The frontier test on the cells of `box` (slices), with clusters cut at the box's faces."""
    halo = _grown(box, 1, state.shape)  # the unknown neighbours of the box's face cells
    state, flight_mask = state[halo], flight_mask[halo]
    unknown = (state == UNKNOWN) & flight_mask
    near_unknown = np.zeros(state.shape, dtype=bool)
    # Shift by slicing, not np.roll: a border cell has no neighbour beyond the grid.
    for axis in range(3):
        lower = tuple(slice(None, -1) if a == axis else slice(None) for a in range(3))
        upper = tuple(slice(1, None) if a == axis else slice(None) for a in range(3))
        near_unknown[lower] |= unknown[upper]
        near_unknown[upper] |= unknown[lower]
    inner = tuple(slice(b.start - h.start, b.stop - h.start) for b, h in zip(box, halo))
    frontier = (near_unknown & (state == FREE) & flight_mask)[inner]
    labels, _ = ndimage.label(frontier, structure=np.ones((3, 3, 3), dtype=bool))
    cluster = labels[frontier]
    frontier[frontier] = np.bincount(cluster)[cluster] >= min_cluster
    return frontier


def frontier_ratio(state: np.ndarray, frontier: np.ndarray, flight_mask: np.ndarray) -> float:
    """Frontier cells / (free + frontier) cells in the flight volume; frontier is a subset of free."""
    state = _check_grid("state", state, None, np.uint8)
    frontier = _check_grid("frontier", frontier, state.shape, bool)
    flight_mask = _check_grid("flight_mask", flight_mask, state.shape, bool)
    free = (state == FREE) & flight_mask
    n_free = int(np.count_nonzero(free))
    return float(np.count_nonzero(frontier & free)) / n_free if n_free else 0.0


def top_down(state: np.ndarray, frontier: np.ndarray, z_lo: int, z_hi: int) -> np.ndarray:
    """(nx, ny) uint8 map: each column's top priority over z in [z_lo, z_hi).

    Priority occupied (3) > frontier (2) > free (1) > unknown (0).
    """
    state = _check_grid("state", state, None, np.uint8)
    frontier = _check_grid("frontier", frontier, state.shape, bool)
    if not 0 <= z_lo < z_hi <= state.shape[2]:
        raise ValueError(f"need 0 <= z_lo < z_hi <= {state.shape[2]}, got z_lo={z_lo} z_hi={z_hi}")
    # The codes are the priorities, so one max over z (frontier raising its cells to TOP_FRONTIER) does it.
    code = _TOP_CODE.take(state[:, :, z_lo:z_hi])
    np.maximum(code, frontier[:, :, z_lo:z_hi].view(np.uint8) * TOP_FRONTIER, out=code)
    return code.max(axis=2)


class VisitMap:
    """Floor-plan visit cells (0.5 m): which xy cells any agent has entered this episode."""

    def __init__(self, origin_xy, shape_xy, cell_size: float = 0.5):
        self.origin_xy = np.asarray(origin_xy, dtype=np.float64).reshape(-1)
        if self.origin_xy.shape != (2,):
            raise ValueError(f"origin_xy must have shape (2,), got {self.origin_xy.shape}")
        self.shape_xy = tuple(int(s) for s in shape_xy)
        if len(self.shape_xy) != 2 or min(self.shape_xy) <= 0:
            raise ValueError(f"shape_xy must be 2 positive ints, got {shape_xy}")
        if not cell_size > 0:
            raise ValueError(f"cell_size must be positive, got {cell_size}")
        self.cell_size = float(cell_size)
        self.visited = np.zeros(self.shape_xy, dtype=bool)

    @classmethod
    def for_grid(cls, spec: GridSpec, cell_size: float = 0.5) -> "VisitMap":
        """Visit map covering the occupancy grid's xy footprint."""
        extent = np.asarray(spec.shape[:2]) * spec.cell_size
        return cls(spec.origin[:2], np.ceil(np.round(extent / cell_size, 6)).astype(int), cell_size)

    def reset(self) -> None:
        self.visited.fill(False)

    def visit(self, positions) -> np.ndarray:
        """Mark (K, 3) positions visited; True where the cell was unvisited before this call.

        Positions sharing a fresh cell are all True; positions off the map are False.
        """
        positions = _points("positions", positions, 3)
        index = np.floor((positions[:, :2] - self.origin_xy) / self.cell_size).astype(np.int64)
        inside = np.all((index >= 0) & (index < np.asarray(self.shape_xy)), axis=1)
        ix, iy = index[inside, 0], index[inside, 1]
        fresh = np.zeros(len(positions), dtype=bool)
        fresh[inside] = ~self.visited[ix, iy]
        self.visited[ix, iy] = True
        return fresh

    def resample_to(self, shape_xy, cell_size: float, origin_xy) -> np.ndarray:
        """uint8 0/1 visited map on another xy grid (e.g. the occupancy grid's), by cell centre."""
        origin_xy = np.asarray(origin_xy, dtype=np.float64).reshape(2)
        axes = []
        for a in range(2):
            centers = origin_xy[a] + (np.arange(int(shape_xy[a])) + 0.5) * cell_size
            index = np.floor((centers - self.origin_xy[a]) / self.cell_size).astype(np.int64)
            axes.append((index, (index >= 0) & (index < self.shape_xy[a])))
        (ix, okx), (iy, oky) = axes
        out = np.zeros((len(ix), len(iy)), dtype=np.uint8)
        out[np.ix_(okx, oky)] = self.visited[np.ix_(ix[okx], iy[oky])]
        return out


@numba.njit(cache=True, nogil=True)
def _carve_kernel(start, center, points, cell_size, shape, carved, value):
    """`OccupancyGrid._carve_reference` one ray at a time: carved[cell] = value along each ray center ->
    points[i]. The same float64 steps, the same float32 crossing positions (product then sum; no fastmath, so
    no fused multiply-add): the same cells to the bit, with no (3, M) temporaries. A segment's terms live in
    locals: read back from arrays per crossing (the writes may alias them, for all the compiler knows) the
    loop ran 2.4x slower."""
    nx, ny, nz = shape
    box = (nx - BOX_EPS, ny - BOX_EPS, nz - BOX_EPS)
    direction = np.empty(3)
    first = np.empty(3, np.int64)
    for i in range(points.shape[0]):
        dx = (points[i, 0] - center[0]) / cell_size
        dy = (points[i, 1] - center[1]) / cell_size
        dz = (points[i, 2] - center[2]) / cell_size
        length = np.sqrt(dx * dx + dy * dy + dz * dz)
        if not length > 0.0:  # a point at the camera: no ray (the reference's NaN direction)
            continue
        direction[0], direction[1], direction[2] = dx / length, dy / length, dz / length
        # _clip_to_box: slabs; a zero component's tiny slope spans +-1e12 inside its faces, nothing outside.
        t_lo, t_hi = 0.0, np.inf
        for a in range(3):
            inverse = 1.0 / (1e-12 if direction[a] == 0.0 else direction[a])
            t0 = -start[a] * inverse
            t1 = (box[a] - start[a]) * inverse
            t_lo = max(t_lo, min(t0, t1))
            t_hi = min(t_hi, max(t0, t1))
        t_hi = min(t_hi, length - MARGIN_CELLS)
        if not t_hi >= t_lo:
            continue
        for a in range(3):  # positions stay inside the clipped box, so truncation is floor
            first[a] = int(start[a] + t_lo * direction[a])
        carved[(first[0] * ny + first[1]) * nz + first[2]] = value
        for a in range(3):
            crossings = abs(int(start[a] + t_hi * direction[a]) - first[a])
            if crossings == 0:
                continue
            # Crossing j of axis a enters cell first + sign * (j + 1) along a, at t = t_first + j * t_step.
            sign = np.sign(direction[a])
            entered = first[a] + sign
            t_first = (entered + (1.0 if sign < 0 else 0.0) - start[a]) / direction[a]
            t_step = 1.0 / abs(direction[a])
            offset_x = np.float32(start[0] + t_first * direction[0])
            offset_y = np.float32(start[1] + t_first * direction[1])
            offset_z = np.float32(start[2] + t_first * direction[2])
            slope_x = np.float32(t_step * direction[0])
            slope_y = np.float32(t_step * direction[1])
            slope_z = np.float32(t_step * direction[2])
            # The crossed axis's index is exactly entered + sign * j (small ints are exact in float32).
            if a == 0:
                offset_x, slope_x = np.float32(entered), np.float32(sign)
            elif a == 1:
                offset_y, slope_y = np.float32(entered), np.float32(sign)
            else:
                offset_z, slope_z = np.float32(entered), np.float32(sign)
            for j in range(crossings):
                step = np.float32(j)
                x = int(slope_x * step + offset_x)
                y = int(slope_y * step + offset_y)
                z = int(slope_z * step + offset_z)
                carved[(x * ny + y) * nz + z] = value
