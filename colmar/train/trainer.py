"""The synchronized PPO loop: broadcast -> collect -> update -> log -> checkpoint.

The same loop runs every mode; only the worker pool differs. `LocalWorkers`
collects in the trainer's own process (`--workers 0`); the Ray pool in
`cluster/` hosts rollout-worker actors. The learner never sees which.

Run directory:
    config.yaml        the resolved config
    metrics.jsonl      one JSON object per iteration
    checkpoints/       ckpt_<iteration>.pt, the last K
    wandb/             W&B's offline (or online) run files
    figures/           `colmar plot` output
"""

from __future__ import annotations

import json
import os
import secrets
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np
import torch

from colmar import jsonout
from colmar.config import save_config, to_dict
from colmar.env.reconstruction import REWARD_TERMS
from colmar.errors import ClusterLost, ColmarError, ConfigError
from colmar.rl import Learner, PPOConfig, RolloutBatch
from colmar.scheduling import request_cpu_slice
from colmar.stages import fragment_stage_ms
from colmar.train import checkpoint as ckpt
from colmar.train.config import ExperimentConfig
from colmar.train.rollouts import Fragment, RolloutCollector, build_policy
from colmar.train.tracking import Tracker

EPISODE_WINDOW = 20  # episode statistics are running means over the last 20 finished episodes


@dataclass
class Collection:
    fragments: list[Fragment]
    events: list[dict] = field(default_factory=list)  # e.g. {"event": "worker_failed", "worker": 1, ...}
    stale: int = 0  # fragments dropped for being older than the lag bound (async mode)


class WorkerPool(Protocol):
    size: int  # rollout workers: the length of `states()`

    def broadcast(self, weights: dict[str, torch.Tensor], version: int) -> None: ...

    def collect(self, steps: int) -> Collection:
        """Sync mode: one fragment from every worker, collected with the broadcast weights."""

    def gather(self, steps: int, count: int, oldest_version: int) -> Collection:
        """Async mode: the first `count` fragments of policy version >= oldest_version to arrive; every worker
        that delivers starts its next fragment at once with the latest broadcast weights."""

    def states(self) -> list[dict]:
        """Every worker's collector state (RolloutCollector.state), in worker order: saved with a checkpoint."""

    def restore(self, states: list[dict]) -> None:
        """Put every worker back to a saved state (a resumed run continues exactly)."""

    def close(self) -> None: ...


class LocalWorkers:
    """All rollouts in the trainer's process: for debugging, tests and `--workers 0`."""

    size = 1

    def __init__(self, config: ExperimentConfig):
        self.collector = RolloutCollector(config, worker_index=0)

    def broadcast(self, weights, version: int) -> None:
        self.collector.set_weights(weights, version)

    def collect(self, steps: int) -> Collection:
        return Collection([self.collector.collect(steps)])

    def gather(self, steps: int, count: int, oldest_version: int) -> Collection:
        return Collection([self.collector.collect(steps) for _ in range(count)])  # one process: never stale

    def states(self) -> list[dict]:
        return [self.collector.state()]

    def restore(self, states: list[dict]) -> None:
        self.collector.restore(states[0])

    def close(self) -> None:
        pass


def resolve_device(name: str) -> str:
    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda" and not torch.cuda.is_available():
        raise ColmarError("train.device=cuda, but torch sees no CUDA device")
    return name


def batch_from_fragments(fragments: list[Fragment], ppo: PPOConfig) -> RolloutBatch:
    """Concatenate fragments along the column axis and compute GAE."""
    def cat(name):
        return torch.from_numpy(np.concatenate([getattr(f, name) for f in fragments], axis=1))
    observations = {key: torch.from_numpy(np.concatenate([f.observations[key] for f in fragments], axis=1))
                    for key in fragments[0].observations}
    last_values = torch.from_numpy(np.concatenate([f.last_values for f in fragments]))
    teacher_actions = cat("teacher_actions") if fragments[0].teacher_actions is not None else None
    return RolloutBatch.from_time_major(observations, cat("actions"), cat("logprobs"), cat("values"), cat("rewards"),
                                        cat("terminated"), cat("truncated"), cat("bootstrap_values"), last_values,
                                        ppo.gamma, ppo.gae_lambda, teacher_actions)


def barrier_wait_seconds(fragments: list[Fragment], collect_seconds: float) -> float:
    """Seconds of a collection beyond the slowest worker's own: broadcast, scheduling, transfer."""
    return max(0.0, collect_seconds - max(f.collect_seconds for f in fragments))


def _mean(values) -> float | None:
    values = [v for v in values if v is not None and np.isfinite(v)]
    return float(np.mean(values)) if values else None


class Trainer:
    def __init__(self, config: ExperimentConfig, run_dir: str | Path, resume: bool = False,
                 pool: WorkerPool | None = None, evaluation_hook=None):
        self.config, self.run_dir = config, Path(run_dir)
        self.ppo = config.ppo
        torch.set_num_threads(config.train.learner_threads or len(os.sched_getaffinity(0)))
        request_cpu_slice(config.train.cpu_slice_ms)  # the learner's turns beside a worker on its core
        torch.manual_seed(config.train.seed)
        np.random.seed(config.train.seed)
        self.device = resolve_device(config.train.device)
        if config.teacher.deviation_weight and config.policy.hint == "none":
            raise ConfigError("teacher.deviation_weight > 0 needs policy.hint: the reward is for leaving the "
                              "planner's hint")
        if config.policy.actions == "frontier-goals" and config.teacher.method not in ("none", "oracle"):
            raise ConfigError(f"teacher.method: {config.teacher.method} gives primitives; policy.actions: "
                              "frontier-goals picks goals (its teacher is oracle, the GT goal chooser, or none)")
        self.learner = Learner(build_policy(config), self.ppo, self.device, seed=config.train.seed,
                               total_updates=config.train.iterations)
        self.iteration, self.env_steps = 0, 0
        self.skipped_in_a_row = 0
        self.episodes: deque[dict] = deque(maxlen=EPISODE_WINDOW)
        self.run_id = secrets.token_hex(4)
        self.collector_states: list[dict] | None = None  # a resumed run's saved worker states, restored in run()
        if resume:
            self._resume()
        else:
            if config.train.init_from:
                self._init_weights(config.train.init_from)
            self._create_run_dir()
        self.pool = pool
        self.evaluation_hook = evaluation_hook

    # ------------------------------------------------------------ run directory
    def _create_run_dir(self) -> None:
        if (self.run_dir / "metrics.jsonl").exists():
            raise ColmarError(f"{self.run_dir}: already holds a run; pass --resume {self.run_dir} or another --run-dir")
        self.run_dir.mkdir(parents=True, exist_ok=True)
        save_config(self.config, self.run_dir / "config.yaml")
        (self.run_dir / "metrics.jsonl").touch()

    def _resume(self) -> None:
        payload = ckpt.load_checkpoint(ckpt.latest_checkpoint(self.run_dir))
        self.learner.load_state_dict(payload["learner"])
        self.iteration, self.env_steps = int(payload["iteration"]), int(payload["env_steps"])
        self.run_id = payload["wandb_run_id"]
        self.episodes.extend(json.loads(payload["episodes_json"]))
        ckpt.restore_rng_states(payload["rng"])
        self.collector_states = payload.get("collectors")  # absent from checkpoints written before exact resume
        # Iterations logged after that checkpoint are redone: drop them so the log has no duplicates.
        metrics = self.run_dir / "metrics.jsonl"
        kept = [line for line in metrics.read_text().splitlines()
                if line.strip() and json.loads(line)["iteration"] <= self.iteration]
        metrics.write_text("".join(line + "\n" for line in kept))
        save_config(self.config, self.run_dir / "config.yaml")  # what a resume overrides (--iterations) it now follows

    def _init_weights(self, path: str) -> None:
        weights = ckpt.load_checkpoint(path)["learner"]["model"]
        own = self.learner.model.state_dict()
        # A layer that starts at zero (policy.view_gains' scorer) may be new: the run then starts as that policy.
        starts_at_zero = self.learner.model.zero_started_keys() - set(weights)
        differ = sorted((set(own) - starts_at_zero) ^ set(weights)) or \
            [key for key in weights if own[key].shape != weights[key].shape]
        if differ:
            raise ColmarError(f"train.init_from {path}: its network differs from this run's at {differ[0]!r} "
                              f"({len(differ)} tensors differ); train with the policy settings it was trained with "
                              "(its config.yaml)")
        self.learner.model.load_state_dict({**own, **weights})
        if starts_at_zero:
            print(f"train.init_from {path}: {', '.join(sorted(starts_at_zero))} not in it, kept at zero", file=sys.stderr,
                  flush=True)

    def _save_checkpoint(self) -> Path:
        payload = {"learner": self.learner.state_dict(), "iteration": self.iteration, "env_steps": self.env_steps,
                   "rng": ckpt.rng_states(), "config": json.dumps(to_dict(self.config)),
                   "wandb_run_id": self.run_id, "episodes_json": json.dumps(list(self.episodes)),
                   "collectors": self.pool.states() if self.pool is not None else None}
        return ckpt.save_checkpoint(self.run_dir, payload, self.config.train.keep_checkpoints)

    # ------------------------------------------------------------ one iteration
    def _summarise(self, collection: Collection, stats: dict, collect_seconds: float, iteration_seconds: float,
                   stale: int) -> dict:
        fragments = collection.fragments
        steps = sum(f.agent_steps for f in fragments)
        for fragment in fragments:
            self.episodes.extend(fragment.episodes)
        terms = np.concatenate([f.reward_terms.reshape(-1, len(REWARD_TERMS)) for f in fragments])
        # Async fragments were mostly collected during the last update, so the wait for them may be ~0 s: what
        # they cost is the whole iteration's time.
        rate_seconds = iteration_seconds if self.config.train.mode == "async" else collect_seconds
        metrics = {
            "iteration": self.iteration, "env_steps": self.env_steps,
            "episode_reward_mean": _mean(e["episode_reward"] for e in self.episodes),
            "episode_coverage_mean": _mean(e["coverage"] for e in self.episodes),
            "episodes_finished": sum(len(f.episodes) for f in fragments),
            "step_reward_mean": float(np.mean(np.concatenate([f.rewards.ravel() for f in fragments]))),
            **{f"reward_{name}": float(terms[:, i].mean()) for i, name in enumerate(REWARD_TERMS)},
            "frontier_ratio_mean": float(np.mean(np.concatenate([f.frontier_ratio.ravel() for f in fragments]))),
            "map_quality_mean": float(np.mean(np.concatenate([f.coverage.ravel() for f in fragments]))),
            **stats,
            "env_steps_per_s": steps / rate_seconds if rate_seconds > 0 else 0.0,
            "collect_seconds": collect_seconds, "iteration_seconds": iteration_seconds,
            "wait_seconds": barrier_wait_seconds(fragments, collect_seconds),
            "fragments": len(fragments), "stale_fragments": stale, "time": time.time(),
        }
        if "hint" in fragments[0].observations:  # policy.hint: how often the sampled action was the planner's
            followed = np.concatenate([(f.actions == f.observations["hint"].argmax(-1)).ravel() for f in fragments])
            metrics["hint_follow_rate"] = float(np.mean(followed))
        if "goal_mask" in fragments[0].observations:  # policy.actions: frontier-goals: the decisions taken
            decisions = np.concatenate([(f.observations["goal_mask"].sum(-1) > 1).ravel() for f in fragments])
            actions = np.concatenate([f.actions.ravel() for f in fragments])
            metrics["goal_decision_rate"] = float(decisions.mean())
            metrics["goal_own_choice_rate"] = float((actions[decisions] == 0).mean()) if decisions.any() else None
        if fragments[0].deviation_gains is not None:  # teacher.deviation_weight: what leaving the hint gained
            gains = np.concatenate([f.deviation_gains.ravel() for f in fragments])
            metrics["reward_deviation"] = self.config.teacher.deviation_weight * float(gains.mean())
            metrics["deviation_gain_mean"] = float(gains[~followed].mean()) if (~followed).any() else None
        for fragment in fragments:
            metrics[f"worker_{fragment.worker_index}_env_steps_per_s"] = fragment.steps_per_s
        metrics["worker_cores_used"] = float(np.mean([f.cores_used for f in fragments]))
        metrics.update({f"stage_ms/{name}": ms for name, ms in fragment_stage_ms(fragments).items()})
        if collection.events:
            metrics["events"] = collection.events
        return metrics

    def _collect(self, version: int) -> Collection:
        """This iteration's fragments: in sync mode all collected with `version`, in async mode none older
        than train.max_policy_lag updates."""
        train = self.config.train
        if train.mode == "async":
            return self.pool.gather(self.ppo.rollout_steps, max(1, train.workers), version - train.max_policy_lag)
        collection = self.pool.collect(self.ppo.rollout_steps)
        fresh = [f for f in collection.fragments if f.policy_version == version]
        collection.stale += len(collection.fragments) - len(fresh)
        collection.fragments = fresh
        return collection

    def _count_skipped(self, stats: dict, collection: Collection) -> None:
        """Log an update the learner undid for a non-finite statistic; stop after max_skipped_updates in a row."""
        if not stats["skipped"]:
            self.skipped_in_a_row = 0
            return
        self.skipped_in_a_row += 1
        nonfinite = sorted(key for key, value in stats.items() if isinstance(value, float) and not np.isfinite(value))
        collection.events.append({"event": "update_skipped", "iteration": self.iteration + 1,
                                  "nonfinite": nonfinite, "time": time.time()})
        if self.skipped_in_a_row >= self.config.train.max_skipped_updates:
            saved = ckpt.list_checkpoints(self.run_dir)
            raise ColmarError(
                f"iteration {self.iteration + 1}: {self.skipped_in_a_row} updates in a row had a non-finite "
                f"{', '.join(nonfinite)} and were undone; the last finite checkpoint is "
                f"{saved[-1] if saved else 'none (no checkpoint written yet)'}")

    def iterate(self) -> dict:
        """One PPO iteration: broadcast the weights, collect, update. Returns its metrics row (what
        metrics.jsonl logs; `colmar bench rollout` times the same iterations)."""
        started = time.perf_counter()
        version = self.learner.updates
        self.pool.broadcast(self.learner.get_weights(), version)
        collection = self._collect(version)
        collect_seconds = time.perf_counter() - started
        fresh, stale = collection.fragments, collection.stale
        if not fresh:
            failures = [f"worker {e['worker']}: {e['error']}" for e in collection.events if e["event"] == "worker_failed"]
            raise ColmarError(f"iteration {self.iteration + 1}: no fragment collected with policy version {version}"
                              + (f" ({', '.join(failures)}; see the workers' logs)" if failures else
                                 f" ({stale} stale)"))
        distill_weight = self.config.teacher.weight_at(self.iteration)
        # Async fragments may come from older weights: decoupled PPO clips around the current policy.
        stats = self.learner.update(batch_from_fragments(fresh, self.ppo), distill_weight,
                                    decoupled=self.config.train.mode == "async")
        if self.config.teacher.method != "none":
            stats["distill_weight"] = distill_weight
        lags = [version - f.policy_version for f in fresh]
        stats.update(policy_lag_mean=float(np.mean(lags)), policy_lag_max=int(max(lags)))
        self._count_skipped(stats, collection)
        self.iteration += 1
        self.env_steps += sum(f.agent_steps for f in fresh)
        return self._summarise(collection, stats, collect_seconds, time.perf_counter() - started, stale)

    def _restore_collectors(self) -> None:
        """A resumed run's workers continue their episodes, seeds and sampling streams where they stopped."""
        states, self.collector_states = self.collector_states, None
        if states is None:
            return
        if len(states) != self.pool.size:
            print(f"colmar: warning: the checkpoint holds {len(states)} workers' states and this run has "
                  f"{self.pool.size} workers: they start new episodes (the run continues, not exactly)",
                  file=sys.stderr)
            return
        self.pool.restore(states)

    # ------------------------------------------------------------ the loop
    def run(self, iterations: int | None = None, show_progress: bool = True) -> list[dict]:
        from rich.progress import BarColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn

        from colmar.progress import plain_line_due, progress_bar

        total = iterations or self.config.train.iterations
        if self.pool is None:
            self.pool = LocalWorkers(self.config)
        self._restore_collectors()
        tracker = Tracker(self.config.tracking, self.run_dir, self.run_id, to_dict(self.config))
        logged = []
        columns = [TextColumn("iteration {task.completed}/{task.total}"), BarColumn(),
                   TextColumn("{task.fields[status]}"), TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn()]
        try:
            with progress_bar(*columns, show=show_progress, transient=False) as progress:
                task = progress.add_task("train", total=total, completed=self.iteration, status="collecting...")
                while self.iteration < total:
                    metrics = self.iterate()
                    with open(self.run_dir / "metrics.jsonl", "a") as handle:
                        handle.write(jsonout.dumps(metrics) + "\n")
                    tracker.log(metrics, step=self.iteration)
                    logged.append(metrics)
                    reward, final = metrics["episode_reward_mean"], metrics["episode_coverage_mean"]
                    # Final coverage of the episodes that ended in this iteration; the map's mean over its steps.
                    status = (f"{metrics['env_steps_per_s']:.0f} env-steps/s  episode reward "
                              f"{'-' if reward is None else f'{reward:.2f}'}  final coverage "
                              f"{'-' if final is None else f'{final:.1f}%'}  "
                              f"map mid-episode {metrics['map_quality_mean']:.1f}%")
                    progress.update(task, completed=self.iteration, status=status)
                    if plain_line_due(progress, show_progress, self.iteration, total):
                        print(f"iteration {self.iteration}/{total}: {status}", file=sys.stderr, flush=True)
                    saved = None
                    if self.iteration % self.config.train.checkpoint_every == 0 or self.iteration == total:
                        saved = self._save_checkpoint()
                        tracker.log_checkpoint(saved, self.iteration)
                    every = self.config.train.eval_every
                    if self.evaluation_hook is not None and every and self.iteration % every == 0:
                        # The job evaluates this very iteration's weights, whatever checkpoint_every says.
                        self.evaluation_hook(self, saved or self._save_checkpoint())
        except ClusterLost as error:
            saved = ckpt.list_checkpoints(self.run_dir)
            raise ClusterLost(f"iteration {self.iteration + 1}: {error}; "
                              + (f"`colmar train --resume {self.run_dir}` continues from {saved[-1].name}" if saved
                                 else "no checkpoint was written yet: start the run again")) from None
        finally:
            tracker.finish()
            self.pool.close()
        return logged
