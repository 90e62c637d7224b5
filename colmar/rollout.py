"""One evaluation episode: a policy drives a team through one scene; the result is one results row."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from colmar import jsonout
from colmar.baselines import make_policy, method_label
from colmar.env import EnvConfig, ReconstructionEnv
from colmar.geometry import PinholeCamera, extrinsic_matrices
from colmar.metrics import coverage_curve_auc
from colmar.staging import staged_result

SAVED_VIEW_SIZE = (128, 96)  # RGB-D saved for 3DGS, beside the 64x64 policy view (DESIGN.md)
# Colour of the saved views (and of the test views scored against them) is box-filtered over
# 3x3 rays per pixel, as a real camera integrates its pixel; one ray per pixel aliases every
# edge, which no 3DGS fit can reproduce from another view (living-room, 600 steps: +2.2 dB).
SAVED_VIEW_SUPERSAMPLE = 3

# A row depends only on (method, scene, config, seed): no timings, so reruns are identical.
ROW_KEYS = ("method", "scene", "agents", "budget", "seed", "coverage", "coverage_all", "accuracy", "chamfer_cm",
            "collision_rate", "coverage_auc", "steps")


def run_episode(method: str, scenes, config: EnvConfig, seed: int, progress=None,
                save_episode: str | Path | None = None, figures: str | Path | None = None) -> dict:
    """Run one episode with fixed start poses for (scene, seed); returns the evaluation row."""
    return run_episode_with_curve(method, scenes, config, seed, progress, save_episode, figures)[0]


class EpisodeRecorder:
    """Renders and keeps RGB-D at every agent pose of an episode, for a later 3DGS fit; saves them
    with the scene's held-out test views that fit is scored on."""

    def __init__(self, env: ReconstructionEnv):
        width, height = SAVED_VIEW_SIZE
        self.env = env
        self.camera = PinholeCamera(width, height, env.config.sensor.hfov_deg, env.config.sensor.max_range)
        self.rgb, self.depth, self.poses, self.steps = [], [], [], []
        self.floor_maps = []  # the team's top-down occupancy/frontier map at every step (the viewer's floor)

    def record(self, env: ReconstructionEnv, actions: dict | None = None) -> None:
        depth, rgb = env.scene.renderer.render(self.camera, extrinsic_matrices(env.poses),
                                               supersample=SAVED_VIEW_SUPERSAMPLE)
        self.rgb.append(rgb)
        self.depth.append(depth)
        self.poses.append(env.poses.copy())
        self.steps.append(np.full(len(env.poses), len(self.steps)))
        self.floor_maps.append(env.team_map.top_down())

    def save(self, folder: str | Path, row: dict, source, coverage_curve: list | None = None) -> Path:
        """Write the episode folder (`staged_result`: episode.json, what makes a folder an episode, last; an
        interrupted save leaves no truncated file and nothing that reads as an episode)."""
        from colmar.splat.testviews import render_test_views
        from colmar.splat.views import ViewSet

        with staged_result(folder, "episode.json") as staging:
            poses = np.concatenate(self.poses)
            ViewSet(np.concatenate(self.rgb), np.concatenate(self.depth), extrinsic_matrices(poses), self.camera).save(
                staging / "views.npz", poses=poses, step=np.concatenate(self.steps),
                agent=np.tile(np.arange(len(self.env.poses)), len(self.poses)))
            grid = self.env.scene.grid
            np.savez_compressed(staging / "floor_maps.npz", codes=np.stack(self.floor_maps),
                                origin=grid.origin[:2], cell_size=grid.cell_size,
                                floor_height=self.env.scene.floor_height)
            points, colors = self.env.team_map.tsdf.extract_point_cloud()
            np.savez_compressed(staging / "tsdf_points.npz", points=points, colors=colors)
            self.env.team_map.tsdf.extract_mesh().export(staging / "tsdf_mesh.ply")
            # The scene's held-out views (policy-independent) go with the episode, so a reconstruction
            # needs neither the scene mesh nor a renderer.
            render_test_views(self.env.scene, self.camera, supersample=SAVED_VIEW_SUPERSAMPLE).save(
                staging / "test_views.npz")
            meta = {"camera": dataclasses.asdict(self.camera), "supersample": SAVED_VIEW_SUPERSAMPLE,
                    "scene": dataclasses.asdict(_absolute(source)), "metrics": row,
                    "env_config": dataclasses.asdict(self.env.config), "coverage_curve": coverage_curve}
            (staging / "episode.json").write_text(jsonout.dumps(meta, indent=2) + "\n")
        return Path(folder)


def _absolute(source):
    """The source with its mesh path absolute, so the saved episode finds the scene from any folder."""
    return dataclasses.replace(source, path=str(Path(source.path).resolve())) if source.path else source


def run_episode_with_curve(method: str, scenes, config: EnvConfig, seed: int, progress=None,
                           save_episode: str | Path | None = None,
                           figures: str | Path | None = None, observers=()) -> tuple[dict, list]:
    """`run_episode`, plus the episode's coverage curve (coverage % after each step, 4 decimals).
    With `save_episode`, the episode's RGB-D views, poses and metrics are written to that folder;
    with `figures`, its map-progress and trajectory figures. Each of `observers` gets
    `record(env, actions)` at the start (actions None) and after every step (the actions just taken)."""
    from colmar.eval.figures import EpisodeMaps, plot_episode_maps

    policy = make_policy(method)
    if hasattr(policy, "env_config_for"):  # a learned policy may run with the inputs it was trained with
        config = policy.env_config_for(config)
    env = ReconstructionEnv(scenes, config)
    observations, _ = env.reset(seed=seed, options={"scene_index": 0})
    recorder = EpisodeRecorder(env) if save_episode else None
    maps = EpisodeMaps() if figures else None
    observers = [observer for observer in (recorder, maps, *observers) if observer]
    policy.reset(env, seed)
    for observer in observers:
        observer.record(env, None)
    while env.agents:
        actions = policy.act(env, observations)
        observations, *_ = env.step(actions)
        for observer in observers:
            observer.record(env, actions)
        if progress is not None:
            progress()
    metrics = env.episode_metrics()
    row = {"method": method, "scene": env.scene.name, "agents": config.num_agents, "budget": config.budget,
           "seed": seed, **{k: metrics[k] for k in ("coverage", "coverage_all", "accuracy", "chamfer_cm",
                                                    "collision_rate")},
           "coverage_auc": coverage_curve_auc(env.coverage_curve), "steps": env.step_count}
    curve = [round(float(value), 4) for value in env.coverage_curve]
    row = {key: (round(float(value), 4) if isinstance(value, float) else value) for key, value in row.items()}
    if recorder:
        recorder.save(save_episode, row, env.sources[0], curve)
    if maps:
        plot_episode_maps(maps, env.scene.grid, figures, f"{method_label(method)} on {env.scene.name}")
    env.close()
    return row, curve
