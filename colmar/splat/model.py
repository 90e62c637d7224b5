"""Gaussian-splat parameters in gsplat's layout, initialised from a coloured point cloud.

`params` is an `nn.ParameterDict` like gsplat's simple_trainer, all raw (pre-activation):

- ``means``     (N, 3)     world positions, metres
- ``scales``    (N, 3)     log standard deviations (activate with exp)
- ``quats``     (N, 4)     rotations, wxyz, unnormalised (gsplat normalises)
- ``opacities`` (N,)       logits (activate with sigmoid)
- ``sh0``       (N, 1, 3)  degree-0 SH coefficients, ``(rgb - 0.5) / C0``
- ``shN``       (N, K, 3)  higher SH bands, K = (sh_degree + 1)^2 - 1 (15 for degree 3)
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.spatial import cKDTree

from colmar.geometry import PinholeCamera, backproject
from colmar.splat.views import ViewSet

SH_C0 = 0.28209479177387814


def rgb_to_sh(rgb):
    return (rgb - 0.5) / SH_C0


def sh_to_rgb(sh):
    return sh * SH_C0 + 0.5


def num_sh_bases(degree: int) -> int:
    return (degree + 1) ** 2


def voxel_downsample(points: np.ndarray, colors: np.ndarray, voxel: float) -> tuple[np.ndarray, np.ndarray]:
    """Mean point and colour of each occupied `voxel`-sized cell (numpy voxel hash), in cell order."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    colors = np.asarray(colors, dtype=np.float64).reshape(-1, 3)
    if len(points) == 0 or voxel <= 0:
        return points, colors
    keys = np.floor(points / voxel).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    sums = np.zeros((len(counts), 6))
    np.add.at(sums, inverse, np.hstack([points, colors]))
    means = sums / counts[:, None]
    return means[:, :3], means[:, 3:]


def points_from_views(views: ViewSet, max_points: int = 400_000, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Back-projected points (M, 3) of RGB-D views and their colours (M, 3) in [0, 1]."""
    all_points, all_colors = [], []
    for rgb, depth, extrinsic in zip(views.rgb, views.depth, views.viewmats):
        all_points.append(backproject(depth, views.camera, extrinsic))
        all_colors.append(rgb[depth > 0].astype(np.float64) / 255.0)
    if not all_points:
        return np.zeros((0, 3)), np.zeros((0, 3))
    points, colors = np.concatenate(all_points), np.concatenate(all_colors)
    if len(points) > max_points:
        keep = np.sort(np.random.default_rng(seed).choice(len(points), max_points, replace=False))
        points, colors = points[keep], colors[keep]
    return points, colors


def init_params(points: np.ndarray, colors: np.ndarray, voxel: float = 0.1, max_count: int = 25_000,
                sh_degree: int = 3, init_opacity: float = 0.1, init_scale: float = 1.0, seed: int = 0,
                dtype=torch.float32) -> torch.nn.ParameterDict:
    """Gaussians at the `voxel`-downsampled cloud (at most `max_count`, seeded subsample).

    Scales: RMS distance to the 3 nearest neighbours (as gsplat's simple_trainer), isotropic.
    Colours in [0, 1] (uint8 is scaled); opacity logit(init_opacity); quats random (seeded).
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    colors = np.asarray(colors)
    colors = colors.astype(np.float64) / 255.0 if colors.dtype == np.uint8 else colors.astype(np.float64)
    colors = np.clip(colors.reshape(-1, 3), 0.0, 1.0)
    if len(points) == 0:
        raise ValueError("cannot initialise Gaussians from an empty point cloud")
    points, colors = voxel_downsample(points, colors, voxel)
    rng = np.random.default_rng(seed)
    if len(points) > max_count:
        keep = np.sort(rng.choice(len(points), max_count, replace=False))
        points, colors = points[keep], colors[keep]
    n = len(points)
    if n >= 2:
        k = min(4, n)
        distances, _ = cKDTree(points).query(points, k=k)
        dist = np.sqrt(np.mean(distances[:, 1:] ** 2, axis=1))
    else:
        dist = np.full(n, voxel if voxel > 0 else 0.01)
    floor = max(1e-3, 0.05 * voxel)
    dist = np.maximum(dist, floor) * init_scale
    scales = np.log(np.repeat(dist[:, None], 3, axis=1))
    quats = rng.random((n, 4)) - 0.5
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    opacity_logit = float(np.log(init_opacity / (1.0 - init_opacity)))
    sh0 = rgb_to_sh(colors)[:, None, :]
    shN = np.zeros((n, num_sh_bases(sh_degree) - 1, 3))

    def param(array):
        return torch.nn.Parameter(torch.tensor(np.asarray(array), dtype=dtype).contiguous())

    return torch.nn.ParameterDict({
        "means": param(points),
        "scales": param(scales),
        "quats": param(quats),
        "opacities": param(np.full(n, opacity_logit)),
        "sh0": param(sh0),
        "shN": param(shN),
    })


def params_sh_degree(params) -> int:
    """SH degree that the coefficient count of `params` supports."""
    bases = 1 + (params["shN"].shape[1] if "shN" in params else 0)
    return int(round(np.sqrt(bases))) - 1


def activated(params) -> dict[str, torch.Tensor]:
    """Rasterizer inputs: means, normalised quats, exp scales, sigmoid opacities, SH (N, K, 3)."""
    quats = params["quats"]
    colors = params["sh0"] if "shN" not in params or params["shN"].shape[1] == 0 else \
        torch.cat([params["sh0"], params["shN"]], dim=1)
    return {
        "means": params["means"],
        "quats": quats / quats.norm(dim=-1, keepdim=True).clamp_min(1e-12),
        "scales": torch.exp(params["scales"]),
        "opacities": torch.sigmoid(params["opacities"]),
        "colors": colors,
    }


def camera_intrinsics(camera: PinholeCamera, dtype=torch.float32) -> torch.Tensor:
    return torch.as_tensor(camera.intrinsic, dtype=dtype)
