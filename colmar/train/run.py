"""`colmar train`: resolve the config, pick the worker pool, run the trainer."""

from __future__ import annotations

import time
from pathlib import Path

from colmar.config import load_config
from colmar.errors import ConfigError
from colmar.train.config import ExperimentConfig
from colmar.train.trainer import Trainer


def resolve_config(args) -> tuple[ExperimentConfig, Path]:
    overrides = list(args.overrides)
    if args.workers is not None:
        overrides.append(f"train.workers={args.workers}")
    if args.iterations is not None:
        overrides.append(f"train.iterations={args.iterations}")
    if args.resume:
        run_dir = Path(args.resume)
        if args.config:
            raise ConfigError("--resume takes the run's own config.yaml; drop --config")
        return load_config(ExperimentConfig, run_dir / "config.yaml", overrides), run_dir
    config = load_config(ExperimentConfig, args.config, overrides)
    run_dir = Path(args.run_dir) if args.run_dir else Path("runs") / time.strftime("%Y%m%d-%H%M%S")
    return config, run_dir


def make_pool(config: ExperimentConfig, address: str | None = None):
    if config.train.workers == 0:
        return None  # the trainer collects in its own process
    from cluster.runtime import RayWorkerPool

    return RayWorkerPool(config, address=address)


def train_from_cli(args) -> int:
    config, run_dir = resolve_config(args)
    trainer = Trainer(config, run_dir, resume=bool(args.resume), pool=make_pool(config, args.address))
    trainer.run(show_progress=not args.quiet)
    print(f"run directory: {run_dir.resolve()} (iteration {trainer.iteration}, {trainer.env_steps:,} agent-steps)")
    return 0
