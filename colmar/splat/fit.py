"""Fit 3D Gaussians to RGB-D views, render them, and score held-out views.

gsplat style, small and functional:

- `fit_gaussians(views, init_points, init_colors, config)` -> (params, stats)
- `render_gaussians(params, extrinsics, camera)` -> (rgb (C,H,W,3) in [0,1], depth (C,H,W), alpha (C,H,W))
- `evaluate_views(params, views)` -> (dict(psnr, psnr_observed, ssim, lpips, depth_l1_cm), rendered rgb)

Views come as one `colmar.splat.views.ViewSet` (rgb (V,H,W,3) uint8, depth (V,H,W), viewmats (V,4,4), camera).
Loss: (1 - λ) L1 + λ (1 - SSIM) with λ = 0.2, plus `depth_weight` x L1 of the expected
depth on valid GT pixels (metres). Adam per parameter (means x scene_scale, decayed 100x
over the run), densify/prune by gsplat's DefaultStrategy (pure torch), a hard cap on the
Gaussian count, SH degree raised every `sh_degree_interval` steps.

The defaults are tuned for the episodes' views (128x96, vertex colours) and a few thousand
steps, not gsplat's 30k steps at ~1000 px; measured on living-room (frontier, N=2) with
one ray per pixel, and eps2d re-checked once the views were box-filtered over 3x3 rays
(docs/bench/splat_fit.txt).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np
import torch
import torch.nn.functional as F

from colmar.config import option
from colmar.errors import ColmarError
from colmar.geometry import PinholeCamera, camera_center
from colmar.splat import metrics as splat_metrics
from colmar.splat.model import activated, init_params, params_sh_degree, points_from_views
from colmar.splat.views import ViewSet


@dataclass(frozen=True)
class SplatFitConfig:
    """The fit's settings (`colmar reconstruct EP --out OUT key=value` sets any of them, checked
    against these bounds); None derives a value from `iterations` or the scene (see `resolved`)."""

    iterations: int = option(3000, "optimisation steps", low=1)
    max_seconds: float | None = option(None, "stop early after this many seconds of fitting; the schedules "
                                             "stay those of `iterations` (None: run all)", low=0.0)
    # On the shared 2-core machine two threads take 78 ms a step with the other core idle but 414 ms
    # with another job on it (they wait on each other); one thread takes 98 / 105 ms.
    threads: int | None = option(1, "torch intra-op threads of a CPU fit (None: torch's setting)", low=1)
    batch_size: int = option(1, "views per step", low=1)
    ssim_lambda: float = option(0.2, "weight of (1 - SSIM) against L1 in the colour loss", low=0.0, high=1.0)
    # depth supervision keeps the Gaussians on the surfaces, which is what held-out views
    # need (0.2 -> 1.0: +0.3 dB on held-out views)
    depth_weight: float = option(1.0, "weight of the expected depth's L1 (m) on valid GT pixels", low=0.0)
    # The budget follows the surface the episode saw; a larger scene gets proportionally more. 400 per m^2
    # (51k for the living room's 127 m^2 seen by a frontier episode, N = 2, T = 100) over the 315 the
    # defaults were tuned at: held out +0.42 dB there, +0.10 bathroom, +0.27 2 rooms, -0.28 1 room.
    gaussians_per_m2: float = option(400.0, "Gaussian budget per m^2 of observed surface (the initial "
                                            "cloud's area, counted in 10 cm cells)", low=1e-3)
    max_gaussians: int = option(200_000, "hard cap on the Gaussian count: bounds memory and time", low=1)
    init_voxel: float = option(0.1, "voxel (m) the initial cloud is downsampled to (0: none)", low=0.0)
    init_max: int = option(100_000, "at most this many initial Gaussians (seeded subsample)", low=1)
    init_opacity: float = option(0.5, "initial opacity", low=0.001, high=0.999)
    # diffuse (vertex-coloured) scenes: view-dependent bands only fit noise, and cost time
    sh_degree: int = option(0, "spherical-harmonics degree of the colours", low=0, high=3)
    sh_degree_interval: int | None = option(None, "raise the SH degree every this many steps "
                                                  "(None: iterations // 10)", low=1)
    # gsplat's 0.3 px^2 blurs every Gaussian to >= 0.55 px, too soft for 128x96 views
    # (one ray per pixel: 0.3 -> 0.01 +1.7 dB held-out; box-filtered views: 0.1 / 0.3 cost 0.5 / 1.7 dB)
    eps2d: float = option(0.01, "px^2 added to every projected covariance (gsplat's eps2d)", low=0.0)
    seed: int = option(0, "seed of the initial subsample and rotations and the view order", low=0)
    # Learning rates. gsplat simple_trainer's rates are for 30k steps; in 3k, scales, opacities and colours
    # move faster here. Held out, gsplat's rates win 0.3-0.4 dB on the living room and one procedural room
    # but lose 1.8 dB on the bathroom (docs/results.md, session 22), so ours stay.
    lr_means: float = option(4e-4, "Adam rate of the means, times the scene scale", low=0.0)
    lr_means_final_factor: float = option(0.01, "the means' rate decays exponentially to this fraction",
                                          low=0.0, high=1.0)
    lr_scales: float = option(2e-2, "Adam rate of the log-scales", low=0.0)
    lr_quats: float = option(1e-3, "Adam rate of the rotations", low=0.0)
    lr_opacities: float = option(1e-1, "Adam rate of the opacity logits", low=0.0)
    lr_sh0: float = option(1.25e-2, "Adam rate of the degree-0 colours", low=0.0)
    lr_shN: float = option(1.25e-2 / 20, "Adam rate of the higher SH bands", low=0.0)
    scene_scale: float | None = option(None, "scene scale (m; None: from the cameras and the initial cloud)",
                                       low=1e-6)
    densify: bool = option(True, "grow and prune with gsplat's DefaultStrategy")
    refine_start_iter: int | None = option(None, "first refinement step (None: iterations // 10)", low=0)
    # iterations // 4 (gsplat: 2/3), but after the first refinement: the budget is reached by
    # then, and each later refinement (grow, then cut back to the budget) cost held-out PSNR
    # that the steps after it did not win back (3k steps: stop at 2000 / 1000 / 750 -> 20.5 /
    # 21.1 / 21.3 dB); 300 steps with one refinement instead of none: +0.5 dB
    refine_stop_iter: int | None = option(None, "no refinement after this step (None: derived)", low=0)
    refine_every: int = option(100, "steps between refinements", low=1)
    # gsplat 1.5.3 never resets opacities (its test `step % reset_every == 0 & step > 0` is always
    # false), so in effect this only starts the pruning of too-big Gaussians.
    reset_every: int | None = option(None, "gsplat's reset_every (None: iterations // 3)", low=1)
    # None: gsplat's 0.0002 at ~1000 px, scaled by (1000 / max(W, H)) ** 0.4: image-plane
    # gradients of a fixed scene grow at low resolution (measured on the box room: median
    # 5.9e-4 / 7.9e-4 / 9.7e-4 at 128 / 64 / 32 px wide).
    grow_grad2d: float | None = option(None, "image-plane gradient that grows a Gaussian (None: by resolution)",
                                       low=0.0)
    prune_opa: float = option(0.005, "prune Gaussians below this opacity", low=0.0, high=1.0)
    # Gaussian budget: gaussians_per_m2 x the observed area, at most max_gaussians and at most (training
    # pixels) / pixels_per_gaussian (never below the initial count); above it the lowest-opacity Gaussians
    # are removed.
    pixels_per_gaussian: float = option(2.0, "training pixels per Gaussian of the budget", low=1e-3)
    # A view reads black where nothing lies within the sensor range: a surface one view sees at 9 m and
    # another at 3 m would be taught to vanish and to show at once. "surface" leaves those pixels free.
    rgb_loss_pixels: str = option("all", "pixels of the colour loss: all, or surface (those with a depth "
                                         "within the sensor range)", choices=("all", "surface"))
    log_every: int = option(50, "steps between progress reports", low=1)

    def resolved(self) -> dict:
        values = asdict(self)
        n = self.iterations
        values["sh_degree_interval"] = self.sh_degree_interval or max(1, n // 10)
        values["refine_start_iter"] = self.refine_start_iter if self.refine_start_iter is not None else n // 10
        first_refinement = (values["refine_start_iter"] // self.refine_every + 1) * self.refine_every
        values["refine_stop_iter"] = self.refine_stop_iter if self.refine_stop_iter is not None else \
            max(n // 4, min(first_refinement + 1, n))
        values["reset_every"] = self.reset_every if self.reset_every is not None else max(1, n // 3)
        return values

    def grow_grad2d_for(self, width: int, height: int) -> float:
        if self.grow_grad2d is not None:
            return self.grow_grad2d
        return 0.0002 * max(1.0, 1000.0 / max(width, height)) ** 0.4


# ---------------------------------------------------------------------------- rendering

def _rasterization_function():
    """colmar.splat.rasterizer.rasterization (gsplat's entry point, or the CPU one), imported on first use."""
    from colmar.splat.rasterizer import rasterization
    return rasterization


def fit_device(backend: str = "auto") -> torch.device:
    """CUDA when the backend may use gsplat and CUDA is available, else CPU."""
    return torch.device("cuda") if backend in ("auto", "gsplat") and torch.cuda.is_available() else torch.device("cpu")


def _views_to_tensors(viewmats: np.ndarray, Ks: np.ndarray, device="cpu") -> tuple[torch.Tensor, torch.Tensor]:
    """float32 (C, 4, 4) world-to-camera and (C, 3, 3) intrinsics on `device`, as the rasterizer takes them."""
    viewmats = torch.as_tensor(np.asarray(viewmats, dtype=np.float64).reshape(-1, 4, 4), dtype=torch.float32)
    # np.array copies: Ks may be a read-only broadcast view (ViewSet.Ks), which torch warns about.
    Ks = torch.as_tensor(np.array(Ks, dtype=np.float64).reshape(-1, 3, 3), dtype=torch.float32)
    return viewmats.to(device), Ks.to(device)


def rasterize(params, viewmats: torch.Tensor, Ks: torch.Tensor, width: int, height: int, sh_degree: int,
              backend: str = "auto", render_mode: str = "RGB+ED", eps2d: float = SplatFitConfig.eps2d):
    """One differentiable render of `params` on black: (colors (C,H,W,D), alphas (C,H,W,1), info)."""
    inputs = activated(params)
    colors = inputs["colors"][:, : (sh_degree + 1) ** 2]
    return _rasterization_function()(
        inputs["means"], inputs["quats"], inputs["scales"], inputs["opacities"], colors,
        viewmats, Ks, width, height, sh_degree=sh_degree, render_mode=render_mode,
        backgrounds=None, eps2d=eps2d, backend=backend, packed=False)


@torch.no_grad()
def render_gaussians(params, extrinsics, camera: PinholeCamera, backend: str = "auto", sh_degree: int | None = None,
                     batch: int = 4, eps2d: float = SplatFitConfig.eps2d) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """RGB (C,H,W,3) float32 in [0,1] (black background), expected depth (C,H,W) float32 and alpha (C,H,W).
    Render with the `eps2d` the Gaussians were fitted with."""
    extrinsics = np.asarray(extrinsics, dtype=np.float64).reshape(-1, 4, 4)
    degree = params_sh_degree(params) if sh_degree is None else sh_degree
    rgbs, depths, alphas = [], [], []
    for start in range(0, len(extrinsics), batch):
        chunk = extrinsics[start:start + batch]
        viewmats, Ks = _views_to_tensors(chunk, np.broadcast_to(camera.intrinsic, (len(chunk), 3, 3)),
                                         params["means"].device)
        colors, alpha, _ = rasterize(params, viewmats, Ks, camera.width, camera.height, degree, backend, eps2d=eps2d)
        rgbs.append(colors[..., :3].clamp(0, 1).cpu().numpy())
        depths.append(torch.nan_to_num(colors[..., 3]).cpu().numpy())
        alphas.append(alpha[..., 0].cpu().numpy())
    if not rgbs:
        shape = (0, camera.height, camera.width)
        return np.zeros(shape + (3,), np.float32), np.zeros(shape, np.float32), np.zeros(shape, np.float32)
    return (np.concatenate(rgbs).astype(np.float32), np.concatenate(depths).astype(np.float32),
            np.concatenate(alphas).astype(np.float32))


def evaluate_views(params, views: ViewSet, observed_masks=None, backend: str = "auto",
                   eps2d: float = SplatFitConfig.eps2d) -> tuple[dict[str, float], np.ndarray]:
    """Metrics of `params` rendered at `views` against their GT RGB-D, and the rendered RGB
    (V, H, W, 3) float32 in [0, 1] they were computed on.

    `observed_masks` (V, H, W) bool (e.g. `testviews.observed_masks`) gives psnr_observed
    (nan without it); LPIPS is nan below 31 pixels a side.
    """
    if not len(views):
        raise ValueError("evaluate_views needs at least one view")
    rgb, depth, _ = render_gaussians(params, views.viewmats, views.camera, backend=backend, eps2d=eps2d)
    return splat_metrics.image_metrics(rgb, views.rgb, depth, views.depth.astype(np.float32), observed_masks), rgb


# ---------------------------------------------------------------------------- loss

def _gaussian_window(size: int = 11, sigma: float = 1.5) -> torch.Tensor:
    coords = torch.arange(size, dtype=torch.float32) - (size - 1) / 2
    g = torch.exp(-(coords ** 2) / (2 * sigma ** 2))
    return g / g.sum()


_WINDOW = _gaussian_window()


def mean_ssim(img1: torch.Tensor, img2: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
    """Differentiable SSIM of NCHW images in [0,1] (11x11 Gaussian window, sigma 1.5, valid padding), mean
    (over the window centres where `mask`, (N,H,W) bool, holds, if given).
    The reported metric is torchmetrics' (`colmar.splat.metrics.ssim`); this loss is the same SSIM over the
    pixels whose window fits, as two 1-D convolutions: 3x faster, and it runs every iteration."""
    channels = img1.shape[1]
    size = _WINDOW.numel()
    if min(img1.shape[-2:]) < size:  # tiny images: the largest window that fits
        size = max(3, min(img1.shape[-2:]) // 2 * 2 - 1)
        window = _gaussian_window(size)
    else:
        window = _WINDOW
    wx = window.to(img1).view(1, 1, 1, size).repeat(channels, 1, 1, 1)
    wy = window.to(img1).view(1, 1, size, 1).repeat(channels, 1, 1, 1)

    def blur(x):
        return F.conv2d(F.conv2d(x, wx, groups=channels), wy, groups=channels)

    c1, c2 = 0.01 ** 2, 0.03 ** 2
    mu1, mu2 = blur(img1), blur(img2)
    sigma1 = blur(img1 * img1) - mu1 ** 2
    sigma2 = blur(img2 * img2) - mu2 ** 2
    sigma12 = blur(img1 * img2) - mu1 * mu2
    ssim_map = ((2 * mu1 * mu2 + c1) * (2 * sigma12 + c2)) / ((mu1 ** 2 + mu2 ** 2 + c1) * (sigma1 + sigma2 + c2))
    if mask is None:
        return ssim_map.mean()
    pad = (size - 1) // 2
    inside = mask[:, pad:mask.shape[1] - pad, pad:mask.shape[2] - pad].unsqueeze(1).expand_as(ssim_map)
    return (ssim_map * inside).sum() / inside.sum().clamp(min=1)


# ---------------------------------------------------------------------------- fitting

def _scene_scale(extrinsics: np.ndarray, points: np.ndarray) -> float:
    centers = np.stack([camera_center(e) for e in extrinsics])
    camera_radius = float(np.linalg.norm(centers - centers.mean(axis=0), axis=1).max()) if len(centers) else 0.0
    if len(points):
        low, high = np.percentile(points, [1, 99], axis=0)
        cloud_radius = 0.5 * float(np.linalg.norm(high - low))
    else:
        cloud_radius = 0.0
    return 1.1 * max(camera_radius, cloud_radius, 0.5)


def _optimizers(params, config: SplatFitConfig, scene_scale: float) -> dict[str, torch.optim.Optimizer]:
    rates = {"means": config.lr_means * scene_scale, "scales": config.lr_scales, "quats": config.lr_quats,
             "opacities": config.lr_opacities, "sh0": config.lr_sh0, "shN": config.lr_shN}
    scale = math.sqrt(config.batch_size)
    betas = (1 - config.batch_size * (1 - 0.9), 1 - config.batch_size * (1 - 0.999))
    return {name: torch.optim.Adam([{"params": params[name], "lr": rates[name] * scale, "name": name}],
                                   eps=1e-15 / scale, betas=betas)
            for name in params}


AREA_CELL_M = 0.1  # surface area is counted in cells of this size: one cell per 0.01 m^2 of a surface


def observed_area_m2(points: np.ndarray) -> float:  # points [M, 3] (m)
    """Area of the surface a cloud samples: its occupied 10 cm cells, 0.01 m^2 each (a dense sample of a
    plane of A m^2 occupies about A / 0.01 cells)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if not len(points):
        return 0.0
    cells = np.unique(np.floor(points / AREA_CELL_M).astype(np.int64), axis=0)
    return float(len(cells)) * AREA_CELL_M ** 2


def gaussian_budget(area_m2: float, pixels: int, initial: int, config: SplatFitConfig) -> int:
    """The most Gaussians a fit keeps: config.gaussians_per_m2 per m^2 of observed surface, at most
    max_gaussians and pixels / pixels_per_gaussian, never fewer than the initial ones."""
    by_area = int(config.gaussians_per_m2 * area_m2)
    return max(initial, min(config.max_gaussians, int(pixels / config.pixels_per_gaussian), by_area))


def _cap_gaussians(params, optimizers, strategy_state, cap: int) -> int:
    """Remove the lowest-opacity Gaussians above `cap`; returns how many were removed."""
    from gsplat.strategy.ops import remove

    excess = len(params["means"]) - cap
    if excess <= 0:
        return 0
    order = torch.argsort(params["opacities"].detach().flatten(), stable=True)
    mask = torch.zeros(len(params["means"]), dtype=torch.bool, device=params["means"].device)
    mask[order[:excess]] = True
    remove(params=params, optimizers=optimizers, state=strategy_state, mask=mask)
    return excess


def fit_gaussians(views: ViewSet, init_points=None, init_colors=None, config: SplatFitConfig = SplatFitConfig(),
                  backend: str = "auto", progress=None):
    """Fit Gaussians to RGB-D `views`; returns (params nn.ParameterDict, stats dict).

    `init_points`/`init_colors` (M,3) / (M,3) in [0,1] or uint8: the initial cloud (e.g.
    `TSDFMap.extract_point_cloud()`); None back-projects the views' RGB-D. `progress`, if
    given, is called as progress(step, stats) every `config.log_every` steps.
    """
    previous_threads = torch.get_num_threads()
    if config.threads and fit_device(backend).type == "cpu":
        torch.set_num_threads(config.threads)
    try:
        return _fit_gaussians(views, init_points, init_colors, config, backend, progress)
    finally:
        torch.set_num_threads(previous_threads)


def _fit_gaussians(views: ViewSet, init_points, init_colors, config: SplatFitConfig, backend: str, progress):
    if not len(views):
        raise ValueError("fit_gaussians needs at least one view")
    resolved = config.resolved()
    torch.manual_seed(config.seed)
    generator = torch.Generator().manual_seed(config.seed)
    width, height = views.camera.width, views.camera.height
    if init_points is None or len(init_points) == 0:
        init_points, init_colors = points_from_views(views, seed=config.seed)
    device = fit_device(backend)
    params = init_params(init_points, init_colors, voxel=config.init_voxel, max_count=config.init_max,
                         sh_degree=config.sh_degree, init_opacity=config.init_opacity, seed=config.seed).to(device)
    scene_scale = config.scene_scale or _scene_scale(views.viewmats, np.asarray(init_points).reshape(-1, 3))
    optimizers = _optimizers(params, config, scene_scale)
    means_decay = torch.optim.lr_scheduler.ExponentialLR(
        optimizers["means"], gamma=config.lr_means_final_factor ** (1.0 / max(1, config.iterations)))

    gt_rgb = torch.as_tensor(views.rgb).to(device).float() / 255.0
    gt_depth = torch.as_tensor(views.depth.astype(np.float32)).to(device)
    viewmats_all, Ks_all = _views_to_tensors(views.viewmats, views.Ks, device)

    strategy = state = None
    if config.densify:
        from gsplat.strategy import DefaultStrategy

        strategy = DefaultStrategy(
            prune_opa=config.prune_opa, grow_grad2d=config.grow_grad2d_for(width, height),
            refine_start_iter=resolved["refine_start_iter"], refine_stop_iter=resolved["refine_stop_iter"],
            refine_every=config.refine_every, reset_every=resolved["reset_every"], absgrad=False)
        strategy.check_sanity(params, optimizers)
        state = strategy.initialize_state(scene_scale=scene_scale)

    area = observed_area_m2(init_points)
    budget = gaussian_budget(area, gt_depth.numel(), len(params["means"]), config)
    stats = {"initial_gaussians": len(params["means"]), "scene_scale": scene_scale, "views": len(views),
             "observed_area_m2": round(area, 2), "gaussian_budget": budget, "width": width, "height": height,
             "backend": backend,
             "device": str(device), "losses": [], "capped": 0}
    batch = min(config.batch_size, len(views))
    start = time.perf_counter()
    steps = 0
    for step in range(config.iterations):
        if config.max_seconds is not None and time.perf_counter() - start > config.max_seconds:
            break
        steps = step + 1
        sh_degree = min(step // resolved["sh_degree_interval"], config.sh_degree)
        ids = torch.randperm(len(views), generator=generator)[:batch].to(device)
        colors, alphas, info = rasterize(params, viewmats_all[ids], Ks_all[ids], width, height, sh_degree, backend,
                                         eps2d=config.eps2d)
        if strategy is not None:
            strategy.step_pre_backward(params, optimizers, state, step, info)
        rgb = colors[..., :3]
        target = gt_rgb[ids]
        surface = splat_metrics.surface_pixels(gt_depth[ids]) if config.rgb_loss_pixels == "surface" else None
        if surface is None:
            l1 = (rgb - target).abs().mean()
        else:
            # Zeroed on both sides, the pixels without a surface give the loss nothing, not even inside the
            # SSIM windows of their surface neighbours: the fit is the same whatever they show, as psnr_surface.
            rgb, target = rgb * surface[..., None], target * surface[..., None]
            l1 = (rgb - target).abs().mean(dim=-1)[surface].sum() / surface.sum().clamp(min=1)
        ssim_value = mean_ssim(rgb.permute(0, 3, 1, 2), target.permute(0, 3, 1, 2), surface)
        loss = (1 - config.ssim_lambda) * l1 + config.ssim_lambda * (1 - ssim_value)
        depth_l1 = torch.zeros((), device=device)
        if config.depth_weight > 0:
            depth = torch.nan_to_num(colors[..., 3])
            target_depth = gt_depth[ids]
            valid = target_depth > 0
            if valid.any():
                depth_l1 = (depth[valid] - target_depth[valid]).abs().mean()
                loss = loss + config.depth_weight * depth_l1
        loss.backward()
        for optimizer in optimizers.values():
            optimizer.step()
            optimizer.zero_grad(set_to_none=True)
        means_decay.step()
        if strategy is not None:  # after the optimizer step, as gsplat's simple_trainer
            strategy.step_post_backward(params, optimizers, state, step, info, packed=False)
        if strategy is not None and len(params["means"]) > budget:
            stats["capped"] += _cap_gaussians(params, optimizers, state, budget)
        if step % config.log_every == 0 or step == config.iterations - 1:
            record = {"step": step, "loss": float(loss.detach()), "l1": float(l1.detach()),
                      "ssim": float(ssim_value.detach()), "depth_l1": float(depth_l1.detach()),
                      "gaussians": len(params["means"]), "sh_degree": sh_degree}
            # checked when logged: a GPU fit syncs only then. Parameters too: Gaussians blown up
            # to inf are culled, and the loss of the black image they leave stays finite.
            broken = [name for name, value in params.items() if not bool(torch.isfinite(value).all())]
            if broken or not math.isfinite(record["loss"]):
                raise ColmarError(f"the 3DGS fit diverged at step {step} (loss {record['loss']:.4g}"
                                  f"{', non-finite ' + ', '.join(broken) if broken else ''}); lower its "
                                  f"learning rates (lr_means, lr_scales, ...) or depth_weight")
            stats["losses"].append(record)
            if progress is not None:
                progress(step, record)
    stats.update({"iterations": steps, "gaussians": len(params["means"]),
                  "seconds": time.perf_counter() - start, "sh_degree": config.sh_degree,
                  "config": resolved})
    return params, stats
