"""`colmar demo` (what `make demo` runs): the main job at demo size.

1. a look at the simulation: one camera flies through a procedural scene and fuses
   the shared TSDF and occupancy maps (overview.png, tsdf_mesh.ply);
2. local training with 2 Ray rollout workers on procedural scenes (configs/local.yaml);
3. the trainer's evaluation hook queues the final checkpoint on the evaluation service
   (services/), which runs it against the baselines on held-out scenes and fits 3DGS
   to one of its episodes, scored on held-out test views; the demo waits for that job;
4. the tables and figures.
Everything lands in one folder, and the last line says where.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from colmar import jsonout

TURN_STEPS = 24  # 15-degree yaw steps: one full turn per waypoint
DEMO_CONFIG = Path(__file__).resolve().parents[2] / "configs" / "local.yaml"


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
    from colmar.geometry import PinholeCamera, extrinsic_matrices
    from colmar.mapping.occupancy import OccupancyGrid, frontier_mask, frontier_ratio, top_down
    from colmar.mapping.tsdf import TSDFConfig, TSDFMap
    from colmar.progress import progress_bar
    from colmar.scenes.spec import parse_scene_spec

    scene = parse_scene_spec(scene_spec)[0].load()
    camera = PinholeCamera(128, 96, 90.0, 8.0)
    tsdf, occupancy = TSDFMap(TSDFConfig()), OccupancyGrid(scene.grid)
    poses = demo_trajectory(scene, waypoints=6, rng=np.random.default_rng(0))
    extrinsics = extrinsic_matrices(poses)
    first = None
    with progress_bar() as progress:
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


def train_and_evaluate(out: Path, overrides: list[str]):
    """Local training; its evaluation hook queues the final checkpoint on the evaluation service, then waits."""
    from colmar.app.train import make_evaluations, make_pool
    from colmar.config import load_config
    from colmar.errors import ColmarError
    from colmar.train.config import ExperimentConfig
    from colmar.train.trainer import Trainer

    config = load_config(ExperimentConfig, DEMO_CONFIG, overrides)
    if not config.train.eval_every:
        raise ColmarError("the demo evaluates through the service: train.eval_every must be > 0")
    run_dir = out / "run"
    pool = make_pool(config)
    evaluations = make_evaluations(config, run_dir)
    trainer = Trainer(config, run_dir, pool=pool, evaluation_hook=evaluations)
    trainer.run()
    print("3/4 evaluation job on the service: the trained policy against the baselines on held-out scenes, "
          "and a 3DGS fit of one of its episodes")
    finished = evaluations.wait()
    if not finished:
        raise ColmarError("no evaluation job was submitted (see the warning above)")
    failed = [entry for entry in finished if entry["state"] == "failed"]
    if failed:
        raise ColmarError(f"evaluation job {failed[0]['id']} failed:\n{failed[0]['error']}")
    return trainer, finished[-1]["result"]


def run_demo(args) -> int:
    from colmar.baselines import method_label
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
    trainer, evaluation = train_and_evaluate(out, [f"evaluation.splat_iterations={args.splat_iterations}",
                                                           *args.overrides])
    plot_training(out / "run")
    print("4/4 results")
    summary = {"overview": overview, "iterations": trainer.iteration, "agent_steps": trainer.env_steps,
               "evaluation": evaluation["summary"], "reconstructions": evaluation["reconstructions"],
               "evaluation_job": evaluation["out"], "seconds": round(time.perf_counter() - started, 1)}
    (out / "summary.json").write_text(jsonout.dumps(summary, indent=2) + "\n")
    print(evaluation["tables"])
    from services.runner import photometric_line

    for method, metrics in evaluation["reconstructions"].items():
        print(f"3DGS of {method_label(method)} on held-out test views: " + photometric_line(metrics))
    job = Path(evaluation["out"]).relative_to(out.resolve())
    print(f"results in {out.resolve()}: overview.png, run/ (metrics, checkpoints, W&B files, "
          f"figures/training_dynamics.png), {job}/ (the evaluation job: eval/ tables and figures, episodes/, "
          f"splats/ with photometric.png and per method gaussians.ply, test_views.png and test_errors.png, "
          f"wandb/), summary.json")
    return 0
