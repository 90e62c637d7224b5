"""Open3D 0.20's depth-only `VoxelBlockGrid.ray_cast` on the CPU, compiled with numba, on the grid's own buffers.

Why: Open3D's CPU ray cast starts by copying the whole block hash map (`*cpu_hashmap->GetImpl()` in
`RayCastCPU`), ~0.3 us per allocated block whatever the frustum, and allocates a 65,535-fragment range
buffer; both are most of a 64x64 cast once a room is mapped. Here the blocks are looked up in a dense
array built once per change of the block set, and the tsdf and weight buffers are read in place.

The arithmetic is Open3D's, step for step, in float32 with no fused multiply-add (numba without fastmath):
`EstimateRangeCPU` (each block's 8 corners projected into the down-sampled range map) and the depth branch of
`RayCastCPU` (march by max(tsdf * trunc, voxel), a block's length over unallocated blocks; the first
positive-to-non-positive step with weight >= threshold, linearly interpolated). So the depth it returns is
Open3D's to the bit (tests/test_tsdf.py checks it against `VoxelBlockGrid.ray_cast`).
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def block_lookup(keys: np.ndarray, active: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lo (3,) int64, lookup (X, Y, Z) int32): lookup[key - lo] is the buffer index of the active block `key`,
    -1 where no block is allocated. `keys` (capacity, 3) int32 is the hash map's key buffer, `active` (n,) its
    active buffer indices."""
    lo = np.zeros(3, np.int64)
    hi = np.full(3, -1, np.int64)
    for i in range(active.shape[0]):
        for a in range(3):
            k = np.int64(keys[active[i], a])
            if i == 0 or k < lo[a]:
                lo[a] = k
            if i == 0 or k > hi[a]:
                hi[a] = k
    lookup = np.full((hi[0] - lo[0] + 1, hi[1] - lo[1] + 1, hi[2] - lo[2] + 1), -1, np.int32)
    for i in range(active.shape[0]):
        b = active[i]
        lookup[keys[b, 0] - lo[0], keys[b, 1] - lo[1], keys[b, 2] - lo[2]] = b
    return lo, lookup


@numba.njit(cache=True, nogil=True)
def estimate_range(blocks: np.ndarray, intrinsic: np.ndarray, extrinsic: np.ndarray, height: int, width: int,
                   down_factor: int, block_resolution: int, voxel_size: float, depth_min: float,
                   depth_max: float) -> np.ndarray:
    """(height / down_factor, width / down_factor, 2) float32 (t_min, t_max) of the rays through each range-map
    cell: the z extent of the (M, 3) int32 `blocks` whose projected box covers it (Open3D's EstimateRangeCPU).
    `intrinsic` (3, 3) and world-to-camera `extrinsic` (4, 4) are float64, used in float32 as Open3D does."""
    rows, cols = height // down_factor, width // down_factor
    ranges = np.empty((rows, cols, 2), np.float32)
    ranges[:, :, 0] = np.float32(depth_max)
    ranges[:, :, 1] = np.float32(depth_min)
    e = extrinsic[:3].astype(np.float32)
    fx, fy = np.float32(intrinsic[0, 0]), np.float32(intrinsic[1, 1])
    cx, cy = np.float32(intrinsic[0, 2]), np.float32(intrinsic[1, 2])
    voxel = np.float32(voxel_size)
    down = np.float32(down_factor)
    one = np.float32(1.0)
    for b in range(blocks.shape[0]):
        u_min, v_min, u_max, v_max = cols - 1, rows - 1, 0, 0
        z_min, z_max = np.float32(depth_max), np.float32(depth_min)
        for corner in range(8):
            # (key + bit) * resolution in integers, then times the voxel in float32
            xw = np.float32((blocks[b, 0] + (corner & 1)) * block_resolution) * voxel
            yw = np.float32((blocks[b, 1] + ((corner >> 1) & 1)) * block_resolution) * voxel
            zw = np.float32((blocks[b, 2] + ((corner >> 2) & 1)) * block_resolution) * voxel
            xc = xw * e[0, 0] + yw * e[0, 1] + zw * e[0, 2] + e[0, 3]
            yc = xw * e[1, 0] + yw * e[1, 1] + zw * e[1, 2] + e[1, 3]
            zc = xw * e[2, 0] + yw * e[2, 1] + zw * e[2, 2] + e[2, 3]
            if zc <= 0:
                continue
            inv_z = one / zc
            u = (fx * xc * inv_z + cx) / down
            v = (fy * yc * inv_z + cy) / down
            v_min = min(int(math.floor(v)), v_min)
            v_max = max(int(math.ceil(v)), v_max)
            u_min = min(int(math.floor(u)), u_min)
            u_max = max(int(math.ceil(u)), u_max)
            z_min = min(z_min, zc)
            z_max = max(z_max, zc)
        v_min, v_max = max(0, v_min), min(rows - 1, v_max)
        u_min, u_max = max(0, u_min), min(cols - 1, u_max)
        if v_min >= v_max or u_min >= u_max or z_min >= z_max:
            continue
        for v in range(v_min, v_max + 1):
            for u in range(u_min, u_max + 1):
                ranges[v, u, 0] = min(z_min, ranges[v, u, 0])
                ranges[v, u, 1] = max(z_max, ranges[v, u, 1])
    return ranges


@numba.njit(cache=True, nogil=True)
def ray_cast_depth(lo: np.ndarray, lookup: np.ndarray, tsdf: np.ndarray, weight: np.ndarray, ranges: np.ndarray,
                   intrinsic: np.ndarray, camera_to_world: np.ndarray, height: int, width: int, down_factor: int,
                   block_resolution: int, voxel_size: float, weight_threshold: float,
                   trunc_voxels: float) -> np.ndarray:
    """(height, width) float32 z-depth of the first zero crossing along each pixel's ray (0: none), Open3D's
    RayCastCPU without colour. `tsdf`, `weight`: (capacity, r, r, r) float32 views of the grid's buffers,
    indexed [block, z, y, x]; `lo`, `lookup` from `block_lookup`; `ranges` from `estimate_range`; pixel x
    goes through K coordinate x; `camera_to_world` (4, 4) float64."""
    depth = np.zeros((height, width), np.float32)
    c = camera_to_world[:3].astype(np.float32)
    fx, fy = np.float32(intrinsic[0, 0]), np.float32(intrinsic[1, 1])
    cx, cy = np.float32(intrinsic[0, 2]), np.float32(intrinsic[1, 2])
    voxel = np.float32(voxel_size)
    block = voxel * np.float32(block_resolution)
    sdf_trunc = voxel * np.float32(trunc_voxels)
    threshold = np.float32(weight_threshold)
    nx, ny, nz = lookup.shape
    zero, one = np.float32(0.0), np.float32(1.0)
    # The camera centre as Open3D computes it: the transform of (0, 0, 0).
    x_o = zero * c[0, 0] + zero * c[0, 1] + zero * c[0, 2] + c[0, 3]
    y_o = zero * c[1, 0] + zero * c[1, 1] + zero * c[1, 2] + c[1, 3]
    z_o = zero * c[2, 0] + zero * c[2, 1] + zero * c[2, 2] + c[2, 3]
    for y in range(height):
        for x in range(width):
            t = ranges[y // down_factor, x // down_factor, 0]
            t_max = ranges[y // down_factor, x // down_factor, 1]
            if t >= t_max:
                continue
            xc = (np.float32(x) - cx) * one / fx
            yc = (np.float32(y) - cy) * one / fy
            x_d = xc * c[0, 0] + yc * c[0, 1] + one * c[0, 2] + c[0, 3] - x_o
            y_d = xc * c[1, 0] + yc * c[1, 1] + one * c[1, 2] + c[1, 3] - y_o
            z_d = xc * c[2, 0] + yc * c[2, 1] + one * c[2, 2] + c[2, 3] - z_o
            t_prev = t
            tsdf_prev = np.float32(-1.0)
            value = one
            while t < t_max:
                px, py, pz = x_o + t * x_d, y_o + t * y_d, z_o + t * z_d
                xb = int(math.floor(px / block))
                yb = int(math.floor(py / block))
                zb = int(math.floor(pz / block))
                ix, iy, iz = xb - lo[0], yb - lo[1], zb - lo[2]
                buffer = -1
                if 0 <= ix < nx and 0 <= iy < ny and 0 <= iz < nz:
                    buffer = lookup[ix, iy, iz]
                if buffer < 0:  # no block: skip a block's length, the last sample kept
                    t_prev = t
                    t += block
                    continue
                xv = int((px - np.float32(xb) * block) / voxel)
                yv = int((py - np.float32(yb) * block) / voxel)
                zv = int((pz - np.float32(zb) * block) / voxel)
                tsdf_prev = value
                value = tsdf[buffer, zv, yv, xv]
                if tsdf_prev > 0 and weight[buffer, zv, yv, xv] >= threshold and value <= 0:
                    depth[y, x] = (t * tsdf_prev - t_prev * value) / (tsdf_prev - value)
                    break
                t_prev = t
                step = value * sdf_trunc
                t += voxel if step < voxel else step
    return depth
