"""`colmar bench rollout`: collection throughput for 1 and 2 rollout workers in one run, next to the
env-only rate measured in the same run (same scenes, team, sensor and episode length, random actions,
no policy, one core), where each worker's time goes per agent-step (colmar.stages), the learner
update time, and object-store memory after 5 and after N iterations (a leak check of broadcast
weights and fragments)."""

from __future__ import annotations

import re
import time
from dataclasses import replace

import numpy as np

from colmar.app.bench.common import machine_description, report
from colmar.errors import ColmarError

WARMUP_ITERATIONS = 2  # first-cast allocations, the first visit of each scene


def object_store_mb() -> float:
    """Plasma memory in use on the Ray this process is connected to (named by address: another Ray on the
    machine, e.g. someone's `ray start`, must not make the call ambiguous)."""
    import ray
    from ray._private.internal_api import memory_summary  # Ray has no public API for the plasma total

    address = ray.get_runtime_context().gcs_address
    match = re.search(r"Plasma memory usage (\d+) MiB", memory_summary(address=address, stats_only=True))
    return float(match[1]) if match else 0.0


def env_only_rate(config, agent_steps: int, seed: int = 12345) -> dict[str, float]:
    """The training envs alone (measured on one core through `in_fresh_single_core_process`):
    `train.slots_per_worker` slots, random actions, episodes reset in the same step as in a worker. Returns
    - steps_per_s: agent-steps/s, warm as a long run's workers are with train.preload_scenes (every
      scene's in-memory state built before the clock starts);
    - first_use_ms: median ms to build one scene's in-memory state from the on-disk cache (preload);
    - reset_ms: median ms of a reset into a scene already in memory (start views sensed and fused)."""
    from colmar.env.reconstruction import forget_shared_scene_state
    from colmar.train.rollouts import batched_envs

    envs = batched_envs(replace(config, train=replace(config.train, seed=seed)))
    forget_shared_scene_state()  # measure first uses from the disk cache, not from an earlier call
    first_use = envs.envs[0].preload_scenes()
    for env in envs.envs[1:]:
        env.preload_scenes()
    rng = np.random.default_rng(seed)
    n_actions = envs.envs[0].action_space(envs.agents[0]).n
    width = envs.num_slots * envs.num_agents
    envs.reset()
    steps = max(1, agent_steps // width)
    started = time.perf_counter()
    for _ in range(steps):
        envs.step(rng.integers(n_actions, size=width))
    rate = steps * width / (time.perf_counter() - started)
    resets = []
    for episode in range(20):
        started = time.perf_counter()
        envs.envs[0].reset(seed=episode)
        resets.append(time.perf_counter() - started)
    return {"steps_per_s": rate, "first_use_ms": 1000.0 * float(np.median(first_use)),
            "reset_ms": 1000.0 * float(np.median(resets))}


def run_rollout_benchmark(args) -> int:
    import tempfile
    from pathlib import Path

    import ray

    from cluster.runtime import RayWorkerPool
    from cluster.session import connect
    from colmar.app.bench.common import in_fresh_single_core_process
    from colmar.config import load_config
    from colmar.scenes.prepare import prepare_scenes
    from colmar.scenes.spec import parse_scene_specs
    from colmar.train.config import ExperimentConfig
    from colmar.train.trainer import Trainer

    if args.iterations <= WARMUP_ITERATIONS:
        raise ColmarError(f"--iterations {args.iterations}: the first {WARMUP_ITERATIONS} are warm-up, "
                          f"measure at least {WARMUP_ITERATIONS + 1}")
    # The learner's update is timed on one thread; the run folder is thrown away.
    overrides = [f"ppo.rollout_steps={args.steps}", f"train.slots_per_worker={args.slots}",
                 f"env.num_agents={args.agents}", "env.budget=64", "scenes.train=procedural-train:4",
                 "train.learner_threads=1", "tracking.wandb_mode=disabled", *args.overrides]
    base_config = load_config(ExperimentConfig, None, overrides)
    prepare_scenes(parse_scene_specs(base_config.scenes.train), base_config.env, workers=max(args.workers))
    connect(args.address, max(args.workers))
    results, memory, stages, transfer_ms, cores_used = {}, {}, {}, {}, {}
    update_seconds = []
    for count in args.workers:
        config = load_config(ExperimentConfig, None, [*overrides, f"train.workers={count}"])
        pool = RayWorkerPool(config)
        collect_seconds, steps, stage_rows, wait_seconds, cores = [], 0, [], [], []
        with tempfile.TemporaryDirectory(prefix="colmar-bench-") as run_dir:
            # The trainer's own iteration (broadcast, collect, update), without its logging or checkpoints.
            trainer = Trainer(config, Path(run_dir) / "run", pool=pool)
            for iteration in range(1, args.iterations + 1):
                before = trainer.env_steps
                row = trainer.iterate()
                if iteration > WARMUP_ITERATIONS:
                    collect_seconds.append(row["collect_seconds"])
                    steps += trainer.env_steps - before
                    update_seconds.append(row["update_seconds"])
                    stage_rows.append({k[len("stage_ms/"):]: v for k, v in row.items() if k.startswith("stage_ms/")})
                    wait_seconds.append(row["wait_seconds"])
                    cores.append(row["worker_cores_used"])
                if count == max(args.workers) and iteration in (5, args.iterations):
                    memory[iteration] = object_store_mb()
        results[count] = steps / sum(collect_seconds)
        # Every measured iteration has the same agent-steps: the mean of per-iteration ms is the overall ms.
        stages[count] = {name: float(np.mean([r[name] for r in stage_rows])) for name in stage_rows[0]}
        transfer_ms[count] = 1000.0 * sum(wait_seconds) / steps * count  # per agent-step of one worker
        cores_used[count] = float(np.mean(cores))
        pool.close()
    ray.shutdown()
    # The env alone on one core, as many agent-steps as one worker collected (so as many resets).
    per_worker = (args.iterations - WARMUP_ITERATIONS) * args.steps * args.slots * args.agents
    env_alone = in_fresh_single_core_process(env_only_rate, base_config, per_worker)
    env_only = env_alone["steps_per_s"]

    base, top = min(args.workers), max(args.workers)
    speedup = results[top] / results[base]
    stages_ms = {name: round(ms, 3) for name, ms in stages[base].items()}
    stages_ms["transfer_and_wait"] = round(transfer_ms[base], 3)
    payload = {"env_steps_per_s": {str(k): round(v, 2) for k, v in results.items()},
               "speedup": round(speedup, 3), "learner_update_s": round(float(np.median(update_seconds)), 4),
               "env_only_steps_per_s": round(env_only, 2), "worker_over_env": round(results[base] / env_only, 3),
               "worker_cores_used": {str(k): round(v, 2) for k, v in cores_used.items()},
               "stages_ms": stages_ms, "reset_ms_median": round(env_alone["reset_ms"], 2),
               "scene_first_use_ms_median": round(env_alone["first_use_ms"], 2),
               "object_store_mb_5": memory.get(5), f"object_store_mb_{args.iterations}": memory.get(args.iterations),
               "object_store_mb_50": memory.get(args.iterations) if args.iterations == 50 else None,
               "iterations": args.iterations, "steps": args.steps, "slots": args.slots, "agents": args.agents,
               **machine_description()}
    rows = [(f"{k} worker(s)", f"{v:8.1f} agent-steps/s (collection only; {cores_used[k]:.2f} cores used per worker)")
            for k, v in results.items()]
    rows += [("env only (1 core)", f"{env_only:8.1f} agent-steps/s (random actions, no policy)"),
             ("reset, scene in memory", f"{env_alone['reset_ms']:8.1f} ms (median of 20; target <= 50)"),
             ("scene first use", f"{env_alone['first_use_ms']:8.1f} ms (median; from the disk cache)"),
             ("worker / env only", f"{results[base] / env_only:.2f} ({base} worker; target >= 0.85)"),
             ("speedup", f"{speedup:.2f}x ({top} over {base}; target >= 1.85)"),
             ("learner update", f"{payload['learner_update_s'] * 1000:.0f} ms / iteration (median)"),
             ("object store", f"{memory.get(5)} MiB after 5, {memory.get(args.iterations)} MiB after "
                              f"{args.iterations} iterations ({top} workers)")]
    rows += [(f"  {name}", f"{ms:6.2f} ms / agent-step ({base} worker)") for name, ms in stages_ms.items()]
    if args.figure:
        import json
        from pathlib import Path

        from colmar.app.bench.figures import stage_bars

        bars = {}
        if args.before:
            before = json.loads(Path(args.before).read_text())
            bars[before.get("label", "before")] = before["stages_ms"]
        bars[f"this run ({base} worker)"] = stages_ms
        stage_bars(bars, args.figure, "where one agent-step's time goes (rollout worker)")
        rows.append(("figure", str(args.figure)))
    report("rollout benchmark", rows, payload, args.json)
    return 0
