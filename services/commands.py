"""`colmar service start|stop|submit|status|show`: the evaluation service from the command line.

Every command joins a running Ray cluster: `--address`, else RAY_ADDRESS, else the
local one `ray start --head` made. The service must outlive the command, so the
commands never start a private Ray.
"""

from __future__ import annotations

import json
import logging
import os
import sys
import time
from pathlib import Path

from colmar import jsonout
from colmar.errors import ColmarError

NO_CLUSTER_HINT = ("start one with `ray start --head --dashboard-host=127.0.0.1` (the service lives as long as the "
                   "cluster), or pass --address")


CONNECT_TIMEOUT_S = 5.0


def _check_reachable(address: str) -> None:
    """A named HOST:PORT must accept a TCP connection within CONNECT_TIMEOUT_S: ray.init would otherwise
    retry for minutes, deaf to Ctrl-C, printing only its C++ lines."""
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not port.isdigit():
        raise ColmarError(f"--address {address!r}: expected HOST:PORT (e.g. 127.0.0.1:6379)")
    from cluster.session import connection_error

    error = connection_error(address, CONNECT_TIMEOUT_S)
    if error is not None:
        reason = getattr(error, "strerror", None) or type(error).__name__
        raise ColmarError(f"no Ray cluster answers at {address} ({reason} within {CONNECT_TIMEOUT_S:.0f} s); "
                          f"{NO_CLUSTER_HINT}")


def started_cluster_address() -> str | None:
    """The address of the cluster the last `ray start` on this machine made, or None (`ray stop` removes
    Ray's record of it). Ray has no public API for this record; its "auto" address also falls back to
    any Ray process it finds, e.g. a trainer's private one, which the service must never live in."""
    from ray._common.utils import get_ray_address_file

    record = Path(get_ray_address_file(None))
    return (record.read_text().strip() or None) if record.is_file() else None


def connect_cluster(address: str | None) -> None:
    """Join the cluster the user named (--address, RAY_ADDRESS) or, failing that, the one `ray start` made
    here; never an unrelated Ray. Says on stderr which cluster it joined when it found it itself."""
    address = address or os.environ.get("RAY_ADDRESS")
    if "ray" not in sys.modules:
        # Ray 2.60 clusters use token auth; a client reads ~/.ray/auth_token only in this mode, which Ray reads
        # at import. Set once Ray is imported, it would reach only the processes this one starts, and a local
        # cluster started later here would then refuse its own driver.
        os.environ.setdefault("RAY_AUTH_MODE", "token")
    import ray

    from cluster.session import NAMESPACE

    if ray.is_initialized():
        return
    if not address or address == "auto":
        address = started_cluster_address()
        if address is None:
            raise ColmarError(f"no --address, no RAY_ADDRESS and no cluster made by `ray start` on this machine; "
                              f"{NO_CLUSTER_HINT}")
        print(f"colmar: the Ray cluster `ray start` made at {address}", file=sys.stderr)
    _check_reachable(address)
    try:
        ray.init(address=address, namespace=NAMESPACE, log_to_driver=False, logging_level=logging.WARNING)
    except ConnectionError as error:
        raise ColmarError(f"no Ray cluster at {address!r} ({error}); {NO_CLUSTER_HINT}") from None


def _age(timestamp: float | None) -> str:
    if timestamp is None:
        return "-"
    return time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(timestamp))


def _duration(entry: dict) -> str:
    if entry["started"] is None:
        return "-"
    end = entry["finished"] if entry["state"] in ("done", "failed") else time.time()
    return f"{end - entry['started']:.0f} s"


def status_rows(entries: list[dict]) -> list[list[str]]:
    rows = [["id", "state", "attempts", "methods", "scenes", "N", "T", "seeds", "3DGS", "submitted", "ran"]]
    for entry in entries:
        spec = entry["spec"]
        rows.append([entry["id"], entry["state"], str(entry["attempts"]), ",".join(spec["methods"])[:60],
                     spec["scenes"][-40:], ",".join(map(str, spec["agents"])), ",".join(map(str, spec["budgets"])),
                     str(len(spec["seeds"])), str(len(spec["reconstruct"])), _age(entry["submitted"]),
                     _duration(entry)])
    return rows


def print_table(rows: list[list[str]]) -> None:
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    for row in rows:
        print("  ".join(cell.ljust(width) for cell, width in zip(row, widths)).rstrip())


def describe_job(entry: dict) -> str:
    """What `colmar service show` prints: the spec, then the tables and 3DGS figures or the traceback."""
    from services.runner import PHOTOMETRIC, photometric_line

    lines = [f"job {entry['id']}: {entry['state']} (attempts {entry['attempts']}, submitted "
             f"{_age(entry['submitted'])}, ran {_duration(entry)})", "spec: " + json.dumps(
                 {k: v for k, v in entry["spec"].items() if k != "env"})]
    if entry["state"] == "failed":
        lines += ["", "traceback of the failure:", entry["error"].rstrip()]
    if entry["result"]:
        result = entry["result"]
        lines += ["", f"files: {result['out']}", "", result["tables"].rstrip()]
        for method, metrics in result["reconstructions"].items():
            lines.append(f"3DGS of {method}: " + photometric_line(metrics, (*PHOTOMETRIC, "gaussians", "seconds")))
    return "\n".join(lines)


def start(args) -> int:
    from services.evaluation import start_service

    connect_cluster(args.address)
    info = start_service(args.dir, {"wandb_mode": args.wandb_mode, "project": args.project}, cpus=args.cpus)
    print(f"evaluation service running: store {info['folder']}/jobs.sqlite, pid {info['pid']}"
          + (f"; re-queued interrupted jobs {', '.join(info['requeued'])}" if info["requeued"] else ""))
    return 0


def stop(args) -> int:
    from services.evaluation import stop_service

    connect_cluster(args.address)
    print("evaluation service stopped; queued jobs stay in its store and run when it starts again"
          if stop_service() else "no evaluation service was running")
    return 0


def submit(args) -> int:
    from colmar.config import load_config, reject_flag_overrides, to_dict
    from colmar.env import EnvConfig
    from services.evaluation import submit as submit_job, wait_for
    from services.jobs import make_spec

    reject_flag_overrides(args.overrides, {"num_agents": "--agents", "budget": "--budget"})
    if not args.timeout > 0:
        raise ColmarError(f"--timeout {args.timeout:g}: seconds --wait waits must be positive")
    env = to_dict(load_config(EnvConfig, None, list(args.overrides)))
    spec = make_spec(args.methods, args.scenes, args.agents, args.budget, args.seeds, env,
                     "all" if args.reconstruct else "none", args.splat_iterations, args.workers)
    connect_cluster(args.address)
    answer = submit_job(spec, args.id)
    print(f"{answer['id']}: {'queued' if answer['new'] else 'already submitted (same id and spec)'}")
    if not args.wait:
        return 0
    last_state = [None]

    def report(entries: list[dict]) -> None:  # one stderr line per state change (a job runs for minutes)
        entry = entries[0]
        if entry["state"] != last_state[0]:
            last_state[0] = entry["state"]
            print(f"job {entry['id']}: {entry['state']} (attempt {entry['attempts']}) at "
                  f"{time.strftime('%H:%M:%S')}", file=sys.stderr)

    try:
        final = wait_for([answer["id"]], timeout_s=args.timeout, on_poll=report)[0]  # result included
    except KeyboardInterrupt:
        print(f"colmar: stopped waiting; job {answer['id']} keeps running in the service: follow it with "
              f"`colmar service status {answer['id']}`, see its result with `colmar service show {answer['id']}`",
              file=sys.stderr)
        return 130
    print(describe_job(final))
    return 0 if final["state"] == "done" else 1


def _job_reader(args):
    """(job(id), jobs()) of the running service, or of the store in --store DIR (read-only; no Ray needed)."""
    if args.store is None:
        from services.evaluation import job, jobs

        connect_cluster(args.address)
        return job, jobs
    from services.jobs import JobStore

    store = JobStore(Path(args.store) / "jobs.sqlite", read_only=True)
    return store.get, store.list


def status(args) -> int:
    job, jobs = _job_reader(args)
    entries = [job(args.id)] if args.id else jobs()
    if args.json:
        print(jsonout.dumps([{k: e[k] for k in ("id", "state", "attempts", "submitted", "started", "finished")}
                          for e in entries]))
    elif entries:
        print_table(status_rows(entries))
    else:
        print("no jobs yet; submit one with `colmar service submit`")
    return 0


def show(args) -> int:
    job, _ = _job_reader(args)
    entry = job(args.id)
    print(jsonout.dumps(entry) if args.json else describe_job(entry))
    return 0
