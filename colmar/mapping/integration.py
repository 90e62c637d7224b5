"""Open3D 0.20's `VoxelBlockGrid.integrate` voxel kernel on the CPU, compiled with numba, on the grid's own buffers.

Why: after the depth casts were compiled (`colmar.mapping.raycast`), Open3D's integrate was the largest stage
of an env step (2.9 ms of 11 per 64x64 agent-step). Its blocks are still activated and found by Open3D's own
hash map (`TSDFMap._integrate_compiled`); only the loop over their voxels runs here, in place on the tsdf,
weight and colour buffers.

The arithmetic is Open3D's `IntegrateCPU`, step for step, in float32 with no fused multiply-add (numba without
fastmath): each voxel's centre, in voxels, scaled by the voxel size and moved into the camera; projected, the
depth pixel by truncation; skipped outside the image, at invalid depth, behind the camera or more than the
truncation behind the surface; the running weighted mean of the truncated SDF and of the colour (pixel by
rounding, times 255 for a float image). So the grid it leaves is Open3D's to the bit (tests/test_tsdf.py
checks it against `VoxelBlockGrid.integrate`).
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True, error_model="numpy")  # x / 0 is inf, as in C
def integrate(tsdf: np.ndarray, weight: np.ndarray, color: np.ndarray, keys: np.ndarray, buffers: np.ndarray,
              depth: np.ndarray, image: np.ndarray, intrinsic: np.ndarray, extrinsic: np.ndarray,
              voxel_size: float, trunc_voxels: float, depth_max: float) -> None:
    """Fuse one frame into the blocks at `buffers` (M,) int32, in place.

    `tsdf`, `weight` (capacity, r, r, r) and `color` (capacity, r, r, r, 3) float32 are views of the grid's
    buffers, indexed [block, z, y, x]; `keys` (capacity, 3) int32 the hash map's key buffer. `depth` (H, W)
    float32 metres (0: none), `image` (H, W, 3) float32 in [0, 1]; `intrinsic` (3, 3) serves both (Open3D's
    one-intrinsic overload); world-to-camera `extrinsic` (4, 4). Both float64, used in float32 as Open3D does.
    """
    resolution = tsdf.shape[1]
    height, width = depth.shape
    e = extrinsic[:3].astype(np.float32)
    fx, fy = np.float32(intrinsic[0, 0]), np.float32(intrinsic[1, 1])
    cx, cy = np.float32(intrinsic[0, 2]), np.float32(intrinsic[1, 2])
    scale = np.float32(voxel_size)
    sdf_trunc = np.float32(voxel_size) * np.float32(trunc_voxels)
    far = np.float32(depth_max)
    zero, one, multiplier = np.float32(0.0), np.float32(1.0), np.float32(255.0)
    last_row, last_column = np.float32(height) - one, np.float32(width) - one
    # The colour pixel of each depth pixel (ui, vi): unprojected at depth 1 and projected back, rounded half
    # away from zero (C's round; both are >= 0 inside the image); -1 outside it. Once per pixel, not per voxel.
    colour_pixel = np.full((height, width, 2), -1, np.int64)
    for vi in range(height):
        for ui in range(width):
            uf = fx * ((np.float32(ui) - cx) * one / fx) * one + cx
            vf = fy * ((np.float32(vi) - cy) * one / fy) * one + cy
            if vf >= zero and uf >= zero and vf <= last_row and uf <= last_column:
                colour_pixel[vi, ui, 0] = int(math.floor(np.float64(vf) + 0.5))
                colour_pixel[vi, ui, 1] = int(math.floor(np.float64(uf) + 0.5))
    # Each row of a block's voxels in two passes: the projection without branches (which the compiler
    # vectorises; the same IEEE operations, so the same bits), then the tests and updates.
    zc_row = np.empty(resolution, np.float32)
    u_row = np.empty(resolution, np.float32)
    v_row = np.empty(resolution, np.float32)
    for i in range(buffers.shape[0]):
        b = buffers[i]
        xb, yb, zb = np.int64(keys[b, 0]), np.int64(keys[b, 1]), np.int64(keys[b, 2])
        for zv in range(resolution):
            zw = np.float32(zb * resolution + zv) * scale
            for yv in range(resolution):
                yw = np.float32(yb * resolution + yv) * scale
                for xv in range(resolution):
                    xw = np.float32(xb * resolution + xv) * scale
                    xc = xw * e[0, 0] + yw * e[0, 1] + zw * e[0, 2] + e[0, 3]
                    yc = xw * e[1, 0] + yw * e[1, 1] + zw * e[1, 2] + e[1, 3]
                    zc = xw * e[2, 0] + yw * e[2, 1] + zw * e[2, 2] + e[2, 3]
                    inv_z = one / zc
                    zc_row[xv] = zc
                    u_row[xv] = fx * xc * inv_z + cx
                    v_row[xv] = fy * yc * inv_z + cy
                for xv in range(resolution):
                    zc, u, v = zc_row[xv], u_row[xv], v_row[xv]
                    # Not finite where zc is 0, so out of the image, as in Open3D.
                    if not (v >= zero and u >= zero and v <= last_row and u <= last_column):
                        continue
                    ui, vi = int(u), int(v)
                    d = depth[vi, ui]
                    sdf = d - zc
                    if d <= zero or d > far or zc <= zero or sdf < -sdf_trunc:
                        continue
                    sdf = (sdf if sdf < sdf_trunc else sdf_trunc) / sdf_trunc
                    w = weight[b, zv, yv, xv]
                    inv_wsum = one / (w + one)
                    tsdf[b, zv, yv, xv] = (w * tsdf[b, zv, yv, xv] + sdf) * inv_wsum
                    vc, uc = colour_pixel[vi, ui, 0], colour_pixel[vi, ui, 1]
                    if vc >= 0:
                        for c in range(3):
                            color[b, zv, yv, xv, c] = (w * color[b, zv, yv, xv, c]
                                                       + image[vc, uc, c] * multiplier) * inv_wsum
                    weight[b, zv, yv, xv] = w + one
