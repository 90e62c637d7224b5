"""`colmar bench splat`: forward+backward time of the CPU 3DGS rasterizer beside the dense reference.

The scene is seeded: `--gaussians` anisotropic Gaussians spread over the frustum of one
pinhole camera (2-6 m deep, 0.5-5 cm scales, opacities 0.05-0.95), rendered "RGB+ED"; the loss
is a fixed random weighting of colours, expected depth and alpha, so every input gets a gradient.
The dense reference runs once on the same scene, tile by tile: every pixel of a 16x16 tile
against every Gaussian whose bounding box overlaps the tile (exact; the full 20k x 12k dense
product would take many minutes on two cores).
"""

from __future__ import annotations

import math
import time

import numpy as np

from colmar.app.bench.common import limit_threads, machine_description, median_ms, report


def benchmark_scene(n: int, width: int, height: int, seed: int = 0, dtype=None):
    """(means, quats, scales, opacities, colors, viewmats, Ks) as torch tensors (float32 default)."""
    import torch

    dtype = dtype or torch.float32
    g = torch.Generator().manual_seed(seed)
    focal = 0.9 * width
    z = 2.0 + 4.0 * torch.rand(n, generator=g, dtype=torch.float64)
    u = (torch.rand(n, generator=g, dtype=torch.float64) * 1.2 - 0.1) * width
    v = (torch.rand(n, generator=g, dtype=torch.float64) * 1.2 - 0.1) * height
    means = torch.stack([(u - width / 2) / focal * z, (v - height / 2) / focal * z, z], dim=-1)
    quats = torch.randn(n, 4, generator=g, dtype=torch.float64)
    scales = torch.exp(torch.empty(n, 3, dtype=torch.float64).uniform_(math.log(0.005), math.log(0.05), generator=g))
    opacities = torch.empty(n, dtype=torch.float64).uniform_(0.05, 0.95, generator=g)
    colors = torch.rand(n, 3, generator=g, dtype=torch.float64)
    viewmats = torch.eye(4, dtype=torch.float64)[None]
    Ks = torch.tensor([[focal, 0.0, width / 2], [0.0, focal, height / 2], [0.0, 0.0, 1.0]], dtype=torch.float64)[None]
    return tuple(t.to(dtype) for t in (means, quats, scales, opacities, colors, viewmats, Ks))


def run_splat_benchmark(args) -> int:
    threads = getattr(args, "threads", 2)
    limit_threads(threads)
    import torch

    from colmar.splat import rasterization, rasterize_dense_reference

    torch.set_num_threads(threads)
    n, width, height = getattr(args, "gaussians", 20000), getattr(args, "width", 128), getattr(args, "height", 96)
    scene = benchmark_scene(n, width, height)
    leaves = [t.clone().requires_grad_(True) for t in scene[:5]]
    weights = torch.randn(1, height, width, 4, generator=torch.Generator().manual_seed(1))

    def step(render_fn):
        for leaf in leaves:
            leaf.grad = None
        colors, alphas, info = render_fn(*leaves, scene[5], scene[6], width, height, render_mode="RGB+ED")
        loss = (colors * weights).sum() + alphas.sum()
        loss.backward()
        return colors.detach(), alphas.detach(), [leaf.grad.clone() for leaf in leaves], info

    def forward_only():
        with torch.no_grad():
            rasterization(*leaves, scene[5], scene[6], width, height, render_mode="RGB+ED")

    def cpu_step():
        return step(lambda *a, **k: rasterization(*a, backend="cpu", **k))

    for _ in range(2):  # warm-up (allocator, first-call dispatch)
        cpu_step()
    repeats = 9
    fwd_bwd_ms = median_ms(cpu_step, repeats)
    fwd_ms = median_ms(forward_only, repeats)
    cpu_time_samples = []
    for _ in range(repeats):
        start = time.process_time()
        cpu_step()
        cpu_time_samples.append(1000.0 * (time.process_time() - start))
    colors, alphas, grads, info = cpu_step()

    start = time.perf_counter()
    ref_colors, ref_alphas, ref_grads, _ = step(lambda *a, **k: rasterize_dense_reference(*a, cull_to_tiles=True, **k))
    reference_ms = 1000.0 * (time.perf_counter() - start)

    max_abs_diff = float(max((colors[..., :3] - ref_colors[..., :3]).abs().max(), (alphas - ref_alphas).abs().max()))
    covered = ref_alphas[..., 0] > 0.5
    depth_diff = float((colors[..., 3] - ref_colors[..., 3])[covered].abs().max()) if covered.any() else 0.0
    grad_rel = {name: float((g - r).abs().max() / r.abs().max().clamp(min=1e-12))
                for name, g, r in zip(("means", "quats", "scales", "opacities", "colors"), grads, ref_grads)}
    payload = {
        "cpu_fwd_bwd_ms": round(fwd_bwd_ms, 3), "cpu_fwd_ms": round(fwd_ms, 3),
        "cpu_fwd_bwd_process_time_ms": round(float(np.median(cpu_time_samples)), 3),
        "reference_fwd_bwd_ms": round(reference_ms, 1), "speedup_vs_reference": round(reference_ms / fwd_bwd_ms, 1),
        "max_abs_diff": max_abs_diff, "max_abs_diff_expected_depth_m": depth_diff,
        "max_grad_rel_diff": max(grad_rel.values()), "grad_rel_diff": grad_rel,
        "gaussians": n, "visible_gaussians": int((info["radii"] > 0).all(-1).sum()), "pairs": info["n_pairs"],
        "width": width, "height": height, "threads": threads, "dtype": "float32", "repeats": repeats,
        **machine_description(),
    }
    rows = [("cpu fwd+bwd", f"{fwd_bwd_ms:9.2f} ms (median of {repeats}; process time {payload['cpu_fwd_bwd_process_time_ms']:.2f} ms)"),
            ("cpu fwd", f"{fwd_ms:9.2f} ms"),
            ("reference fwd+bwd", f"{reference_ms:9.1f} ms (dense per 16x16 tile, one run)"),
            ("max |cpu - ref|", f"{max_abs_diff:.3g} (RGB, alpha); {depth_diff:.3g} m expected depth"),
            ("max grad rel diff", f"{payload['max_grad_rel_diff']:.3g}"),
            ("setting", f"{n} Gaussians ({payload['visible_gaussians']} visible, {payload['pairs']} pairs), "
                        f"{width}x{height}, float32, {threads} thread(s)")]
    report("splat rasterizer benchmark (CPU backend)", rows, payload, getattr(args, "json", False))
    return 0
