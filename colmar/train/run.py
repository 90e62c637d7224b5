"""`colmar train`: resolve the config, pick the worker pool, run the trainer."""

from __future__ import annotations

import sys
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
        if not (run_dir / "config.yaml").is_file():
            raise ConfigError(f"--resume {run_dir}: not a run directory (no config.yaml; `colmar train` writes one "
                              f"in the run directory it prints)")
        return load_config(ExperimentConfig, run_dir / "config.yaml", overrides), run_dir
    config = load_config(ExperimentConfig, args.config, overrides)
    run_dir = Path(args.run_dir) if args.run_dir else Path("runs") / time.strftime("%Y%m%d-%H%M%S")
    return config, run_dir


def make_pool(config: ExperimentConfig, address: str | None = None):
    if config.train.workers == 0:
        return None  # the trainer collects in its own process
    from cluster.runtime import RayWorkerPool

    return RayWorkerPool(config, address=address)


def make_evaluations(config: ExperimentConfig, run_dir: Path, address: str | None = None):
    """The trainer's evaluation hook (None when train.eval_every is 0); starts the service if none runs."""
    if not config.train.eval_every:
        return None
    from colmar.ray_session import connect, joins_cluster
    from services.submitter import TrainingEvaluations

    connect(address, max(1.0, config.train.workers * config.train.worker_cpus))
    return TrainingEvaluations(config, run_dir, private_cluster=not joins_cluster(address))


def finish_evaluations(evaluations, show_progress: bool = True) -> list[dict]:
    """With a private Ray the service ends with this process: wait for its jobs, if the config says so."""
    if evaluations is None:
        return []
    if not (evaluations.private_cluster and evaluations.config.evaluation.wait_at_end):
        if evaluations.submitted:
            print(f"evaluation jobs queued: {', '.join(evaluations.submitted)} (see `colmar service status`)")
        return []
    finished = evaluations.wait(show_progress)
    for entry in finished:
        where = entry["result"]["out"] if entry["state"] == "done" else "failed; `colmar service show` has why"
        print(f"evaluation {entry['id']}: {entry['state']}, {where}")
    return finished


def prepare_training_scenes(config: ExperimentConfig, show_progress: bool = True) -> None:
    """Every derived artefact of the training split on disk before the first iteration (one process per
    rollout worker), so that no observable set is computed inside a timed iteration."""
    from colmar.scenes.prepare import prepare_with_progress
    from colmar.scenes.spec import parse_scene_specs

    sources = parse_scene_specs(config.scenes.train)
    started = time.perf_counter()
    prepare_with_progress(sources, config.env, max(1, config.train.workers), show_progress,
                          label=f"preparing {len(sources)} training scenes")
    if show_progress:
        print(f"training scenes ready: {len(sources)} in {time.perf_counter() - started:.1f} s", file=sys.stderr)


def train_from_cli(args) -> int:
    config, run_dir = resolve_config(args)
    prepare_training_scenes(config, show_progress=not args.quiet)
    pool = make_pool(config, args.address)
    evaluations = make_evaluations(config, run_dir, args.address)
    trainer = Trainer(config, run_dir, resume=bool(args.resume), pool=pool, evaluation_hook=evaluations)
    if trainer.iteration >= config.train.iterations:
        print(f"{run_dir}: already at iteration {trainer.iteration} of {config.train.iterations}, nothing to train "
              f"(`--iterations N` trains on to N)", file=sys.stderr)
    trainer.run(show_progress=not args.quiet)
    print(f"run directory: {run_dir.resolve()} (iteration {trainer.iteration}, {trainer.env_steps:,} agent-steps)")
    finish_evaluations(evaluations, show_progress=not args.quiet)
    return 0
