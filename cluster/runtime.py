"""The pool of rollout-worker actors (cluster/worker.py) the trainer drives (DESIGN.md, Distributed runtime).

Each `RolloutWorker` is a restartable Ray actor hosting S scene slots. Once per
iteration the trainer puts the new weights in the object store with one
`ray.put` and hands that same reference to every worker, which Ray resolves
from shared memory. A worker that dies mid-iteration is restarted by Ray; its
fragment is dropped (or re-collected), the iteration completes with the others,
and the restarted worker picks up the current weights with its next call.
"""

from __future__ import annotations

import time

import ray
from ray.exceptions import ActorDiedError, ActorUnavailableError, RayActorError

from cluster.session import connect, connection_error
from cluster.worker import RolloutWorker
from colmar.config import to_dict
from colmar.errors import ClusterLost
from colmar.train.config import ExperimentConfig
from colmar.train.trainer import Collection

WORKER_FAILURES = (RayActorError, ActorDiedError, ActorUnavailableError)


class RayWorkerPool:
    def __init__(self, config: ExperimentConfig, address: str | None = None):
        self.config = config
        connect(address, config.train.workers * config.train.worker_cpus)
        plain = to_dict(config)
        self.workers = [RolloutWorker.options(num_cpus=config.train.worker_cpus, scheduling_strategy="SPREAD")
                        .remote(plain, index) for index in range(config.train.workers)]
        self.size = len(self.workers)
        self._gcs_address = ray.get_runtime_context().gcs_address
        self._node_id = ray.get_runtime_context().get_node_id()
        self._weights_ref = None
        self._in_flight: dict = {}  # async mode: object ref of each worker's running collection -> worker index
        self._submitted: dict = {}  # object ref of each running collection -> when it was submitted (monotonic)
        self._killed: set = set()  # refs of collections whose worker was killed as hung
        self._starting = set(range(self.size))  # workers whose constructor may still run (see _submit)

    def _check_cluster(self) -> None:
        """Raise ClusterLost when the cluster's head (its GCS) no longer accepts connections, or the node this
        process is attached to is no longer alive: a worker failure is then not one worker's, and no restart
        will come."""
        try:
            alive = (connection_error(self._gcs_address) is None
                     and {node["NodeID"] for node in ray.nodes() if node["Alive"]})
        except Exception:  # noqa: BLE001 - whatever Ray raises when asked through a dying head
            alive = False
        if not alive:
            raise ClusterLost(f"the Ray cluster went away (its head at {self._gcs_address} does not answer)")
        if self._node_id not in alive:
            raise ClusterLost(f"the Ray cluster went away (this process's node {self._node_id[:8]} is dead; "
                              f"head {self._gcs_address})")

    def broadcast(self, weights, version: int) -> None:
        # Ray ends this process outright when its node's object store is gone: look before putting.
        self._check_cluster()
        self._weights_ref = ray.put(weights)  # one copy in the object store, read by every worker
        self._version = version

    def _submit(self, index: int, steps: int):
        ref = self.workers[index].collect.remote(self._weights_ref, self._version, steps)
        # A (re)started worker's first collection also waits for its constructor (scene preloading): not timed.
        self._submitted[ref] = None if index in self._starting else time.monotonic()
        return ref

    def _next_done(self, pending: dict, events: list):
        """The first of `pending` (object ref -> worker index) to finish. A worker alive but silent for
        train.worker_timeout_s is killed (Ray restarts it), so its ref then ends with a worker failure."""
        timeout = self.config.train.worker_timeout_s
        while True:
            watched = [self._submitted[ref] for ref in pending
                       if ref not in self._killed and self._submitted[ref] is not None]
            wait_s = max(0.0, min(watched) + timeout - time.monotonic()) if timeout and watched else None
            done, _ = ray.wait(list(pending), num_returns=1, timeout=wait_s)
            if done:
                self._submitted.pop(done[0], None)
                self._killed.discard(done[0])
                self._starting.discard(pending[done[0]])
                return done[0]
            for ref, index in pending.items():
                submitted = self._submitted[ref]
                if ref not in self._killed and submitted is not None and time.monotonic() - submitted >= timeout:
                    events.append({"event": "worker_hung", "worker": index, "after_s": timeout, "time": time.time()})
                    ray.kill(self.workers[index], no_restart=False)
                    self._killed.add(ref)

    def collect(self, steps: int) -> Collection:
        pending = {self._submit(index, steps): index for index in range(len(self.workers))}
        fragments, events, retried = [], [], set()
        while pending:
            done = self._next_done(pending, events)
            index = pending.pop(done)
            try:
                fragments.append(ray.get(done))
            except WORKER_FAILURES as error:
                self._check_cluster()
                event = {"event": "worker_failed", "worker": index, "error": type(error).__name__,
                         "time": time.time(), "action": self.config.train.on_worker_failure}
                events.append(event)
                self._starting.add(index)
                if self.config.train.on_worker_failure == "recollect" and index not in retried:
                    retried.add(index)
                    self._wait_until_restarted(index)
                    pending[self._submit(index, steps)] = index
        fragments.sort(key=lambda fragment: fragment.worker_index)  # arrival order must not change the batch
        return Collection(fragments, events)

    def gather(self, steps: int, count: int, oldest_version: int) -> Collection:
        busy = set(self._in_flight.values())
        for index in range(len(self.workers)):
            if index not in busy:
                self._in_flight[self._submit(index, steps)] = index
        fragments, events, stale = [], [], 0
        while len(fragments) < count:
            done = self._next_done(self._in_flight, events)
            index = self._in_flight.pop(done)
            try:
                fragment = ray.get(done)
            except WORKER_FAILURES as error:
                self._check_cluster()
                events.append({"event": "worker_failed", "worker": index, "error": type(error).__name__,
                               "time": time.time(), "action": "recollect"})
                self._starting.add(index)
                self._wait_until_restarted(index)
            else:
                if fragment.policy_version < oldest_version:
                    stale += 1
                else:
                    fragments.append(fragment)
            self._in_flight[self._submit(index, steps)] = index  # on at once, with the latest weights
        return Collection(fragments, events, stale)

    def _wait_until_restarted(self, index: int, timeout_s: float = 300.0) -> None:
        # Calls to a restarting actor fail fast with ActorUnavailableError; poll until it answers.
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                ray.get(self.workers[index].where.remote(), timeout=timeout_s)
                return
            except WORKER_FAILURES:
                self._check_cluster()
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)

    def states(self) -> list[dict | None]:
        """None for a worker that is dead or restarting: a resume starts it on fresh episodes."""
        refs = [worker.state.remote() for worker in self.workers]
        states = []
        for ref in refs:
            try:
                states.append(ray.get(ref))
            except WORKER_FAILURES:
                self._check_cluster()
                states.append(None)
        return states

    def restore(self, states: list[dict | None]) -> None:
        ray.get([worker.restore.remote(state) for worker, state in zip(self.workers, states) if state is not None])

    def locations(self) -> list[dict]:
        return ray.get([worker.where.remote() for worker in self.workers])

    def close(self) -> None:
        for worker in self.workers:
            try:
                ray.kill(worker, no_restart=True)
            except Exception:  # noqa: BLE001 - a cluster that went away took its workers with it
                pass
        self.workers = []
        self._weights_ref = None
        self._in_flight = {}
