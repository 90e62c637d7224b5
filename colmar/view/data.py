"""The folders `colmar view` shows, read into arrays (no viser here): a saved episode, a 3DGS fit with
its held-out test views, and an evaluation job's episodes and fits by method."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from colmar.errors import ColmarError
from colmar.geometry import PinholeCamera


@dataclass
class FloorMaps:
    """The team's top-down map after each step (colmar.mapping.occupancy's TOP_* codes), on the scene grid."""

    codes: np.ndarray  # (S, X, Y) uint8: S = the steps + 1 (the start), cell [i, j] at x = origin_x + i * cell
    origin: np.ndarray  # (2,) x, y of the grid's corner in metres
    cell_size: float  # metres
    floor_height: float  # z of the scene's floor (Scene.floor_height), metres

    def at(self, step: int) -> np.ndarray:
        return self.codes[min(step, len(self.codes) - 1)]


@dataclass
class Episode:
    """A saved episode's views, in the order the rollout recorded them (V views: steps x agents)."""

    label: str
    camera: PinholeCamera
    rgb: np.ndarray  # (V, H, W, 3) uint8
    depth: np.ndarray  # (V, H, W) float32 z-depth in metres, 0 invalid
    extrinsics: np.ndarray  # (V, 4, 4) world->camera
    steps: np.ndarray  # (V,) int: 0 is the start poses, k the poses after step k
    agents: np.ndarray  # (V,) int
    scene: object  # the SceneSource of episode.json
    metrics: dict  # the episode's results row
    tsdf_mesh: Path | None  # the team's fused mesh, where saved
    coverage_curve: list | None  # coverage % after steps 1..T (episode.json's, or its evaluation job's)
    floor_maps: FloorMaps | None = None  # None for an episode saved before they were

    @property
    def last_step(self) -> int:
        return int(self.steps.max())

    @property
    def agent_count(self) -> int:
        return int(self.agents.max()) + 1

    def coverage_at(self, step: int) -> float | None:
        """Coverage % after `step`, or None where it was not recorded (no curve, or step 0: the curve starts
        after the first step, while the start views are already fused)."""
        if self.coverage_curve is None or step == 0:
            return None
        return float(self.coverage_curve[min(step, len(self.coverage_curve)) - 1])


@dataclass
class TestViews:
    """The scene's held-out test views a fit is scored on (T views)."""

    camera: PinholeCamera
    extrinsics: np.ndarray  # (T, 4, 4) world->camera
    comparison: np.ndarray | None  # (T, H, 2W, 3) uint8: ground truth | render (test_renders.npz)
    errors: np.ndarray | None  # (T, H, W, 3) uint8 error maps (test_renders.npz)


@dataclass
class Reconstruction:
    """A 3DGS fit (N Gaussians, activated) and its per-test-view PSNR."""

    label: str
    means: np.ndarray  # (N, 3)
    scales: np.ndarray  # (N, 3) standard deviations in metres
    quats: np.ndarray  # (N, 4) unit wxyz
    rgb: np.ndarray  # (N, 3) in [0, 1], the degree-0 colour
    opacities: np.ndarray  # (N,) in [0, 1]
    metrics: dict  # metrics.json
    test_views: TestViews | None  # None when the fit's episode is unknown

    @property
    def psnr_per_view(self) -> list:
        return self.metrics.get("psnr_per_test_view", [])


@dataclass
class Job:
    """An evaluation job's saved episodes by method, and the fits of those that have one."""

    episodes: dict  # method folder name -> Episode
    reconstructions: dict  # method folder name -> Reconstruction


def load_episode(folder: Path, coverage_curve: list | None = None) -> Episode:
    from colmar.scenes.spec import SceneSource
    from colmar.splat.reconstruct import load_episode as load_saved_episode

    meta, views, _, _ = load_saved_episode(folder)
    with np.load(folder / "views.npz") as arrays:
        if "step" not in arrays.files or "agent" not in arrays.files:
            raise ColmarError(f"{folder / 'views.npz'}: no step and agent arrays (saved by an older COLMAR); save "
                              f"the episode again with `colmar rollout --save-episode`")
        steps, agents = arrays["step"].astype(int), arrays["agent"].astype(int)
    tsdf_mesh = folder / "tsdf_mesh.ply"
    return Episode(label=str(meta["metrics"].get("method", folder.name)), camera=views.camera,
                   rgb=views.rgb, depth=views.depth, extrinsics=views.viewmats, steps=steps, agents=agents,
                   scene=SceneSource(**meta["scene"]), metrics=meta["metrics"],
                   tsdf_mesh=tsdf_mesh if tsdf_mesh.is_file() else None,
                   coverage_curve=coverage_curve or meta.get("coverage_curve"), floor_maps=_floor_maps(folder))


def _floor_maps(folder: Path) -> FloorMaps | None:
    path = folder / "floor_maps.npz"
    if not path.is_file():
        return None
    with np.load(path) as arrays:
        return FloorMaps(codes=arrays["codes"], origin=arrays["origin"], cell_size=float(arrays["cell_size"]),
                         floor_height=float(arrays["floor_height"]))


def load_reconstruction(folder: Path, episode_folder: Path | None = None) -> Reconstruction:
    """A `colmar reconstruct --out` folder; its test cameras come from the episode it was fitted to
    (`episode_folder`'s test_views.npz), which the fit's folder does not name."""
    from colmar.splat.export import load_ply

    try:
        raw = load_ply(folder / "gaussians.ply")
    except (OSError, ValueError) as error:
        raise ColmarError(f"{folder / 'gaussians.ply'}: unreadable 3DGS file ({error})") from None
    metrics_path = folder / "metrics.json"
    metrics = json.loads(metrics_path.read_text()) if metrics_path.is_file() else {}
    quats = raw["quats"] / np.linalg.norm(raw["quats"], axis=1, keepdims=True).clip(1e-12)
    sh_c0 = 0.28209479177387814  # colmar.splat.model.SH_C0, without importing torch's model module
    return Reconstruction(label=folder.name, means=raw["means"], scales=np.exp(raw["scales"]), quats=quats,
                          rgb=np.clip(raw["sh0"].reshape(-1, 3) * sh_c0 + 0.5, 0.0, 1.0),
                          opacities=1.0 / (1.0 + np.exp(-raw["opacities"])), metrics=metrics,
                          test_views=load_test_views(folder, episode_folder) if episode_folder else None)


def load_test_views(fit_folder: Path, episode_folder: Path) -> TestViews:
    """The episode's held-out test cameras, with the fit's ground truth | render and error tiles of each
    (the fit's test_renders.npz; None for a fit written before it existed, or for another camera)."""
    path = episode_folder / "test_views.npz"
    if not path.is_file():
        raise ColmarError(f"{path}: no such file; the test cameras are saved with the episode by `colmar rollout "
                          f"--save-episode`")
    meta = json.loads((episode_folder / "episode.json").read_text())
    camera = PinholeCamera(**meta["camera"])
    with np.load(path) as arrays:
        extrinsics = arrays["extrinsics"]
    comparison = errors = None
    renders = fit_folder / "test_renders.npz"
    if renders.is_file():
        with np.load(renders) as arrays:
            if arrays["errors"].shape == (len(extrinsics), camera.height, camera.width, 3):
                comparison, errors = arrays["comparison"], arrays["errors"]
    return TestViews(camera, extrinsics, comparison, errors)


def load_job(folder: Path) -> Job:
    """JOB_DIR/episodes/<method>/ (with the coverage curve of the same episode from eval/curves.jsonl)
    and JOB_DIR/splats/<method>/, as the service's runner writes them."""
    from colmar.view.targets import job_methods

    curves = _coverage_curves(folder / "eval" / "curves.jsonl")
    episodes, reconstructions = {}, {}
    for method in job_methods(folder):
        episode_folder = folder / "episodes" / method
        meta = json.loads((episode_folder / "episode.json").read_text())
        episodes[method] = load_episode(episode_folder, curves.get(_episode_key(meta.get("metrics", {}))))
        if (folder / "splats" / method / "gaussians.ply").is_file():
            reconstructions[method] = load_reconstruction(folder / "splats" / method, episode_folder)
    return Job(episodes, reconstructions)


def _episode_key(row: dict) -> tuple:
    from colmar.eval.plan import KEY_FIELDS

    return tuple(row.get(field) for field in KEY_FIELDS)


def _coverage_curves(path: Path) -> dict:
    """{episode key: coverage curve} of an evaluation's curves.jsonl ({} where there is none)."""
    if not path.is_file():
        return {}
    entries = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    return {_episode_key(entry): entry["coverage_curve"] for entry in entries if "coverage_curve" in entry}
