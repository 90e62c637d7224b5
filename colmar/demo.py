"""`colmar demo` (what `make demo` runs): the main job at demo size.

1. a look at the simulation: one camera flies through a procedural scene and fuses
   the shared TSDF and occupancy maps (overview.png, tsdf_mesh.ply);
2. local training with 2 Ray rollout workers on procedural scenes (configs/local.yaml);
3. an evaluation of the trained policy against the baselines on held-out scenes;
4. a 3DGS reconstruction of one evaluation episode, scored on held-out test views.
Everything lands in one folder, and the last line says where.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

TURN_STEPS = 24  # 15-degree yaw steps: one full turn per waypoint
DEMO_CONFIG = Path(__file__).resolve().parents[1] / "configs" / "local.yaml"


def demo_trajectory(scene, waypoints: int, rng: np.random.Generator) -> np.ndarray:
    """(waypoints * TURN_STEPS, 5) poses: at each waypoint in the flight volume, turn once around."""
    centres = scene.sample_start_poses(waypoints, rng, min_separation=1.0)
    yaws = np.deg2rad(15.0) * np.arange(TURN_STEPS)
    poses = np.repeat(centres, TURN_STEPS, axis=0)
    poses[:, 3] = np.tile(yaws, waypoints) + poses[:, 3]
    poses[:, 4] = np.deg2rad(-15.0) * (np.arange(len(poses)) % 2)  # alternate level / slightly down
    return poses


def _draw_overview(path: Path, scene, rgb, depth, top_down, trajectory, tsdf_points, tsdf_colors) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    from colmar.mapping.occupancy import TOP_FREE, TOP_FRONTIER, TOP_OCCUPIED, TOP_UNKNOWN

    palette = np.zeros((4, 3))
    palette[[TOP_UNKNOWN, TOP_FREE, TOP_FRONTIER, TOP_OCCUPIED]] = [[1, 1, 1], [0.68, 0.85, 0.95], [0.1, 0.7, 0.2],
                                                                    [0.85, 0.1, 0.1]]
    figure, axes = plt.subplots(1, 4, figsize=(18, 4.6))
    axes[0].imshow(rgb)
    axes[0].set_title("RGB of the first view")
    shown = axes[1].imshow(np.where(depth > 0, depth, np.nan), cmap="viridis")
    figure.colorbar(shown, ax=axes[1], label="z-depth (m)")
    axes[1].set_title("depth of the first view")
    grid = scene.grid
    extent = [grid.origin[0], grid.origin[0] + grid.shape[0] * grid.cell_size,
              grid.origin[1], grid.origin[1] + grid.shape[1] * grid.cell_size]
    axes[2].imshow(top_down.T, origin="lower", extent=extent, cmap=ListedColormap(palette), vmin=0, vmax=3,
                   interpolation="nearest")
    axes[2].plot(trajectory[:, 0], trajectory[:, 1], "k.-", lw=0.8, ms=3)
    axes[2].set_title("occupancy: red occupied, blue free, green frontier")
    order = np.argsort(tsdf_points[:, 2])  # draw high points last: a top-down look
    axes[3].scatter(tsdf_points[order, 0], tsdf_points[order, 1], c=tsdf_colors[order], s=0.3)
    axes[3].set_aspect("equal")
    axes[3].set_title(f"fused TSDF surface ({len(tsdf_points):,} points)")
    for axis in axes[2:]:
        axis.set_xlabel("x (m)")
        axis.set_ylabel("y (m)")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def simulation_overview(scene_spec: str, out: Path) -> dict:
    """Fly one camera through a scene, fuse every view, write overview.png and tsdf_mesh.ply."""
    from rich.progress import Progress

    from colmar.geometry import PinholeCamera, extrinsic_matrices
    from colmar.mapping.occupancy import OccupancyGrid, frontier_mask, frontier_ratio, top_down
    from colmar.mapping.tsdf import TSDFConfig, TSDFMap
    from colmar.scenes.spec import parse_scene_spec

    scene = parse_scene_spec(scene_spec)[0].load()
    camera = PinholeCamera(128, 96, 90.0, 8.0)
    tsdf, occupancy = TSDFMap(TSDFConfig()), OccupancyGrid(scene.grid)
    poses = demo_trajectory(scene, waypoints=6, rng=np.random.default_rng(0))
    extrinsics = extrinsic_matrices(poses)
    first = None
    with Progress(transient=True) as progress:
        task = progress.add_task(f"flying through {scene.name}", total=len(poses))
        for extrinsic in extrinsics:
            depth, rgb = scene.renderer.render(camera, extrinsic[None])
            first = first or (rgb[0], depth[0])
            tsdf.integrate(depth[0], rgb[0], camera, extrinsic)
            occupancy.integrate(depth[0], camera, extrinsic)
            progress.advance(task)
    frontier = frontier_mask(occupancy.state, scene.flight_mask)
    points, colors = tsdf.extract_point_cloud()
    tsdf.extract_mesh().export(out / "tsdf_mesh.ply")
    _draw_overview(out / "overview.png", scene, *first, top_down(occupancy.state, frontier, *scene.flight_band),
                   poses, points, colors)
    return {"scene": scene.name, "views": len(poses), "tsdf_points": int(len(points)),
            "frontier_ratio": round(frontier_ratio(occupancy.state, frontier, scene.flight_mask), 4)}


def train_locally(out: Path, overrides: list[str]):
    from colmar.config import load_config
    from colmar.train.config import ExperimentConfig
    from colmar.train.run import make_pool
    from colmar.train.trainer import Trainer

    config = load_config(ExperimentConfig, DEMO_CONFIG, overrides)
    trainer = Trainer(config, out / "run", pool=make_pool(config))
    trainer.run()
    return config, trainer


def evaluate_demo(config, checkpoint: Path, out: Path) -> dict:
    """The evaluation protocol at demo size: trained policy vs baselines, 2 seeds, on Ray."""
    from colmar.eval import run_evaluation

    methods = [f"ckpt:{checkpoint.resolve()}@colmar", "random", "greedy", "frontier"]
    return run_evaluation(methods, config.scenes.eval, [config.env.num_agents], [config.env.budget], 2,
                          out / "eval", workers=config.train.workers, config=config.env)


def reconstruct_demo(config, checkpoint: Path, out: Path, iterations: int) -> dict:
    """Save one episode of the trained team on the first evaluation scene, then fit 3DGS to it."""
    from colmar.rollout import run_episode
    from colmar.scenes.spec import parse_scene_specs
    from colmar.splat.reconstruct import reconstruct_episode

    source = parse_scene_specs(config.scenes.eval)[0]
    run_episode(f"ckpt:{checkpoint.resolve()}@colmar", [source], config.env, 0, save_episode=out / "episode")
    return reconstruct_episode(out / "episode", out / "reconstruction", iterations=iterations)


def run_demo(args) -> int:
    from colmar.plots import plot_training

    out = Path(args.out)
    if (out / "run" / "metrics.jsonl").exists():
        from colmar.errors import ColmarError

        raise ColmarError(f"{out} already holds a demo; pass --out to another folder or delete it")
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    print("1/4 simulation: one camera through a procedural scene")
    overview = simulation_overview(args.scene, out)
    print("2/4 training: 2 rollout workers on Ray, the learner in this process")
    config, trainer = train_locally(out, list(args.overrides))
    plot_training(out / "run")
    print("3/4 evaluation: the trained policy against the baselines on held-out scenes")
    checkpoint = trainer.run_dir / "checkpoints" / f"ckpt_{trainer.iteration:06d}.pt"
    evaluation = evaluate_demo(config, checkpoint, out)
    print("4/4 reconstruction: 3DGS fit to one episode of the trained team, on held-out test views")
    reconstruction = reconstruct_demo(config, checkpoint, out, args.splat_iterations)
    summary = {"overview": overview, "iterations": trainer.iteration, "agent_steps": trainer.env_steps,
               "evaluation": evaluation["summary"], "reconstruction": reconstruction,
               "seconds": round(time.perf_counter() - started, 1)}
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print((out / "eval" / "tables.md").read_text())
    print("3DGS on held-out test views: " + ", ".join(f"{key} {reconstruction[key]}" for key in
                                                      ("psnr", "psnr_observed", "ssim", "lpips", "depth_l1_cm")))
    print(f"results in {out.resolve()}: overview.png, run/ (metrics, checkpoints, W&B files, "
          f"figures/training_dynamics.png), eval/ (results.jsonl, summary.csv, tables.md, figures), "
          f"episode/, reconstruction/ (gaussians.ply, test_views.png, metrics.json), summary.json")
    return 0
