"""Evaluation episodes as Ray tasks: the executor `colmar.eval.run_evaluation` takes for `--workers K`."""

from __future__ import annotations

from typing import Callable

from cluster.session import connect
from colmar.env import EnvConfig
from colmar.eval.plan import Episode
from colmar.eval.protocol import run_one


def _episode_task(episode: Episode, base: EnvConfig) -> tuple[dict, list]:
    return run_one(episode, base)


def ray_executor(workers: int) -> Callable | None:
    """An executor running each episode as a one-CPU Ray task on at most `workers` CPUs of a private Ray
    (or of the Ray this process already joined); results in episode order. None for 0 workers: the
    episodes then run one after another in the caller's process, and Ray is never imported."""
    if not workers:
        return None

    def run(episodes: list[Episode], base: EnvConfig, done: Callable[[int, tuple], None]) -> list:
        import ray

        was_running = ray.is_initialized()
        connect(None, workers, log_to_driver=False)
        try:
            task = ray.remote(num_cpus=1, max_retries=2)(_episode_task)
            base_ref = ray.put(base)
            refs = [task.remote(episode, base_ref) for episode in episodes]
            position = {ref: i for i, ref in enumerate(refs)}
            results: list = [None] * len(refs)
            pending = list(refs)
            while pending:
                ready, pending = ray.wait(pending, num_returns=1)
                for ref in ready:
                    index = position[ref]
                    results[index] = ray.get(ref)
                    done(index, results[index])
            return results
        finally:
            if not was_running:
                ray.shutdown()

    run.where = f"on Ray ({workers} workers)"
    return run
