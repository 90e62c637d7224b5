"""`colmar bench rollout`: collection throughput for 1 and 2 rollout workers in one run, next to the
env-only rate measured in the same run (same scenes, team, sensor and episode length, random actions,
no policy, one core), where each worker's time goes per agent-step (colmar.stages), the learner
update time, and object-store memory after 5 and after N iterations (a leak check of broadcast
weights and fragments).

Every worker count collects with the same weights, the initial policy's, broadcast once: a policy that
learned during the benchmark would move through its scenes differently (an explored map costs more to
fuse and cast), so 1 and 2 workers would not be timed on the same work. With fixed weights worker 0 collects
the very same fragments at every count (checked: `same_work`). The learner's update is timed on each
collected batch; its weights are never broadcast."""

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
    from colmar.stages import fragment_stage_ms
    from colmar.train.trainer import Trainer, barrier_wait_seconds, batch_from_fragments

    if args.iterations <= WARMUP_ITERATIONS:
        raise ColmarError(f"--iterations {args.iterations}: the first {WARMUP_ITERATIONS} are warm-up, "
                          f"measure at least {WARMUP_ITERATIONS + 1}")
    # The learner's update is timed on one thread.
    overrides = [f"ppo.rollout_steps={args.steps}", f"train.slots_per_worker={args.slots}",
                 f"env.num_agents={args.agents}", "env.budget=64", "scenes.train=procedural-train:4",
                 "train.learner_threads=1", "tracking.wandb_mode=disabled", *args.overrides]
    base_config = load_config(ExperimentConfig, None, overrides)
    prepare_scenes(parse_scene_specs(base_config.scenes.train), base_config.env, workers=max(args.workers))
    connect(args.address, max(args.workers))
    results, memory, stages, transfer_ms, cores_used, own_rate = {}, {}, {}, {}, {}, {}
    update_seconds = []
    worker_zero_actions = {}  # each count's worker-0 actions, to check every count collected the same work
    for count in args.workers:
        config = load_config(ExperimentConfig, None, [*overrides, f"train.workers={count}"])
        pool = RayWorkerPool(config)
        # Per measured iteration only what is reported: a kept fragment would pin its object-store copy.
        collect_seconds, steps, stage_rows, waits, cores, own_rates = [], 0, [], [], [], []
        with tempfile.TemporaryDirectory(prefix="colmar-bench-") as run_dir:
            learner = Trainer(config, Path(run_dir) / "run", pool=pool).learner  # its run folder is thrown away
            pool.broadcast(learner.get_weights(), 0)
            actions = []
            for iteration in range(1, args.iterations + 1):
                started = time.perf_counter()
                collection = pool.collect(args.steps)
                seconds = time.perf_counter() - started
                fragments = collection.fragments
                actions += [f.actions.copy() for f in fragments if f.worker_index == 0]
                update = learner.update(batch_from_fragments(fragments, config.ppo))["update_seconds"]
                if iteration > WARMUP_ITERATIONS:
                    collect_seconds.append(seconds)
                    steps += sum(f.agent_steps for f in fragments)
                    update_seconds.append(update)
                    stage_rows.append(fragment_stage_ms(fragments))
                    waits.append(barrier_wait_seconds(fragments, seconds))
                    cores.append(float(np.mean([f.cores_used for f in fragments])))
                    own_rates += [f.steps_per_s for f in fragments]
                del collection, fragments
                if count == max(args.workers) and iteration in (5, args.iterations):
                    memory[iteration] = object_store_mb()
        worker_zero_actions[count] = np.concatenate(actions)
        results[count] = steps / sum(collect_seconds)
        # Every measured iteration has the same agent-steps: the mean of per-iteration ms is the overall ms.
        names = sorted(set().union(*stage_rows))
        stages[count] = {name: float(np.mean([row.get(name, 0.0) for row in stage_rows])) for name in names}
        transfer_ms[count] = 1000.0 * sum(waits) / steps * count  # per agent-step of one worker
        own_rate[count] = float(np.mean(own_rates))
        cores_used[count] = float(np.mean(cores))
        pool.close()
    ray.shutdown()
    # The env alone on one core, as many agent-steps as one worker collected (so as many resets).
    per_worker = (args.iterations - WARMUP_ITERATIONS) * args.steps * args.slots * args.agents
    env_alone = in_fresh_single_core_process(env_only_rate, base_config, per_worker)
    env_only = env_alone["steps_per_s"]

    base, top = min(args.workers), max(args.workers)
    speedup = results[top] / results[base]
    same_work = all(np.array_equal(worker_zero_actions[base], actions) for actions in worker_zero_actions.values())
    stages_ms = {name: round(ms, 3) for name, ms in stages[base].items()}
    stages_ms["transfer_and_wait"] = round(transfer_ms[base], 3)
    payload = {"env_steps_per_s": {str(k): round(v, 2) for k, v in results.items()},
               "speedup": round(speedup, 3), "learner_update_s": round(float(np.median(update_seconds)), 4),
               "env_only_steps_per_s": round(env_only, 2), "worker_over_env": round(results[base] / env_only, 3),
               "worker_cores_used": {str(k): round(v, 2) for k, v in cores_used.items()},
               "worker_own_steps_per_s": {str(k): round(v, 2) for k, v in own_rate.items()},
               "stages_ms": stages_ms, "same_work": same_work, "reset_ms_median": round(env_alone["reset_ms"], 2),
               "scene_first_use_ms_median": round(env_alone["first_use_ms"], 2),
               "object_store_mb_5": memory.get(5), f"object_store_mb_{args.iterations}": memory.get(args.iterations),
               "object_store_mb_50": memory.get(args.iterations) if args.iterations == 50 else None,
               "iterations": args.iterations, "steps": args.steps, "slots": args.slots, "agents": args.agents,
               **machine_description()}
    rows = [(f"{k} worker(s)", f"{v:8.1f} agent-steps/s (collection only; each worker {own_rate[k]:.1f} on its own "
                               f"clock, {cores_used[k]:.2f} cores used)") for k, v in results.items()]
    rows += [("env only (1 core)", f"{env_only:8.1f} agent-steps/s (random actions, no policy)"),
             ("reset, scene in memory", f"{env_alone['reset_ms']:8.1f} ms (median of 20; target <= 50)"),
             ("scene first use", f"{env_alone['first_use_ms']:8.1f} ms (median; from the disk cache)"),
             ("worker / env only", f"{results[base] / env_only:.2f} ({base} worker; target >= 0.85)"),
             ("speedup", f"{speedup:.2f}x ({top} over {base}; target >= 1.85)"),
             ("same work", f"{same_work} (worker 0 took the same actions at every worker count)"),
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
