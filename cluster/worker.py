"""The rollout-worker actor: a restartable Ray actor hosting S scene slots (colmar.train.rollouts).

A worker claims its core before Open3D loads (cluster/affinity.py): Open3D's TBB pool takes its size from
the cores the process may use when the library is loaded, and a pool sized for every core runs a second
thread beside the worker's main one, on its one core. Ray imports this module in the worker before the actor
is built, so it imports nothing that loads Open3D (tests/test_affinity.py checks it). It also asks for
longer CPU turns (train.cpu_slice_ms, colmar/scheduling.py).
"""

from __future__ import annotations

import os

import ray

from cluster.affinity import claim_cores
from colmar.scheduling import request_cpu_slice


@ray.remote(max_restarts=-1, max_task_retries=0)
class RolloutWorker:
    def __init__(self, config: dict, worker_index: int):
        self.cores = claim_cores(config["train"]["worker_cpus"]) if config["train"]["pin_workers"] else []
        self.slice_ms = request_cpu_slice(config["train"]["cpu_slice_ms"])
        from colmar.config import from_dict
        from colmar.train.config import ExperimentConfig
        from colmar.train.rollouts import RolloutCollector

        self.collector = RolloutCollector(from_dict(ExperimentConfig, config), worker_index)

    def collect(self, weights, version: int, steps: int):
        if version != self.collector.policy_version:
            self.collector.set_weights(weights, version)
        return self.collector.collect(steps)

    def state(self) -> dict:
        return self.collector.state()

    def restore(self, state: dict) -> None:
        self.collector.restore(state)

    def where(self) -> dict:
        context = ray.get_runtime_context()
        return {"node_id": context.get_node_id(), "pid": os.getpid(), "cores": self.cores,
                "cpu_slice_ms": self.slice_ms}
