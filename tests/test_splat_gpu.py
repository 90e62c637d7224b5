"""The gsplat (CUDA) backend against the CPU rasterizer: same images, and a fit within 0.5 dB.

Skipped without CUDA. gsplat compiles its kernels on first use (minutes); deploy/gpu_check.sh
builds them ahead and runs this file. $COLMAR_GPU_EPISODE names a saved episode to fit (the
device bundle's living-room episode, deploy/gpu_bundle.sh); without it one is made here.
"""

import os

import pytest
import torch

from colmar.app.bench.splat import benchmark_scene
from colmar.splat import rasterization

pytestmark = pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA (gsplat's kernels)")
W, H = 128, 96


def test_gsplat_renders_what_the_cpu_rasterizer_renders():
    scene = benchmark_scene(5000, W, H, seed=1, dtype=torch.float32)
    # Keep alpha below both clamps (CPU 0.99, gsplat's kernel 0.999) so the two must agree exactly.
    means, quats, scales, opacities, colors, viewmats, Ks = scene
    opacities = opacities.clamp_max(0.9)
    with torch.no_grad():
        cpu, cpu_alpha, _ = rasterization(means, quats, scales, opacities, colors, viewmats, Ks, W, H,
                                          render_mode="RGB+ED", backend="cpu")
        moved = [t.cuda() for t in (means, quats, scales, opacities, colors, viewmats, Ks)]
        gpu, gpu_alpha, info = rasterization(*moved, W, H, render_mode="RGB+ED", backend="gsplat")
    assert (gpu[..., :3].cpu() - cpu[..., :3]).abs().max() < 2e-3
    assert (gpu_alpha.cpu() - cpu_alpha).abs().max() < 2e-3
    # expected depth (D / alpha) where the pixel is mostly covered; relative, as depths are metres
    covered = cpu_alpha[..., 0] > 0.5
    depth_error = (gpu[..., 3].cpu() - cpu[..., 3]).abs() / cpu[..., 3].abs().clamp_min(1e-3)
    assert covered.any() and depth_error[covered].max() < 1e-2
    assert "means2d" in info and info["width"] == W


def test_fit_on_gsplat_is_within_half_a_db_of_the_cpu_fit(tmp_path):
    from colmar.splat.reconstruct import reconstruct_episode

    episode = os.environ.get("COLMAR_GPU_EPISODE")
    if not episode:
        from colmar.env import EnvConfig
        from colmar.rollout import run_episode
        from colmar.scenes.spec import parse_scene_specs

        episode = tmp_path / "episode"
        run_episode("frontier", parse_scene_specs("procedural:1:rooms=1"), EnvConfig(num_agents=2, budget=30), 0,
                    save_episode=episode)
    cpu = reconstruct_episode(episode, tmp_path / "cpu", backend="cpu", iterations=300)
    gpu = reconstruct_episode(episode, tmp_path / "gpu", backend="gsplat", iterations=300)
    assert abs(gpu["psnr"] - cpu["psnr"]) < 0.5, (cpu, gpu)
