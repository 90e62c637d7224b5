"""`colmar train`: resolve the config, pick the worker pool, run the trainer."""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from colmar.config import load_config
from colmar.errors import ClusterLost, ConfigError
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
    from cluster.session import connect, joins_cluster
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
    if config.train.workers and not getattr(args, "supervised", False):
        return supervise_training(args, run_dir)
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


# Exit codes with which the trainer's process has said itself what happened (done, bad input, the
# cluster went away, Ctrl-C): anything else ended it from outside.
REPORTED_EXITS = (0, 2, 3, 130)


def supervise_training(args, run_dir: Path) -> int:
    """With Ray workers the trainer runs in a child process that this one watches: Ray ends a driver
    outright (exit code 1, no Python handler runs) when the node it is attached to loses its raylet or
    object store, e.g. when the cluster's head stops; only a process outside Ray can then say so, and how
    to go on."""
    import multiprocessing
    import signal

    # The command's own values only: its handler and parser stay here.
    child_args = argparse.Namespace(**{key: value for key, value in vars(args).items()
                                       if key not in ("handler", "command_parser")}, supervised=True)
    if not args.resume:
        child_args.run_dir = str(run_dir)  # the default name carries the time: decide it once
    child = multiprocessing.get_context("spawn").Process(target=_supervised_train, args=(child_args,),
                                                         name="colmar-trainer")
    child.start()  # before this process ignores SIGINT: the child must not inherit that
    # Ctrl-C reaches the child from the terminal itself; a SIGTERM to this process is passed on.
    previous = {signal.SIGINT: signal.signal(signal.SIGINT, signal.SIG_IGN),
                signal.SIGTERM: signal.signal(signal.SIGTERM, lambda *_: child.terminate())}
    try:
        child.join()
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
    if child.exitcode in REPORTED_EXITS:
        return child.exitcode
    return _report_ended_trainer(child.exitcode, run_dir, args.address or os.environ.get("RAY_ADDRESS"))


def _supervised_train(args) -> None:
    from colmar.app.cli import run_handler

    sys.exit(run_handler(train_from_cli, args))


def _report_ended_trainer(exitcode: int, run_dir: Path, address: str | None) -> int:
    from colmar.train.checkpoint import list_checkpoints

    how = f"killed by signal {-exitcode}" if exitcode < 0 else f"exit code {exitcode}"
    lost = address and stops_answering(address)
    cluster = f"; the Ray cluster at {address} does not answer: it went away" if lost else ""
    metrics = run_dir / "metrics.jsonl"
    done = len(metrics.read_text().splitlines()) if metrics.is_file() else 0
    saved = list_checkpoints(run_dir)
    resume = (f"`colmar train --resume {run_dir}` continues from {saved[-1].name}" if saved
              else "no checkpoint was written yet: start the run again")
    print(f"colmar: error: the training process ended after iteration {done} ({how}){cluster}; {resume}",
          file=sys.stderr)
    return ClusterLost.exit_code


def stops_answering(address: str, watch_s: float = 10.0) -> bool:
    """Whether the cluster at `address` stops answering within `watch_s`: a head that is stopping loses its
    raylet (which ends the driver) seconds before its GCS port closes, so one check right away can miss it."""
    import time

    from cluster.session import connection_error

    deadline = time.monotonic() + watch_s
    while connection_error(address, timeout_s=1.0) is None:
        if time.monotonic() > deadline:
            return False
        time.sleep(0.5)
    return True
