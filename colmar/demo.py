"""`colmar demo`: the main pipeline at demo size.

Today this is the simulation core end to end: load a procedural scene, fly a
camera through its flight volume, fuse depth into the shared TSDF and occupancy
maps, and write the TSDF mesh, a picture and a JSON summary.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

TURN_STEPS = 24  # 15-degree yaw steps: one full turn per waypoint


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
    palette[[TOP_UNKNOWN, TOP_FREE, TOP_FRONTIER, TOP_OCCUPIED]] = [[1, 1, 1], [0.68, 0.85, 0.95], [0.1, 0.7, 0.2], [0.85, 0.1, 0.1]]
    figure, axes = plt.subplots(1, 4, figsize=(18, 4.6))
    axes[0].imshow(rgb)
    axes[0].set_title("RGB of the first view")
    shown = axes[1].imshow(np.where(depth > 0, depth, np.nan), cmap="viridis")
    figure.colorbar(shown, ax=axes[1], label="z-depth (m)")
    axes[1].set_title("depth of the first view")
    extent = [scene.grid.origin[0], scene.grid.origin[0] + scene.grid.shape[0] * scene.grid.cell_size,
              scene.grid.origin[1], scene.grid.origin[1] + scene.grid.shape[1] * scene.grid.cell_size]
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


def run_demo(args) -> int:
    from rich.progress import Progress

    from colmar.geometry import PinholeCamera, extrinsic_matrices
    from colmar.mapping.occupancy import OccupancyGrid, frontier_mask, frontier_ratio, top_down
    from colmar.mapping.tsdf import TSDFConfig, TSDFMap
    from colmar.scenes.spec import parse_scene_spec

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    scene = parse_scene_spec(args.scene)[0].load()
    camera = PinholeCamera(128, 96, 90.0, 8.0)
    tsdf, occupancy = TSDFMap(TSDFConfig()), OccupancyGrid(scene.grid)
    poses = demo_trajectory(scene, waypoints=6, rng=np.random.default_rng(0))
    extrinsics = extrinsic_matrices(poses)
    first_rgb = first_depth = None
    with Progress(transient=True) as progress:
        task = progress.add_task(f"flying through {scene.name}", total=len(poses))
        for extrinsic in extrinsics:
            depth, rgb = scene.renderer.render(camera, extrinsic[None])
            if first_rgb is None:
                first_rgb, first_depth = rgb[0], depth[0]
            tsdf.integrate(depth[0], rgb[0], camera, extrinsic)
            occupancy.integrate(depth[0], camera, extrinsic)
            progress.advance(task)
    frontier = frontier_mask(occupancy.state, scene.flight_mask)
    band = top_down(occupancy.state, frontier, *scene.flight_band)
    points, colors = tsdf.extract_point_cloud()
    mesh = tsdf.extract_mesh()
    mesh.export(out / "tsdf_mesh.ply")
    _draw_overview(out / "overview.png", scene, first_rgb, first_depth, band, poses, points, colors)
    summary = {"scene": scene.name, "views": len(poses), "tsdf_blocks": tsdf.num_blocks,
               "tsdf_points": int(len(points)), "tsdf_mesh_triangles": int(len(mesh.faces)),
               "frontier_ratio": round(frontier_ratio(occupancy.state, frontier, scene.flight_mask), 4),
               "seconds": round(time.perf_counter() - started, 2)}
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary))
    print(f"results in {out.resolve()}: overview.png, tsdf_mesh.ply, summary.json")
    return 0
