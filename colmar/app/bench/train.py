"""`colmar bench train`: agent-steps/s of `colmar train` end to end (collection, update, broadcast,
logging, checkpoints) next to the single-core env-only rate measured in the same run (before and after the
training), where the machine's cores went meanwhile (colmar.app.bench.cores: the rollout workers, the trainer's
process, Ray's own, idle), and with `--rllib` next to RLlib's PPO on the same config through
`colmar.integrations.rllib`."""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

from colmar.app.bench.common import machine_description, report
from colmar.app.bench.cores import CoreUseSampler
from colmar.errors import ColmarError

WARMUP_ITERATIONS = 2  # Ray start-up, the first visit of each scene


def run_train_benchmark(args) -> int:
    from colmar.app.bench.common import in_fresh_single_core_process
    from colmar.app.bench.rollout import env_only_rate
    from colmar.app.train import make_pool, prepare_training_scenes
    from colmar.config import load_config
    from colmar.train.config import ExperimentConfig
    from colmar.train.trainer import Trainer

    if args.iterations <= WARMUP_ITERATIONS:
        raise ColmarError(f"--iterations {args.iterations}: the first {WARMUP_ITERATIONS} are warm-up, "
                          f"measure at least {WARMUP_ITERATIONS + 1}")
    config = load_config(ExperimentConfig, args.config,
                         [f"train.iterations={args.iterations}", "train.eval_every=0", "tracking.wandb_mode=disabled",
                          *args.overrides])
    prepare_training_scenes(config, show_progress=False)
    # The machine's speed drifts by 10-20 % within minutes (docs/results.md): the env-only rate is measured
    # before and after the training, on half the training's agent-steps each, and their mean is the baseline.
    measured_steps = config.agent_steps_per_update() * (args.iterations - WARMUP_ITERATIONS)
    env_before = in_fresh_single_core_process(env_only_rate, config, measured_steps // 2)["steps_per_s"]
    with tempfile.TemporaryDirectory(prefix="colmar-bench-train-") as run_dir, CoreUseSampler() as core_use:
        Trainer(config, run_dir, pool=make_pool(config, args.address)).run(show_progress=False)
        lines = [json.loads(line) for line in (Path(run_dir) / "metrics.jsonl").read_text().splitlines()]
    first, last = lines[WARMUP_ITERATIONS - 1], lines[-1]
    train_rate = (last["env_steps"] - first["env_steps"]) / (last["time"] - first["time"])
    # Rollout workers of a joined cluster run elsewhere: this machine's processes would not tell their share.
    cores = None if args.address else core_use.cores_between(first["time"], last["time"])
    import ray
    if ray.is_initialized():
        ray.shutdown()
    rllib = rllib_rate(config, args.iterations) if args.rllib else None
    env_after = in_fresh_single_core_process(env_only_rate, config, measured_steps // 2)["steps_per_s"]
    env_only = (env_before + env_after) / 2
    payload = {"train_steps_per_s": round(train_rate, 2), "env_only_steps_per_s": round(env_only, 2),
               "env_only_before_steps_per_s": round(env_before, 2), "env_only_after_steps_per_s": round(env_after, 2),
               "train_over_env": round(train_rate / env_only, 3), "iterations": args.iterations,
               "config": args.config, "overrides": args.overrides, "workers": config.train.workers,
               "mode": config.train.mode, **machine_description()}
    rows = [("colmar train", f"{train_rate:8.1f} agent-steps/s end to end (iterations {WARMUP_ITERATIONS + 1}-"
                             f"{args.iterations}, {config.train.workers} workers, mode {config.train.mode})"),
            ("env only (1 core)", f"{env_only:8.1f} agent-steps/s (random actions, no policy; {env_before:.1f} "
                                  f"before the training, {env_after:.1f} after)"),
            ("train / env only", f"{train_rate / env_only:.2f} (target on 2 cores: >= 1.5)")]
    if cores is not None:
        payload["cores_used"] = {role: round(value, 3) for role, value in cores.items()}
        rows.append(("cores used", ", ".join(f"{role} {value:.2f}" for role, value in cores.items())
                     + f" (of {core_use.machine_cores})"))
        if cores["rollout_workers"] > 0:  # 0 with --workers 0: the trainer's process collects
            per_core = train_rate / cores["rollout_workers"]
            payload.update(worker_steps_per_core_s=round(per_core, 2), worker_core_over_env=round(per_core / env_only, 3))
            rows.append(("per worker core-s", f"{per_core:8.1f} agent-steps ({per_core / env_only:.2f} x env only: "
                                              "the policy forward, packing, the workers sharing the machine)"))
    if rllib is not None:
        payload.update(rllib_steps_per_s=round(rllib, 2), train_over_rllib=round(train_rate / rllib, 3))
        rows[1:1] = [("RLlib PPO", f"{rllib:8.1f} agent-steps/s end to end (same config, iterations "
                                   f"{WARMUP_ITERATIONS + 1}-{args.iterations})"),
                     ("colmar / RLlib", f"{train_rate / rllib:.2f}")]
    report("train benchmark", rows, payload, args.json)
    return 0


def rllib_rate(config, iterations: int) -> float:
    """Agent-steps/s of RLlib's PPO on `config` (`colmar.integrations.rllib.ppo_config`: the same env,
    network, batch and epochs) over iterations WARMUP_ITERATIONS + 1 .. `iterations`, on a private local Ray."""
    try:
        from colmar.integrations.rllib import SHARED_POLICY, ppo_config
    except ImportError as error:
        raise ColmarError(f"--rllib needs RLlib ({error}): pip install 'colmar[rllib]', or run from the venv "
                          f"`make test-rllib` builds (.venv-rllib)") from None
    import ray

    from cluster.session import connect

    connect(num_cpus=max(1, config.train.workers) * config.train.worker_cpus + 1)
    try:
        algo = ppo_config(config).build_algo()
        marks = []
        for _ in range(iterations):
            result = algo.train()
            marks.append((time.perf_counter(), result["env_runners"]["num_module_steps_sampled_lifetime"][SHARED_POLICY]))
        algo.stop()
    finally:
        ray.shutdown()
    (start, first_steps), (end, last_steps) = marks[WARMUP_ITERATIONS - 1], marks[-1]
    return (last_steps - first_steps) / (end - start)
