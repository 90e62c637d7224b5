"""`colmar bench sensing`: per-frame cost of the per-view operations of one agent-step.

Frames come from seeded poses spread over the scene's flight volume, so each
integration also grows the map the way an episode does.
"""

from __future__ import annotations

import time

import numpy as np

from colmar.app.bench.common import limit_threads, machine_description, report
from colmar.app.bench.env import reference_agent_steps


def run_sensing_benchmark(args) -> int:
    limit_threads(args.threads)
    from colmar.geometry import PinholeCamera, extrinsic_matrices
    from colmar.mapping.occupancy import OccupancyGrid
    from colmar.mapping.tsdf import TSDFConfig, TSDFMap
    from colmar.scenes.spec import parse_one_scene

    scene = parse_one_scene(args.scene, "bench sensing", args.up_axis, args.scale).load()
    camera = PinholeCamera(args.resolution, args.resolution, 90.0, 8.0)
    config = TSDFConfig()
    tsdf, occupancy = TSDFMap(config), OccupancyGrid(scene.grid)
    open3d_tsdf = TSDFMap(config, compiled=False)  # the same frames by Open3D's own calls: the same map, bit for bit
    rng = np.random.default_rng(0)
    poses = scene.sample_start_poses(args.frames, rng, min_separation=0.0)
    poses[:, 4] = rng.uniform(-0.3, 0.3, size=len(poses))
    extrinsics = extrinsic_matrices(poses)

    # integrate_ms (compiled) beside integrate_open3d_ms; raycast_ms: depth and colour (Open3D's cast);
    # depth_cast_ms: depth only, as the env's d_before and d_after (compiled), beside depth_cast_open3d_ms.
    timings = {"render_ms": [], "integrate_ms": [], "integrate_open3d_ms": [], "raycast_ms": [], "depth_cast_ms": [],
               "depth_cast_open3d_ms": [], "occupancy_ms": []}
    for extrinsic in extrinsics:
        start = time.perf_counter()
        depth, rgb = scene.renderer.render(camera, extrinsic[None])
        rendered = time.perf_counter()
        blocks = tsdf.integrate(depth[0], rgb[0], camera, extrinsic)
        integrated = time.perf_counter()
        open3d_tsdf.integrate(depth[0], rgb[0], camera, extrinsic)  # its own block search too, as integrate_ms
        integrated_open3d = time.perf_counter()
        tsdf.render(camera, extrinsic, blocks)
        cast = time.perf_counter()
        tsdf.render(camera, extrinsic, blocks, with_color=False)
        depth_cast = time.perf_counter()
        open3d_tsdf.render(camera, extrinsic, blocks, with_color=False)
        depth_cast_open3d = time.perf_counter()
        occupancy.integrate(depth[0], camera, extrinsic)
        carved = time.perf_counter()
        for key, seconds in zip(timings, (rendered - start, integrated - rendered, integrated_open3d - integrated,
                                          cast - integrated_open3d, depth_cast - cast, depth_cast_open3d - depth_cast,
                                          carved - depth_cast_open3d)):
            timings[key].append(1000.0 * seconds)
    warmup = min(5, len(extrinsics) // 4)  # the first casts of a fresh grid pay one-off allocation
    figures = {key: round(float(np.median(values[warmup:])), 3) for key, values in timings.items()}
    # Same-run baseline: plain Open3D calls on the same poses and settings (render, integrate, two casts).
    reference_ms = 1000.0 * reference_agent_steps(
        scene.mesh.vertices, scene.mesh.faces, poses, camera.width, camera.height, camera.hfov_deg,
        camera.max_range, config.voxel_size, config.block_resolution, config.trunc_voxels)
    ours_ms = figures["render_ms"] + figures["integrate_ms"] + 2 * figures["depth_cast_ms"]
    payload = {**figures, "integrate_plus_raycast_ms": round(figures["integrate_ms"] + figures["raycast_ms"], 3),
               "reference_agent_step_ms": round(reference_ms, 3), "agent_step_ms": round(ours_ms, 3),
               "ratio_to_reference": round(ours_ms / reference_ms, 3),
               "resolution": args.resolution, "voxel_size": config.voxel_size, "cell_size": scene.grid.cell_size,
               "frames": len(extrinsics), "threads": args.threads, "scene": scene.name,
               "tsdf_blocks": tsdf.num_blocks, **machine_description()}
    rows = [(name, f"{payload[name]:8.3f} ms") for name in
            ("render_ms", "integrate_ms", "integrate_open3d_ms", "raycast_ms", "depth_cast_ms", "depth_cast_open3d_ms",
             "integrate_plus_raycast_ms", "occupancy_ms")]
    rows.append(("render+integrate+2 depth casts", f"{ours_ms:8.3f} ms vs {reference_ms:.3f} ms plain Open3D "
                                             f"(ratio {payload['ratio_to_reference']:.2f})"))
    rows.append(("setting", f"{args.resolution}x{args.resolution} depth, {config.voxel_size} m voxels, "
                            f"{scene.grid.cell_size} m cells, {args.threads} thread(s), median of {len(extrinsics) - warmup} frames"))
    report(f"sensing benchmark on {scene.name}", rows, payload, args.json)
    return 0
