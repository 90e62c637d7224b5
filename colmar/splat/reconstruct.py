"""`colmar reconstruct`: fit 3DGS to a saved episode and score it on the scene's held-out test views.

An episode folder (written by `colmar rollout --save-episode`) holds views.npz (128x96
RGB-D at every agent pose), tsdf_points.npz (the team's fused cloud, the initialisation),
test_views.npz (the scene's held-out views, rendered from its mesh at save time; older
episodes lack it and render them here) and episode.json (camera, scene source, metrics).
The output folder gets the standard
3DGS gaussians.ply, test-view renders beside their ground truth, their error maps, and metrics.json.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

from colmar import jsonout
from colmar.errors import ColmarError, ConfigError
from colmar.geometry import PinholeCamera, camera_center
from colmar.splat.views import ViewSet, load_arrays
from colmar.staging import staged_result

COMPARISON_COLUMNS = 4  # test views a row of test_views.png; test_errors.png has twice as many
EPISODE_META_KEYS = ("camera", "scene", "env_config", "metrics")


def load_episode(folder: str | Path):
    """(meta, views (a ViewSet), TSDF points, colours) of a saved episode folder."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ColmarError(f"{folder}: no such folder (write an episode there with `colmar rollout --save-episode "
                          f"{folder}`)")
    for name in ("views.npz", "tsdf_points.npz", "episode.json"):
        if not (folder / name).is_file():
            raise ColmarError(f"{folder}: not a saved episode (no {name}; write one with `colmar rollout "
                              f"--save-episode {folder}`)")
    path = folder / "episode.json"
    try:
        meta = json.loads(path.read_text())
        missing = [key for key in EPISODE_META_KEYS if key not in meta]
        if missing:
            raise KeyError(f"no {', '.join(missing)}")
        camera = PinholeCamera(**meta["camera"])
    except (ValueError, TypeError, KeyError) as error:
        raise ColmarError(f"{path}: unreadable episode metadata ({type(error).__name__}: {error}); "
                          f"write the episode again with `colmar rollout --save-episode`") from error
    views = ViewSet.load(folder / "views.npz", camera)
    points, colors = load_arrays(folder / "tsdf_points.npz", ("points", "colors"))
    return meta, views, points, colors


def episode_test_views(folder: Path, meta: dict, camera: PinholeCamera) -> ViewSet:
    """The scene's held-out test views saved with the episode (test_views.npz: an episode folder
    holds all its reconstruction needs, e.g. on a GPU machine without the scene mesh or Open3D),
    or, for an episode saved without them, rendered from its scene mesh, which must then be where
    episode.json says."""
    from colmar.splat.testviews import TEST_VIEW_COUNT, render_test_views

    path = folder / "test_views.npz"
    if path.is_file():
        test = ViewSet.load(path, camera)
        if len(test) != TEST_VIEW_COUNT:
            raise ColmarError(f"{path}: {len(test)} test views, expected {TEST_VIEW_COUNT}; delete the file to "
                              f"render them from the scene mesh")
        return test
    from colmar.scenes.scene import SceneParams
    from colmar.scenes.spec import SceneSource

    env_config = meta["env_config"]
    scene = SceneSource(**meta["scene"]).load(SceneParams(agent_radius=env_config["agent_radius"],
                                                          cell_size=env_config["map"]["cell_size"]))
    # Episodes saved before the views were supersampled have no "supersample": one ray per pixel.
    return render_test_views(scene, camera, supersample=meta.get("supersample", 1))


def _comparison_tiles(renders: list[np.ndarray], views: ViewSet) -> np.ndarray:
    """(V, H, (1 + R) * W, 3) uint8: ground truth | each of `renders` ((V, H, W, 3) floats in [0, 1])."""
    return np.concatenate([views.rgb, *(np.rint(render * 255).astype(np.uint8) for render in renders)], axis=2)


def _error_tiles(rendered: np.ndarray, views: ViewSet, unseen_surface: np.ndarray) -> np.ndarray:
    """(V, H, W, 3) uint8: each test view's mean absolute colour error on `error_colours`' scale, blue
    where the pixel shows a surface no episode view saw (the error no fit could avoid)."""
    from colmar.splat.figures import error_colours

    truth = views.rgb.astype(np.float32) / 255.0
    tiles = error_colours(np.abs(rendered - truth).mean(axis=-1))
    tiles[unseen_surface] = (0.0, 0.0, 1.0)
    return np.rint(tiles * 255).astype(np.uint8)


def _save_test_figures(folder: Path, comparison: np.ndarray, errors: np.ndarray, psnr: list[float],
                       tsdf_comparison: np.ndarray | None) -> None:
    """test_renders.npz (the tiles, what `colmar view` shows) and the figures drawn from them."""
    from colmar.splat.figures import plot_view_grid

    arrays = {"comparison": comparison, "errors": errors}
    if tsdf_comparison is not None:
        arrays["tsdf_comparison"] = tsdf_comparison
    np.savez_compressed(folder / "test_renders.npz", **arrays)
    labels = [f"{index + 1}: 3DGS {value:.1f} dB" for index, value in enumerate(psnr)]
    plot_view_grid(comparison, ("ground truth", "3DGS"), labels, folder / "test_views.png", COMPARISON_COLUMNS)
    plot_view_grid(errors, ("error",), labels, folder / "test_errors.png", 2 * COMPARISON_COLUMNS, error_scale=True)
    if tsdf_comparison is not None:
        plot_view_grid(tsdf_comparison, ("ground truth", "TSDF mesh", "3DGS"), labels,
                       folder / "test_views_tsdf_mesh.png", 3)


def fit_config(iterations: int = 3000, max_seconds: float | None = None, overrides=()):
    """The `SplatFitConfig` of a reconstruction: its defaults, `key=value` overrides of its fields
    (validated: an unknown key or a wrong type is a ConfigError naming it), then the run length."""
    from colmar.config import load_config, reject_flag_overrides
    from colmar.splat.fit import SplatFitConfig

    reject_flag_overrides(overrides, {"iterations": "--iterations", "max_seconds": "--max-seconds"})
    if iterations < 1:
        raise ConfigError(f"--iterations {iterations}: a fit needs at least 1 step")
    if max_seconds is not None and not max_seconds > 0:
        raise ConfigError(f"--max-seconds {max_seconds}: must be above 0 (leave it out to run all iterations)")
    config = load_config(SplatFitConfig, None, overrides)
    return dataclasses.replace(config, iterations=iterations, max_seconds=max_seconds)


def usable_backend(backend: str) -> str:
    """Before any work, the backend that will fit: "cpu" or "gsplat" (whose first use builds its CUDA
    kernels, minutes). "auto" is gsplat where it can run, else the CPU rasterizer, saying why on
    stderr when there is a GPU; a "gsplat" that cannot run is a ColmarError."""
    import torch

    if backend == "cpu" or (backend == "auto" and not torch.cuda.is_available()):
        return "cpu"
    try:
        _check_gsplat(backend)
    except ColmarError as error:
        if backend != "auto":
            raise
        print(f"colmar reconstruct: {error}; fitting on the CPU rasterizer instead", file=sys.stderr)
        return "cpu"
    return "gsplat"


def _check_gsplat(backend: str) -> None:
    import torch

    if not torch.cuda.is_available():
        raise ColmarError("--backend gsplat needs a CUDA GPU and torch sees none here (torch.cuda.is_available() is "
                          "False); use --backend cpu, or auto (gsplat where there is a GPU, else the CPU rasterizer)")
    from colmar.splat.toolkit import use_wheel_toolkit

    use_wheel_toolkit()  # the `gpu` extra's nvcc, which torch does not look for
    try:
        import gsplat  # noqa: F401
    except ImportError as error:
        raise ColmarError(f"--backend {backend}: gsplat is not installed ({error}); `make setup` installs it, "
                          f"or use --backend cpu") from error
    try:
        # gsplat's first use builds its kernels and reports it on stdout, which holds only our results.
        with contextlib.redirect_stdout(sys.stderr):
            from gsplat.cuda._backend import _C
    except Exception as error:  # a failed JIT build: compiler errors, a CUDA version mismatch
        raise ColmarError(f"--backend {backend}: gsplat's CUDA kernels did not build ({type(error).__name__}); "
                          f"deploy/gpu_check.sh builds them with the build log, or use --backend cpu") from error
    if _C is None:
        raise ColmarError(f"--backend {backend}: gsplat found no CUDA toolkit (nvcc) to build its kernels; "
                          f"deploy/gpu_check.sh says where to get one, or use --backend cpu")


def reconstruct_episode(episode: str | Path, out: str | Path, backend: str = "auto", iterations: int = 3000,
                        progress=None, max_seconds: float | None = None, overrides=(),
                        score_tsdf_mesh: bool = False) -> dict:
    """Fit, score and write `out`; returns the metrics (JSON keys of `colmar reconstruct --json`).
    `max_seconds` stops the fit early (its "iterations" is then the steps run); `overrides`
    ("init_voxel=0.05", ...) change `SplatFitConfig` fields (see `fit_config`); `score_tsdf_mesh`
    also scores the episode's fused TSDF mesh on the same test views (`tsdf_mesh_metrics`)."""
    from colmar.splat.export import save_ply
    from colmar.splat.figures import plot_psnr_by_distance
    from colmar.splat.fit import evaluate_views, fit_gaussians
    from colmar.splat.metrics import error_shares, lpips_model, pixel_classes, psnr, psnr_per_image
    from colmar.splat.testviews import observed_masks

    started = time.perf_counter()
    config = fit_config(iterations, max_seconds, overrides)
    meta, views, points, colors = load_episode(episode)
    if not len(points) and not (views.depth > 0).any():
        raise ColmarError(f"{episode}: the episode saw no surface (its TSDF cloud is empty and no view has a "
                          f"valid depth): nothing to fit")
    # What scoring needs, before the fit: a broken file, a moved mesh or missing LPIPS weights
    # stop the command before minutes of fitting.
    test = episode_test_views(Path(episode), meta, views.camera)
    lpips_model()
    masks = observed_masks(test, views)
    mesh_metrics, mesh_rgb = (tsdf_mesh_metrics(Path(episode), meta, test, masks) if score_tsdf_mesh
                              else (None, None))
    backend = usable_backend(backend)  # last: on a GPU its first use may build gsplat's kernels (minutes)
    out = Path(out)
    # Written by staged_result: metrics.json (what makes the folder a fit) last; a fit that took minutes is
    # kept even when its scoring fails.
    with staged_result(out, "metrics.json", keep_on_failure=("gaussians.ply",)) as staging:
        params, stats = fit_gaussians(views, points if len(points) else None, colors if len(points) else None,
                                      config, backend=backend, progress=progress)
        save_ply(params, staging / "gaussians.ply")
        if progress is not None:
            progress(stats["iterations"], {"phase": "scoring"})
        metrics, rendered = evaluate_views(params, test, masks, backend=backend, eps2d=config.eps2d)
        classes = pixel_classes(test.depth, masks)
        shares = error_shares(rendered, test.rgb, classes)
        train_psnr = episode_view_psnr(params, views, len(test), backend, config.eps2d)
        nearest = nearest_episode_camera_m(test.viewmats, views.viewmats)
        per_view = [round(float(value), 2) for value in psnr_per_image(rendered, test.rgb)]
        _save_test_figures(staging, _comparison_tiles([rendered], test),
                           _error_tiles(rendered, test, classes["unseen_surface"]), per_view,
                           _comparison_tiles([mesh_rgb, rendered], test) if mesh_metrics is not None else None)
        if mesh_metrics is None:  # an earlier fit's in this folder (--overwrite) would show another fit
            (out / "test_views_tsdf_mesh.png").unlink(missing_ok=True)
        # Pixels with no surface within the sensor range (beyond it, openings) read black in the test views.
        metrics["psnr_surface"] = psnr(rendered, test.rgb, ~classes["no_surface"])
        result = {**{key: round(float(value), 4) for key, value in metrics.items()},
                  "unseen_error_pct": round(100 * shares["squared_error"]["unseen_surface"], 1),
                  # how the fit treated the pixels without a surface: "all" taught them black, as `psnr` scores
                  # them; "surface" left them out, as `psnr_surface` does
                  "rgb_loss_pixels": config.rgb_loss_pixels,
                  "no_surface_pixel_pct": round(100 * shares["pixels"]["no_surface"], 2),
                  "train_psnr": round(train_psnr, 4), "nearest_view_m": round(float(nearest.mean()), 3),
                  "psnr_by_nearest_view": psnr_by_distance_band(per_view, nearest),
                  "gaussians": int(len(params["means"])), "gaussian_budget": stats["gaussian_budget"],
                  "observed_area_m2": stats["observed_area_m2"], "views": len(views), "test_views": len(test),
                  "iterations": stats["iterations"], "episode_coverage": meta["metrics"].get("coverage"),
                  "scene": meta["metrics"].get("scene"), "seconds": round(time.perf_counter() - started, 1)}
        if mesh_metrics is not None:
            result["tsdf_mesh_psnr"] = mesh_metrics["psnr"]
        stored = {**result, "psnr_per_test_view": per_view,
                  "nearest_view_m_per_test_view": [round(float(value), 3) for value in nearest], "error_shares": shares,
                  "fit": _plain(stats), "fit_config": stats["config"],
                  **({"tsdf_mesh": mesh_metrics} if mesh_metrics is not None else {})}
        (staging / "metrics.json").write_text(jsonout.dumps(stored, indent=2) + "\n")
        plot_psnr_by_distance({"3DGS": stored}, staging / "psnr_by_distance.png",
                              f"{result['scene']}: {len(test)} held-out test views, {len(views)} episode views")
    return result


def episode_view_psnr(params, views: ViewSet, count: int, backend: str, eps2d: float) -> float:
    """PSNR of the fit at `count` evenly spaced episode views: the views it was fitted to. Beside the
    held-out PSNR it says whether the fit failed (both low) or the views do not pin the scene down
    (this high, held-out low: few camera positions, little parallax)."""
    from colmar.splat.fit import render_gaussians
    from colmar.splat.metrics import psnr

    picked = views[np.linspace(0, len(views) - 1, min(count, len(views))).round().astype(int)]
    rgb, _, _ = render_gaussians(params, picked.viewmats, picked.camera, backend=backend, eps2d=eps2d)
    return psnr(rgb, picked.rgb)


DISTANCE_BANDS_M = (0.0, 0.5, 1.0, 2.0, float("inf"))


def psnr_by_distance_band(per_view_psnr, nearest_m) -> dict[str, dict]:
    """Held-out PSNR stratified by the test camera's distance to the nearest episode camera:
    {"0-0.5 m": {"psnr": mean dB, "views": count}, ...}; a band without test views is left out."""
    psnr, nearest = np.asarray(per_view_psnr, dtype=np.float64), np.asarray(nearest_m, dtype=np.float64)
    bands = {}
    for low, high in zip(DISTANCE_BANDS_M[:-1], DISTANCE_BANDS_M[1:]):
        inside = (nearest >= low) & (nearest < high) & np.isfinite(psnr)
        if inside.any():
            name = f"{low:g}-{high:g} m" if np.isfinite(high) else f">= {low:g} m"
            bands[name] = {"psnr": round(float(psnr[inside].mean()), 2), "views": int(inside.sum())}
    return bands


def nearest_episode_camera_m(test_viewmats: np.ndarray, episode_viewmats: np.ndarray) -> np.ndarray:
    """(T,) distance in metres from each test camera ((T, 4, 4) world-to-camera) to the nearest episode
    camera ((V, 4, 4))."""
    episode_centers = np.stack([camera_center(viewmat) for viewmat in episode_viewmats])
    test_centers = np.stack([camera_center(viewmat) for viewmat in test_viewmats])
    return np.linalg.norm(test_centers[:, None] - episode_centers[None], axis=2).min(axis=1)


def tsdf_mesh_metrics(folder: Path, meta: dict, test: ViewSet, masks: np.ndarray) -> tuple[dict, np.ndarray]:
    """The team's own map as a reconstruction: the episode's fused TSDF mesh (tsdf_mesh.ply, vertex
    colours) rendered at the test views as they were rendered (same supersampling) and scored as a
    fit is; the 3DGS fit's PSNR over this one is what splatting adds to the map. Returns (metrics,
    the renders (V, H, W, 3) float32 in [0, 1]). Needs Open3D."""
    import trimesh

    from colmar.splat.metrics import image_metrics

    try:
        from colmar.sensing.renderer import MeshRenderer
    except ImportError as error:
        raise ColmarError(f"--score-tsdf-mesh renders with Open3D, which does not import here ({error}); "
                          f"leave the flag out, or run where `make setup` installed COLMAR") from None
    path = folder / "tsdf_mesh.ply"
    if not path.is_file():
        raise ColmarError(f"{path}: no such file; the TSDF mesh is saved by `colmar rollout --save-episode`")
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
        vertex_colors = mesh.visual.vertex_colors
    except Exception as error:
        raise ColmarError(f"{path}: unreadable TSDF mesh ({type(error).__name__}: {error})") from None
    camera, extrinsics = test.camera, test.viewmats
    if len(mesh.faces):
        depth, rgb = MeshRenderer(mesh.vertices, mesh.faces, vertex_colors).render(
            camera, extrinsics, supersample=meta.get("supersample", 1))
    else:  # nothing fused: the map renders black
        depth = np.zeros((len(test), camera.height, camera.width), np.float32)
        rgb = np.zeros(depth.shape + (3,), np.uint8)
    rendered = rgb.astype(np.float32) / 255.0
    metrics = image_metrics(rendered, test.rgb, depth, test.depth.astype(np.float32), masks)
    return {key: round(float(value), 4) for key, value in metrics.items()}, rendered


def _plain(stats: dict) -> dict:
    return {key: value for key, value in stats.items() if isinstance(value, (int, float, str))}
