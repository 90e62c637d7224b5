"""`colmar bench env`: agent-steps per second, against a plain-Open3D floor measured in the same run.

The floor is what one agent-step cannot avoid: a mesh render, a TSDF integration
and two TSDF ray casts. It is measured by `reference_agent_steps`, written with
plain Open3D calls and the same sensor and grid settings, replaying the poses
the environment visited, so `floor_ratio` = (env time per agent-step) / (floor
time per agent-step) compares like with like.
"""

from __future__ import annotations

import time

import numpy as np

from colmar.app.bench.common import limit_threads, machine_description, peak_rss_mib, report


def reference_agent_steps(vertices, triangles, poses, width, height, hfov_deg, max_range, voxel_size,
                          block_resolution, trunc_voxels) -> float:
    """Seconds for one plain-Open3D agent-step per pose (render, integrate, two ray casts)."""
    import open3d as o3d

    from colmar.geometry import PinholeCamera, extrinsic_matrices
    from colmar.sensing.renderer import raycast_threads

    camera = PinholeCamera(width, height, hfov_deg, max_range)
    intrinsic = o3d.core.Tensor(camera.intrinsic)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(np.asarray(vertices, np.float32)), o3d.core.Tensor(np.asarray(triangles, np.uint32)))
    grid = o3d.t.geometry.VoxelBlockGrid(("tsdf", "weight", "color"), (o3d.core.float32,) * 3, (1, 1, 3),
                                         voxel_size, block_resolution, 4000, o3d.core.Device("CPU:0"))
    color = o3d.t.geometry.Image(o3d.core.Tensor(np.full((height, width, 3), 0.5, np.float32)))
    extrinsics = [o3d.core.Tensor(e) for e in extrinsic_matrices(poses)]

    def agent_step(extrinsic):
        rays = scene.create_rays_pinhole(intrinsic, extrinsic, width, height)
        t_hit = scene.cast_rays(rays, nthreads=raycast_threads())["t_hit"].numpy()
        depth = o3d.t.geometry.Image(o3d.core.Tensor(np.where(np.isfinite(t_hit) & (t_hit <= max_range), t_hit, 0.0)
                                                      .astype(np.float32)))
        blocks = grid.compute_unique_block_coordinates(depth, intrinsic, extrinsic, 1.0, max_range, trunc_voxels)
        grid.integrate(blocks, depth, color, intrinsic, intrinsic, extrinsic, 1.0, max_range, trunc_voxels)
        for _ in range(2):
            grid.ray_cast(blocks, intrinsic, extrinsic, width, height, ["depth", "color"], 1.0, 0.01, max_range,
                          1.0, trunc_voxels, 8)

    for extrinsic in extrinsics[:3]:  # the grid's first casts allocate buffers
        agent_step(extrinsic)
    started = time.perf_counter()
    for extrinsic in extrinsics:
        agent_step(extrinsic)
    return (time.perf_counter() - started) / len(extrinsics)


def run_env_benchmark(args) -> int:
    limit_threads(args.threads)
    from colmar.baselines import RandomPolicy
    from colmar.config import load_config
    from colmar.env import EnvConfig, ReconstructionEnv
    from colmar.scenes.spec import parse_one_scene

    config = load_config(EnvConfig, None, [f"num_agents={args.agents}", f"budget={args.steps}", *args.overrides])
    env = ReconstructionEnv([parse_one_scene(args.scene, "bench env", args.up_axis, args.scale)], config)
    policy = RandomPolicy()
    observations, _ = env.reset(seed=0)
    policy.reset(env, 0)
    visited = []
    started = time.perf_counter()
    while env.agents:
        observations, *_ = env.step(policy.act(env, observations))
        visited.append(env.poses.copy())
    step_seconds = (time.perf_counter() - started) / (env.step_count * config.num_agents)
    sensor, grid = config.sensor, config.map
    floor_seconds = reference_agent_steps(env.scene.mesh.vertices, env.scene.mesh.faces, np.concatenate(visited),
                                          sensor.width, sensor.height, sensor.hfov_deg, sensor.max_range,
                                          grid.voxel_size, grid.block_resolution, grid.trunc_voxels)
    payload = {"agent_steps_per_s": round(1.0 / step_seconds, 2), "step_ms": round(1000 * step_seconds, 3),
               "floor_ms": round(1000 * floor_seconds, 3), "floor_ratio": round(step_seconds / floor_seconds, 3),
               "peak_rss_mb": round(peak_rss_mib(), 1),
               "agents": config.num_agents, "steps": env.step_count, "scene": env.scene.name,
               "resolution": sensor.width, "voxel_size": grid.voxel_size, "threads": args.threads,
               "overrides": args.overrides,
               **machine_description()}
    rows = [("agent-steps/s", f"{payload['agent_steps_per_s']:.1f}"),
            ("env ms / agent-step", f"{payload['step_ms']:.2f}"),
            ("floor ms / agent-step", f"{payload['floor_ms']:.2f}  (plain Open3D: render + integrate + 2 ray casts)"),
            ("floor ratio", f"{payload['floor_ratio']:.2f}"),
            ("peak RSS", f"{payload['peak_rss_mb']:.0f} MB"),
            ("setting", f"{config.num_agents} agents, {env.step_count} steps, {sensor.width}x{sensor.height}, "
                        f"{grid.voxel_size} m voxels, {args.threads} thread(s)"
                        + (f", {' '.join(args.overrides)}" if args.overrides else ""))]
    report(f"env benchmark on {env.scene.name}", rows, payload, args.json)
    return 0
