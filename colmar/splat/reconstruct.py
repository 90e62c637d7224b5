"""`colmar reconstruct`: fit 3DGS to a saved episode and score it on the scene's held-out test views.

An episode folder (written by `colmar rollout --save-episode`) holds views.npz (128x96
RGB-D at every agent pose), tsdf_points.npz (the team's fused cloud, the initialisation)
and episode.json (camera, scene source, metrics). The output folder gets the standard
3DGS gaussians.ply, test-view images beside their ground truth, and metrics.json.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from colmar.errors import ColmarError
from colmar.geometry import PinholeCamera

TEST_VIEW_COUNT = 8


def load_episode(folder: str | Path):
    folder = Path(folder)
    for name in ("views.npz", "tsdf_points.npz", "episode.json"):
        if not (folder / name).is_file():
            raise ColmarError(f"{folder}: not a saved episode (no {name}; write one with `colmar rollout "
                              f"--save-episode {folder}`)")
    meta = json.loads((folder / "episode.json").read_text())
    camera = PinholeCamera(**meta["camera"])
    with np.load(folder / "views.npz") as views:
        rgb, depth, extrinsics = views["rgb"], views["depth"], views["extrinsics"]
    with np.load(folder / "tsdf_points.npz") as cloud:
        points, colors = cloud["points"], cloud["colors"]
    return meta, [(rgb[i], depth[i], extrinsics[i], camera) for i in range(len(rgb))], points, colors


def _save_comparison(path: Path, rendered: np.ndarray, views: list) -> None:
    from PIL import Image

    rows = [np.concatenate([np.asarray(view[0]), np.rint(image * 255).astype(np.uint8)], axis=1)
            for image, view in zip(rendered, views)]
    Image.fromarray(np.concatenate(rows, axis=0)).save(path)


def reconstruct_episode(episode: str | Path, out: str | Path, backend: str = "auto", iterations: int = 3000,
                        progress=None, max_seconds: float | None = None) -> dict:
    """Fit, score and write `out`; returns the metrics (JSON keys of `colmar reconstruct --json`).
    `max_seconds` stops the fit early (its "iterations" is then the steps run)."""
    from colmar.scenes.scene import SceneParams
    from colmar.scenes.spec import SceneSource
    from colmar.splat.export import save_ply
    from colmar.splat.fit import SplatFitConfig, evaluate_views, fit_gaussians, render_gaussians
    from colmar.splat.testviews import observed_masks, render_test_views

    started = time.perf_counter()
    meta, views, points, colors = load_episode(episode)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    config = SplatFitConfig(iterations=iterations, max_seconds=max_seconds)
    params, stats = fit_gaussians(views, points if len(points) else None, colors if len(points) else None,
                                  config, backend=backend, progress=progress)
    env_config = meta["env_config"]
    scene = SceneSource(**meta["scene"]).load(SceneParams(agent_radius=env_config["agent_radius"],
                                                          cell_size=env_config["map"]["cell_size"]))
    # Episodes saved before the views were supersampled have no "supersample": one ray per pixel.
    test = render_test_views(scene, views[0][3], TEST_VIEW_COUNT, seed=0, supersample=meta.get("supersample", 1))
    metrics = evaluate_views(params, test, observed_masks(test, views), backend=backend, eps2d=config.eps2d)
    save_ply(params, out / "gaussians.ply")
    rendered, _, _ = render_gaussians(params, np.stack([view[2] for view in test]), test[0][3], backend=backend,
                                      eps2d=config.eps2d)
    _save_comparison(out / "test_views.png", rendered, test)
    result = {**{key: round(float(value), 4) for key, value in metrics.items()},
              "gaussians": int(len(params["means"])), "views": len(views), "iterations": stats["iterations"],
              "episode_coverage": meta["metrics"].get("coverage"), "scene": scene.name,
              "seconds": round(time.perf_counter() - started, 1)}
    (out / "metrics.json").write_text(json.dumps({**result, "fit": _plain(stats)}, indent=2) + "\n")
    return result


def _plain(stats: dict) -> dict:
    return {key: value for key, value in stats.items() if isinstance(value, (int, float, str))}
