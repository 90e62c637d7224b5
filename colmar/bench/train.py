"""`colmar bench train`: agent-steps/s of `colmar train` end to end (collection, update, broadcast,
logging, checkpoints) next to the single-core env-only rate measured in the same run."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

from colmar.bench.common import machine_description, report
from colmar.errors import ColmarError

WARMUP_ITERATIONS = 2  # Ray start-up, the first visit of each scene


def run_train_benchmark(args) -> int:
    import torch

    from colmar.bench.common import limit_threads
    from colmar.bench.rollout import env_only_rate
    from colmar.config import load_config
    from colmar.train.config import ExperimentConfig
    from colmar.train.run import make_pool, prepare_training_scenes
    from colmar.train.trainer import Trainer

    if args.iterations <= WARMUP_ITERATIONS:
        raise ColmarError(f"--iterations {args.iterations}: the first {WARMUP_ITERATIONS} are warm-up, "
                          f"measure at least {WARMUP_ITERATIONS + 1}")
    config = load_config(ExperimentConfig, args.config,
                         [f"train.iterations={args.iterations}", "train.eval_every=0", "tracking.wandb_mode=disabled",
                          *args.overrides])
    prepare_training_scenes(config, show_progress=False)
    with tempfile.TemporaryDirectory(prefix="colmar-bench-train-") as run_dir:
        Trainer(config, run_dir, pool=make_pool(config, args.address)).run(show_progress=False)
        lines = [json.loads(line) for line in (Path(run_dir) / "metrics.jsonl").read_text().splitlines()]
    first, last = lines[WARMUP_ITERATIONS - 1], lines[-1]
    train_rate = (last["env_steps"] - first["env_steps"]) / (last["time"] - first["time"])
    import ray
    if ray.is_initialized():
        ray.shutdown()
    machine = machine_description()  # before the pinning below
    limit_threads(1)
    torch.set_num_threads(1)
    env_only = env_only_rate(config, last["env_steps"] - first["env_steps"])["steps_per_s"]
    payload = {"train_steps_per_s": round(train_rate, 2), "env_only_steps_per_s": round(env_only, 2),
               "train_over_env": round(train_rate / env_only, 3), "iterations": args.iterations,
               "config": args.config, "overrides": args.overrides, "workers": config.train.workers,
               "mode": config.train.mode, **machine}
    rows = [("colmar train", f"{train_rate:8.1f} agent-steps/s end to end (iterations {WARMUP_ITERATIONS + 1}-"
                             f"{args.iterations}, {config.train.workers} workers, mode {config.train.mode})"),
            ("env only (1 core)", f"{env_only:8.1f} agent-steps/s (random actions, no policy)"),
            ("train / env only", f"{train_rate / env_only:.2f} (target on 2 cores: >= 1.5)")]
    report("train benchmark", rows, payload, args.json)
    return 0
