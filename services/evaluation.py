"""The evaluation service: a detached, named Ray actor over a persistent job store.

The actor (`EvaluationService`, named `evaluation-service` in the `colmar` namespace)
outlives the command that started it: it lives as long as its Ray cluster (one made
by `ray start --head` or `ray up`, or the trainer's own in local mode). Calls only
touch the SQLite store, so they answer at once; one background thread claims the
oldest queued job and runs it (`services.runner.run_job`). A job that raises is
marked failed with its traceback and the next one starts.

Ray restarts the actor if its process dies (`max_restarts=-1`); the new instance,
like any service started on the same folder later, queues the interrupted job
again before anything else.

The client half (`start_service`, `submit`, `jobs`, `wait_for`, `stop_service`) is
what `colmar service ...` and the trainer use.
"""

from __future__ import annotations

import os
import threading
import time
import traceback
from pathlib import Path

from cluster.session import NAMESPACE
from colmar.errors import ColmarError
from services.jobs import JobSpec, JobStore, check_job_id

SERVICE_NAME = "evaluation-service"
STORE_FILE = "jobs.sqlite"
IDLE_POLL_S = 2.0  # a woken worker thread starts at once; the poll only covers jobs added by another store user


class EvaluationService:
    def __init__(self, folder: str, tracking: dict | None = None):
        self.folder = Path(folder)
        self.tracking = dict(tracking or {})
        self.store = JobStore(self.folder / STORE_FILE)
        self.requeued = self.store.requeue_interrupted()
        self.started = time.time()
        self._wake = threading.Event()
        self._thread = threading.Thread(target=self._work, name="colmar-eval-jobs", daemon=True)
        self._thread.start()

    def _work(self) -> None:
        from services.runner import run_job

        while True:
            claimed = self.store.claim_next()
            if claimed is None:
                self._wake.wait(IDLE_POLL_S)
                self._wake.clear()
                continue
            job_id, spec = claimed
            try:
                result = run_job(job_id, spec, self.folder / "jobs" / job_id, self.tracking)
            except Exception:  # noqa: BLE001 - a failing job fails alone; its traceback is the record
                self.store.finish(job_id, error=traceback.format_exc())
            else:
                self.store.finish(job_id, result=result)

    def submit(self, spec_json: str, job_id: str | None = None) -> dict:
        spec = JobSpec.from_json(spec_json)
        job_id = check_job_id(job_id) if job_id else spec.content_id()
        added = self.store.add(job_id, spec)
        self._wake.set()
        return {"id": job_id, "new": added}

    def job(self, job_id: str) -> dict:
        return self.store.get(job_id)

    def jobs(self) -> list[dict]:
        return self.store.list()

    def info(self) -> dict:
        import ray

        return {"folder": str(self.folder), "pid": os.getpid(), "node_id": ray.get_runtime_context().get_node_id(),
                "started": self.started, "requeued": self.requeued, "tracking": self.tracking}


# ------------------------------------------------------------------------------ client

def find_service():
    """The running service's handle, or None."""
    import ray

    try:
        return ray.get_actor(SERVICE_NAME, namespace=NAMESPACE)
    except ValueError:
        return None


def service_handle():
    handle = find_service()
    if handle is None:
        raise ColmarError(f"no evaluation service on this Ray cluster (actor {SERVICE_NAME!r}, namespace "
                          f"{NAMESPACE!r}); start one with `colmar service start`, or read a stopped one's jobs with "
                          f"`colmar service status --store DIR`")
    return handle


def call(method: str, *args, timeout_s: float = 120.0):
    """One call to the service; waits through a restart of its actor instead of failing."""
    import ray
    from ray.exceptions import ActorUnavailableError, GetTimeoutError, RayTaskError

    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return ray.get(getattr(service_handle(), method).remote(*args), timeout=timeout_s)
        except RayTaskError as error:
            if isinstance(error.cause, ColmarError):  # the service's own clear message, without Ray's wrapping
                raise ColmarError(str(error.cause)) from None
            raise
        except ActorUnavailableError:
            if time.monotonic() > deadline:
                raise ColmarError(f"the evaluation service did not come back within {timeout_s:.0f} s") from None
            time.sleep(0.5)
        except GetTimeoutError:
            raise ColmarError(f"the evaluation service did not answer {method} within {timeout_s:.0f} s") from None


def start_service(folder: str | Path, tracking: dict | None = None, cpus: float = 0.0) -> dict:
    """Start the service on the connected cluster (or return the running one's info, if on the same folder)."""
    import ray

    folder = Path(folder).resolve()
    running = find_service()
    if running is None:
        # Jobs run in the actor's process; by default it reserves no CPU, so it never waits behind rollout workers.
        actor_class = ray.remote(EvaluationService)
        running = actor_class.options(name=SERVICE_NAME, namespace=NAMESPACE, lifetime="detached",
                                      get_if_exists=True, max_restarts=-1, max_task_retries=-1,
                                      num_cpus=cpus).remote(str(folder), tracking)
    info = call("info")
    if Path(info["folder"]) != folder:
        raise ColmarError(f"an evaluation service already runs on {info['folder']}; stop it first "
                          f"(`colmar service stop`) to use {folder}")
    return info


def stop_service() -> bool:
    """Kill the service's actor (its queued and running jobs stay in the store); False if none ran."""
    import ray

    handle = find_service()
    if handle is None:
        return False
    ray.kill(handle, no_restart=True)
    deadline = time.monotonic() + 30
    while find_service() is not None and time.monotonic() < deadline:  # the name is released asynchronously
        time.sleep(0.2)
    return True


def submit(spec: JobSpec, job_id: str | None = None) -> dict:
    return call("submit", spec.to_json(), job_id)


def job(job_id: str) -> dict:
    return call("job", job_id)


def jobs() -> list[dict]:
    return call("jobs")


def wait_for(job_ids: list[str], timeout_s: float = 3600.0, poll_s: float = 1.0, on_poll=None) -> list[dict]:
    """Block until every job is done or failed; returns them in the given order."""
    deadline = time.monotonic() + timeout_s
    while True:
        current = {entry["id"]: entry for entry in jobs()}
        missing = [job_id for job_id in job_ids if job_id not in current]
        if missing:
            raise ColmarError(f"no such job(s) in the service: {', '.join(missing)}")
        waiting = [current[i] for i in job_ids if current[i]["state"] in ("queued", "running")]
        if on_poll is not None:
            on_poll([current[i] for i in job_ids])
        if not waiting:
            return [current[i] for i in job_ids]
        if time.monotonic() > deadline:
            raise ColmarError(f"jobs still unfinished after {timeout_s:.0f} s: "
                              + ", ".join(f"{e['id']} ({e['state']})" for e in waiting))
        time.sleep(poll_s)
