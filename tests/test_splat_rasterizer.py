"""CPU 3DGS rasterizer: against the dense reference, finite differences, analytic cases,
culling and clamping rules, and gsplat's DefaultStrategy driven by its info dict."""

from __future__ import annotations

import math

import pytest
import torch

from colmar.app.bench.splat import benchmark_scene
from colmar.splat import rasterization, rasterize_dense_reference
from colmar.splat.rasterizer import ALPHA_MAX, project_gaussians

W, H = 64, 48


def _camera(width=W, height=H, focal=None, dtype=torch.float64):
    focal = focal or 0.9 * width
    K = torch.tensor([[focal, 0.0, width / 2], [0.0, focal, height / 2], [0.0, 0.0, 1.0]], dtype=dtype)[None]
    return torch.eye(4, dtype=dtype)[None], K


def _render(scene, width=W, height=H, fn=rasterization, **kwargs):
    return fn(*scene[:5], scene[5], scene[6], width, height, **kwargs)


@pytest.fixture(scope="module")
def scene64():
    return benchmark_scene(2000, W, H, seed=3, dtype=torch.float64)


def test_forward_matches_dense_reference_float64(scene64):
    with torch.no_grad():
        colors, alphas, info = _render(scene64, render_mode="RGB+ED")
        ref_colors, ref_alphas, _ = _render(scene64, fn=rasterize_dense_reference, render_mode="RGB+ED")
    assert info["backend"] == "cpu" and info["n_pairs"] > 10000
    assert colors.shape == (1, H, W, 4) and alphas.shape == (1, H, W, 1)
    assert 0.3 < alphas.mean() < 0.99  # partly covered, partly saturated
    assert (colors[..., :3] - ref_colors[..., :3]).abs().max() < 1e-9
    assert (alphas - ref_alphas).abs().max() < 1e-9
    covered = ref_alphas[..., 0] > 1e-3
    assert (colors[..., 3] - ref_colors[..., 3])[covered].abs().max() < 1e-7  # metres


def test_forward_matches_dense_reference_float32(scene64):
    scene = tuple(t.float() for t in scene64)
    with torch.no_grad():
        colors, alphas, _ = _render(scene, render_mode="RGB")
        ref_colors, ref_alphas, _ = _render(scene, fn=rasterize_dense_reference, render_mode="RGB")
    assert (colors - ref_colors).abs().max() < 1e-4
    assert (alphas - ref_alphas).abs().max() < 1e-4


def test_gradients_match_dense_reference():
    scene = benchmark_scene(300, 32, 24, seed=5, dtype=torch.float64)
    weights = torch.randn(1, 24, 32, 4, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    backgrounds = torch.tensor([[0.2, 0.5, 0.7]], dtype=torch.float64)
    grads = []
    for fn in (rasterization, rasterize_dense_reference):
        leaves = [t.clone().requires_grad_(True) for t in scene[:5]]
        colors, alphas, _ = fn(*leaves, scene[5], scene[6], 32, 24, render_mode="RGB+ED", backgrounds=backgrounds)
        ((colors * weights).sum() + (alphas ** 2).sum()).backward()
        grads.append([leaf.grad for leaf in leaves])
    for name, g, r in zip(("means", "quats", "scales", "opacities", "colors"), *grads):
        assert torch.isfinite(g).all(), name
        assert (g - r).abs().max() <= 1e-8 * r.abs().max().clamp(min=1.0), name


def test_gradients_match_finite_differences():
    gen = torch.Generator().manual_seed(2)
    n, width, height = 6, 12, 10
    viewmats, Ks = _camera(width, height, focal=12.0)
    means = torch.stack([torch.rand(n, generator=gen, dtype=torch.float64) * 1.6 - 0.8,
                         torch.rand(n, generator=gen, dtype=torch.float64) * 1.2 - 0.6,
                         2.0 + torch.rand(n, generator=gen, dtype=torch.float64)], dim=-1)
    quats = torch.randn(n, 4, generator=gen, dtype=torch.float64)
    scales = 0.1 + 0.2 * torch.rand(n, 3, generator=gen, dtype=torch.float64)
    opacities = 0.3 + 0.6 * torch.rand(n, generator=gen, dtype=torch.float64)
    colors = torch.rand(n, 3, generator=gen, dtype=torch.float64)
    inputs = tuple(t.requires_grad_(True) for t in (means, quats, scales, opacities, colors))

    w_out = torch.randn(1, height, width, 4, generator=gen, dtype=torch.float64)
    w_alpha = torch.randn(1, height, width, 1, generator=gen, dtype=torch.float64)

    def render(*args):
        out, alphas, _ = rasterization(*args, viewmats, Ks, width, height, render_mode="RGB+ED")
        return (out * w_out).sum() + (alphas * w_alpha).sum()

    assert torch.autograd.gradcheck(render, inputs, eps=1e-6, atol=1e-5, rtol=1e-4)


def test_isotropic_gaussian_peaks_at_its_projection():
    viewmats, Ks = _camera()
    f, z, u, v = Ks[0, 0, 0].item(), 4.0, 20.5, 15.5  # pixel (20, 15)'s centre
    means = torch.tensor([[(u - W / 2) / f * z, (v - H / 2) / f * z, z]], dtype=torch.float64)
    scale = 0.05
    colors, alphas, info = rasterization(means, torch.tensor([[1.0, 0, 0, 0]], dtype=torch.float64),
                                         torch.full((1, 3), scale, dtype=torch.float64),
                                         torch.tensor([0.8], dtype=torch.float64),
                                         torch.tensor([[1.0, 0.5, 0.25]], dtype=torch.float64), viewmats, Ks, W, H,
                                         render_mode="RGB+ED")
    a = alphas[0, ..., 0]
    assert divmod(int(a.argmax()), W) == (15, 20)
    assert a[15, 20] == pytest.approx(0.8, abs=1e-12)
    assert torch.allclose(colors[0, 15, 20, :3], 0.8 * torch.tensor([1.0, 0.5, 0.25], dtype=torch.float64))
    assert colors[0, 15, 20, 3] == pytest.approx(z)
    # analytic EWA covariance of an isotropic Gaussian: s^2 J J^T + eps2d I, J = f/z [[1, 0, -x/z], [0, 1, -y/z]]
    x, y = means[0, 0].item() / z, means[0, 1].item() / z
    jj = torch.tensor([[1 + x * x, x * y], [x * y, 1 + y * y]], dtype=torch.float64)
    cov = (scale * f / z) ** 2 * jj + 0.3 * torch.eye(2, dtype=torch.float64)
    conic = torch.linalg.inv(cov)

    def expected(dx, dy):
        d = torch.tensor([dx, dy], dtype=torch.float64)
        return 0.8 * math.exp(-0.5 * float(d @ conic @ d))

    for dx, dy in ((2, 0), (-2, 0), (0, -2), (1, 1), (-1, 2)):
        assert a[15 + dy, 20 + dx].item() == pytest.approx(expected(dx, dy), rel=1e-9)
    assert expected(3, 0) < 1 / 255 and a[15, 23] == 0.0  # skipped below alpha 1/255
    assert torch.allclose(info["means2d"][0, 0], torch.tensor([u, v], dtype=torch.float64))
    extend = math.sqrt(2 * math.log(0.8 * 255))
    radii = [math.ceil(extend * math.sqrt(cov[0, 0].item())), math.ceil(extend * math.sqrt(cov[1, 1].item()))]
    assert info["radii"].dtype == torch.int32 and info["radii"][0, 0].tolist() == radii


def _single(z, x=0.0, opacity=0.9, scale=0.1):
    return (torch.tensor([[x, 0.0, z]]), torch.tensor([[1.0, 0, 0, 0]]), torch.full((1, 3), scale),
            torch.tensor([opacity]), torch.ones(1, 3))


@pytest.mark.parametrize("z, visible", [(-2.0, False), (0.005, False), (0.5, True), (2.0, True)])
def test_culling_behind_camera_and_near_plane(z, visible):
    viewmats, Ks = _camera(dtype=torch.float32)
    colors, alphas, info = rasterization(*_single(z, scale=0.01), viewmats, Ks, W, H, near_plane=0.01)
    assert bool((info["radii"] > 0).all()) == visible
    assert (alphas.max() > 0) == visible
    _, alphas_far, info_far = rasterization(*_single(z, scale=0.01), viewmats, Ks, W, H, far_plane=0.4)
    assert not (info_far["radii"] > 0).any() and alphas_far.max() == 0


def test_off_screen_gaussian_is_culled():
    viewmats, Ks = _camera(dtype=torch.float32)
    _, alphas, info = rasterization(*_single(2.0, x=10.0, scale=0.01), viewmats, Ks, W, H)
    assert not (info["radii"] > 0).any() and alphas.max() == 0


def test_alpha_clamp_and_transmittance_stop():
    viewmats, Ks = _camera(dtype=torch.float64)

    def stack(opacities):
        count = len(opacities)
        f = Ks[0, 0, 0].item()  # on the ray of pixel (W/2, H/2)'s centre, so sigma = 0 there
        means = torch.tensor([[0.5 / f * z, 0.5 / f * z, z] for z in (2.0 + 0.1 * i for i in range(count))],
                             dtype=torch.float64)
        colors = torch.tensor([[1.0, 0.0, 0.0]] + [[0.0, 1.0, 0.0]] * (count - 1), dtype=torch.float64)
        return rasterization(means, torch.tensor([[1.0, 0, 0, 0]] * count, dtype=torch.float64),
                             torch.full((count, 3), 0.3, dtype=torch.float64),
                             torch.tensor(opacities, dtype=torch.float64), colors, viewmats, Ks, W, H)

    centre = (H // 2, W // 2)
    colors, alphas, _ = stack([1.0])
    assert alphas.max() == pytest.approx(ALPHA_MAX, abs=1e-12)
    assert colors[0][centre].tolist() == pytest.approx([ALPHA_MAX, 0.0, 0.0], abs=1e-12)
    # T = 0.01, then 2e-4 (kept), then 2e-6 <= 1e-4: the third layer is skipped, as gsplat stops
    colors, alphas, _ = stack([1.0, 0.98, 1.0])
    assert alphas[0][centre].item() == pytest.approx(1 - 2e-4, abs=1e-12)
    assert colors[0][centre].tolist() == pytest.approx([0.99, 0.01 * 0.98, 0.0], abs=1e-12)
    # alpha 0.95 per layer: T = 0.05, 0.0025, 1.25e-4, then 6.25e-6 -> the fourth is skipped
    colors, alphas, _ = stack([0.95] * 5)
    assert alphas[0][centre].item() == pytest.approx(1 - 0.05 ** 3, abs=1e-12)


def test_render_modes_and_backgrounds(scene64):
    scene = benchmark_scene(300, 32, 24, seed=1)
    rgb, alphas, _ = _render(scene, 32, 24, render_mode="RGB")
    depth, _, _ = _render(scene, 32, 24, render_mode="D")
    expected, _, _ = _render(scene, 32, 24, render_mode="ED")
    both, _, _ = _render(scene, 32, 24, render_mode="RGB+ED")
    assert torch.allclose(both[..., :3], rgb) and torch.allclose(both[..., 3:], expected)
    assert torch.allclose(expected, depth / alphas.clamp(min=1e-10))
    background = torch.tensor([[0.1, 0.2, 0.3]])
    with_bg, _, _ = _render(scene, 32, 24, render_mode="RGB", backgrounds=background)
    assert torch.allclose(with_bg, rgb + background[:, None, None, :] * (1 - alphas))


def test_spherical_harmonics_degree_zero_matches_plain_colors():
    scene = benchmark_scene(300, 32, 24, seed=4)
    c0 = 0.28209479177387814
    sh = torch.zeros(300, 4, 3)
    sh[:, 0, :] = (scene[4] - 0.5) / c0
    plain, _, _ = _render(scene, 32, 24)
    from_sh, _, _ = rasterization(*scene[:4], sh, scene[5], scene[6], 32, 24, sh_degree=0)
    assert torch.allclose(plain, from_sh, atol=1e-6)
    rasterization(*scene[:4], sh, scene[5], scene[6], 32, 24, sh_degree=1)  # degree 1 runs on CPU


def test_culled_gaussians_are_zero_in_info_and_get_no_gradient():
    scene = benchmark_scene(400, 32, 24, seed=8, dtype=torch.float64)
    means = scene[0].clone()
    means[::2, 2] *= -1.0  # every other Gaussian behind the camera
    leaves = [t.clone().requires_grad_(True) for t in (means,) + scene[1:5]]
    colors, alphas, info = rasterization(*leaves, scene[5], scene[6], 32, 24, render_mode="RGB+ED")
    (colors.sum() + alphas.sum()).backward()
    assert info["radii"].shape == (1, 400, 2) and not (info["radii"][0, ::2] > 0).any()
    assert (info["means2d"][0, ::2] == 0).all() and (info["means2d"].grad[0, ::2] == 0).all()
    assert all((leaf.grad[::2] == 0).all() for leaf in leaves) and leaves[0].grad[1::2].abs().sum() > 0
    front, front_alphas, _ = rasterization(*(t[1::2] for t in leaves), scene[5], scene[6], 32, 24,
                                           render_mode="RGB+ED")
    assert torch.equal(colors, front) and torch.equal(alphas, front_alphas)


def test_multiple_cameras_render_independently():
    scene = benchmark_scene(500, 32, 24, seed=6)
    shifted = scene[5].clone()
    shifted[0, 0, 3] = 0.05
    viewmats, Ks = torch.cat([scene[5], shifted]), torch.cat([scene[6], scene[6]])
    both, alphas, info = rasterization(*scene[:5], viewmats, Ks, 32, 24)
    first, _, _ = rasterization(*scene[:5], scene[5], scene[6], 32, 24)
    second, _, _ = rasterization(*scene[:5], shifted, scene[6], 32, 24)
    assert info["n_cameras"] == 2 and info["means2d"].shape == (2, 500, 2) and info["radii"].shape == (2, 500, 2)
    assert torch.allclose(both[0], first[0]) and torch.allclose(both[1], second[0])


def test_default_strategy_runs_on_cpu_info():
    from gsplat.strategy import DefaultStrategy

    means, quats, scales, opacities, colors, viewmats, Ks = benchmark_scene(3000, 48, 36, seed=7)
    params = torch.nn.ParameterDict({
        "means": means, "quats": quats, "scales": torch.log(scales), "opacities": torch.logit(opacities),
        "colors": torch.logit(colors.clamp(0.02, 0.98))})
    optimizers = {name: torch.optim.Adam([p], lr=1e-3) for name, p in params.items()}
    strategy = DefaultStrategy(refine_start_iter=2, refine_every=3, reset_every=1000, grow_grad2d=1e-6,
                               prune_opa=0.01, verbose=False)
    strategy.check_sanity(params, optimizers)
    state = strategy.initialize_state(scene_scale=1.0)
    target = torch.rand(1, 36, 48, 3, generator=torch.Generator().manual_seed(0))
    counts = []
    for step in range(7):
        colors_out, _, info = rasterization(params["means"], params["quats"], torch.exp(params["scales"]),
                                            torch.sigmoid(params["opacities"]), torch.sigmoid(params["colors"]),
                                            viewmats, Ks, 48, 36)
        strategy.step_pre_backward(params, optimizers, state, step, info)
        loss = (colors_out - target).abs().mean()
        loss.backward()
        assert info["means2d"].grad is not None and info["means2d"].grad.abs().sum() > 0
        strategy.step_post_backward(params, optimizers, state, step, info, packed=False)
        for optimizer in optimizers.values():
            optimizer.step()
            optimizer.zero_grad(set_to_none=True)
        counts.append(len(params["means"]))
    assert counts[-1] != counts[0]  # densification happened through the CPU info
    assert all(len(p) == counts[-1] for p in params.values())


def test_backend_selection():
    scene = benchmark_scene(50, 16, 12)
    _, _, info = rasterization(*scene, 16, 12, backend="auto")
    assert info["backend"] == "cpu"
    with pytest.raises(ValueError, match="unknown backend 'vulkan'"):
        rasterization(*scene, 16, 12, backend="vulkan")
    with pytest.raises(ValueError, match="backend 'gsplat' needs CUDA tensors"):  # not gsplat's own AttributeError
        rasterization(*scene, 16, 12, backend="gsplat")


@pytest.mark.parametrize("fn", [rasterization, rasterize_dense_reference])
def test_a_wrong_shape_is_one_error_naming_the_argument(fn):
    means, quats, scales, opacities, colors, viewmats, Ks = benchmark_scene(50, 16, 12)
    cases = [((means[:, :2], quats, scales, opacities, colors, viewmats, Ks), r"means: expected shape \(N, 3\)"),
             ((means, quats[:40], scales, opacities, colors, viewmats, Ks), r"quats: expected shape \(50, 4\)"),
             ((means, quats, scales, opacities[:, None], colors, viewmats, Ks), r"opacities: expected shape \(50,\)"),
             ((means, quats, scales, opacities, colors[:10], viewmats, Ks), r"colors: expected \(N, D\) or \(C, N, D\)"),
             ((means, quats, scales, opacities, colors, viewmats[0], Ks), r"viewmats: expected shape \(C, 4, 4\)"),
             ((means, quats, scales, opacities, colors, viewmats, Ks.repeat(2, 1, 1)), r"Ks: expected shape \(1, 3, 3\)")]
    for arguments, message in cases:
        with pytest.raises(ValueError, match=message):
            fn(*arguments, 16, 12)
    with pytest.raises(ValueError, match="sh_degree 1 needs K >= 4"):
        fn(means, quats, scales, opacities, colors[:, None, :], viewmats, Ks, 16, 12, sh_degree=1)


def test_tile_culled_reference_equals_dense_reference():
    scene = benchmark_scene(300, 40, 30, seed=8, dtype=torch.float64)
    with torch.no_grad():
        dense, dense_alpha, _ = _render(scene, 40, 30, fn=rasterize_dense_reference, render_mode="RGB+ED")
        tiled, tiled_alpha, _ = _render(scene, 40, 30, fn=rasterize_dense_reference, render_mode="RGB+ED",
                                        cull_to_tiles=True)
    assert (dense - tiled).abs().max() < 1e-12 and (dense_alpha - tiled_alpha).abs().max() < 1e-12


def _look_at(eye, target):
    """World->camera (OpenCV: x right, y down, z forward) of a camera at `eye` looking at `target`."""
    eye, target = torch.tensor(eye, dtype=torch.float64), torch.tensor(target, dtype=torch.float64)
    forward = torch.nn.functional.normalize(target - eye, dim=0)
    right = torch.nn.functional.normalize(torch.linalg.cross(forward, torch.tensor([0.0, -1.0, 0.0],
                                                                                     dtype=torch.float64)), dim=0)
    down = torch.linalg.cross(forward, right)
    rotation = torch.stack([right, down, forward])
    viewmat = torch.eye(4, dtype=torch.float64)
    viewmat[:3, :3], viewmat[:3, 3] = rotation, -rotation @ eye
    return viewmat


def test_projection_equals_gsplats_own_torch_reference():
    """The projection the CPU backend composites is gsplat's (its pure-torch `_fully_fused_projection`,
    which mirrors the CUDA kernel the gsplat backend runs): means2d, conics, depths and radii, with
    Gaussians behind the cameras, inside the near plane, off screen and far off axis (where the
    Jacobian's 1.3x field-of-view clamp acts). Opacity 1 makes our opacity-aware extent gsplat's 3.33."""
    from gsplat.cuda._torch_impl import _fully_fused_projection, _quat_scale_to_covar_preci

    g = torch.Generator().manual_seed(11)
    n, width, height = 600, 64, 48
    means = (torch.rand(n, 3, generator=g, dtype=torch.float64) - 0.5) * torch.tensor([12.0, 8.0, 12.0],
                                                                                       dtype=torch.float64)
    quats = torch.randn(n, 4, generator=g, dtype=torch.float64)
    scales = torch.exp(torch.empty(n, 3, dtype=torch.float64).uniform_(math.log(0.01), math.log(0.5), generator=g))
    opacities = torch.ones(n, dtype=torch.float64)
    viewmats = torch.stack([torch.eye(4, dtype=torch.float64), _look_at([1.0, -0.5, -3.0], [0.0, 0.0, 1.0]),
                            _look_at([-2.0, 0.3, 2.0], [3.0, 0.0, -1.0])])
    Ks = torch.tensor([[[50.0, 0.0, 32.0], [0.0, 52.0, 23.0], [0.0, 0.0, 1.0]]], dtype=torch.float64).repeat(3, 1, 1)
    Ks[2, 0, 2] = 30.5  # an off-centre principal point: the clamp limits differ left and right
    near, far, eps2d = 0.2, 7.0, 0.3

    ours = project_gaussians(means, quats, scales, opacities, viewmats, Ks, width, height, eps2d, near, far)
    covars, _ = _quat_scale_to_covar_preci(quats, scales, compute_preci=False)
    radii, means2d, depths, conics, _ = _fully_fused_projection(means, covars, viewmats, Ks, width, height,
                                                                 eps2d=eps2d, near_plane=near, far_plane=far)
    kept = (radii > 0).all(-1)
    culled_reasons = (depths <= near) | (depths >= far)
    beyond_clamp = (means2d[..., 0] - Ks[:, None, 0, 2]).abs() > 1.3 * Ks[:, None, 0, 2]
    # every case occurs: kept, culled by depth, and kept with its Jacobian clamped
    assert 0.1 * kept.numel() < kept.sum() < 0.9 * kept.numel() and culled_reasons.any()
    assert (kept & beyond_clamp).any()
    assert torch.equal(ours["radii"], radii.to(torch.int32))
    assert torch.allclose(ours["depths"], depths, rtol=0, atol=1e-12)
    assert torch.allclose(ours["means2d"][kept], means2d[kept], rtol=1e-12, atol=1e-9)
    assert torch.allclose(ours["conics"][kept], conics[kept], rtol=1e-9, atol=1e-12)
