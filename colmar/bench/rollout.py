"""`colmar bench rollout`: collection throughput for 1 and 2 rollout workers in one run,
learner update time, and object-store memory after 5 and after N iterations (a leak check
of broadcast weights and fragments)."""

from __future__ import annotations

import re
import time

import numpy as np

from colmar.bench.common import machine_description, report
from colmar.errors import ColmarError

WARMUP_ITERATIONS = 2  # scene loading and first-cast allocations


def object_store_mb() -> float:
    from ray._private.internal_api import memory_summary

    match = re.search(r"Plasma memory usage (\d+) MiB", memory_summary(stats_only=True))
    return float(match[1]) if match else 0.0


def run_rollout_benchmark(args) -> int:
    import ray
    import torch

    from cluster.runtime import RayWorkerPool
    from colmar.config import load_config
    from colmar.ray_session import connect
    from colmar.rl import Learner
    from colmar.train.config import ExperimentConfig
    from colmar.train.rollouts import build_policy
    from colmar.train.trainer import batch_from_fragments

    if args.iterations <= WARMUP_ITERATIONS:
        raise ColmarError(f"--iterations {args.iterations}: the first {WARMUP_ITERATIONS} are warm-up, "
                          f"measure at least {WARMUP_ITERATIONS + 1}")
    torch.set_num_threads(1)
    overrides = [f"ppo.rollout_steps={args.steps}", f"train.slots_per_worker={args.slots}",
                 f"env.num_agents={args.agents}", "env.budget=64", "scenes.train=procedural-train:4", *args.overrides]
    connect(args.address, max(args.workers))
    results, memory = {}, {}
    update_seconds = []
    for count in args.workers:
        config = load_config(ExperimentConfig, None, [*overrides, f"train.workers={count}"])
        ppo = config.ppo
        learner = Learner(build_policy(config), ppo, "cpu", seed=0)
        pool = RayWorkerPool(config)
        collect_times, steps = [], 0
        for iteration in range(1, args.iterations + 1):
            pool.broadcast(learner.get_weights(), learner.updates)
            started = time.perf_counter()
            collection = pool.collect(ppo.rollout_steps, learner.updates)
            elapsed = time.perf_counter() - started
            stats = learner.update(batch_from_fragments(collection.fragments, ppo))
            if iteration > WARMUP_ITERATIONS:
                collect_times.append(elapsed)
                steps += sum(f.agent_steps for f in collection.fragments)
                update_seconds.append(stats["update_seconds"])
            del collection
            if count == max(args.workers) and iteration in (5, args.iterations):
                memory[iteration] = object_store_mb()
        results[count] = steps / sum(collect_times)
        pool.close()
    ray.shutdown()
    base = min(args.workers)
    speedup = results[max(args.workers)] / results[base]
    payload = {"env_steps_per_s": {str(k): round(v, 2) for k, v in results.items()},
               "speedup": round(speedup, 3), "learner_update_s": round(float(np.median(update_seconds)), 4),
               "object_store_mb_5": memory.get(5), f"object_store_mb_{args.iterations}": memory.get(args.iterations),
               "object_store_mb_50": memory.get(args.iterations) if args.iterations == 50 else None,
               "iterations": args.iterations, "steps": args.steps, "slots": args.slots, "agents": args.agents,
               **machine_description()}
    rows = [(f"{k} worker(s)", f"{v:8.1f} agent-steps/s (collection only)") for k, v in results.items()]
    rows += [("speedup", f"{speedup:.2f}x ({max(args.workers)} over {base})"),
             ("learner update", f"{payload['learner_update_s'] * 1000:.0f} ms / iteration (median)"),
             ("object store", f"{memory.get(5)} MiB after 5, {memory.get(args.iterations)} MiB after "
                              f"{args.iterations} iterations ({max(args.workers)} workers)")]
    report("rollout benchmark", rows, payload, args.json)
    return 0
