"""train.cpu_slice_ms (colmar/scheduling.py): the slice a process asks for is the one the kernel then runs
its threads with, read back from /proc, for the threads it had and those it starts later; and a real local Ray
pool's workers run with it."""

import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _kernel_at_least(major: int, minor: int) -> bool:
    numbers = platform.release().split("-")[0].split(".")
    return platform.system() == "Linux" and (int(numbers[0]), int(numbers[1])) >= (major, minor)


eevdf_slices = pytest.mark.skipif(not _kernel_at_least(6, 12) or platform.machine() not in ("x86_64", "aarch64"),
                                  reason="a fair task's own slice needs Linux 6.12+ (x86_64 or aarch64)")


def thread_slice_ns(pid: int, thread_id: int | str) -> int:
    """The slice the kernel runs a thread with, as /proc says (`se.slice`, nanoseconds)."""
    for line in Path(f"/proc/{pid}/task/{thread_id}/sched").read_text().splitlines():
        if line.startswith("se.slice"):
            return int(line.split(":")[1])
    raise AssertionError(f"/proc/{pid}/task/{thread_id}/sched has no se.slice")


# Asks for argv[1] ms between starting one thread and another, then holds all three until stdin closes.
PROBE = """
import json, sys, threading
from colmar.scheduling import request_cpu_slice

hold = threading.Event()
before = threading.Thread(target=hold.wait, daemon=True)
before.start()
taken = request_cpu_slice(float(sys.argv[1]))
after = threading.Thread(target=hold.wait, daemon=True)
after.start()
print(json.dumps({"taken": taken, "main": threading.get_native_id(), "before": before.native_id,
                  "after": after.native_id}), flush=True)
sys.stdin.read()
"""


def probe(milliseconds: float) -> dict:
    """What the probe's request returned and each of its threads' slice in nanoseconds."""
    process = subprocess.Popen([sys.executable, "-c", PROBE, str(milliseconds)], cwd=REPO, stdin=subprocess.PIPE,
                               stdout=subprocess.PIPE, text=True)
    try:
        reported = json.loads(process.stdout.readline())
        return {"taken": reported.pop("taken"),
                **{name: thread_slice_ns(process.pid, thread) for name, thread in reported.items()}}
    finally:
        process.stdin.close()
        process.wait(timeout=30)


@eevdf_slices
def test_every_thread_runs_with_the_slice_asked_for_and_threads_started_later_inherit_it():
    default = probe(0)
    assert default["taken"] is None and default["main"] == default["before"] == default["after"]
    asked = probe(20)
    assert asked["taken"] == 20.0
    assert asked["main"] == asked["before"] == asked["after"] == 20_000_000
    assert default["main"] != 20_000_000


@eevdf_slices
def test_ray_workers_run_with_the_configured_slice(local_ray):
    from cluster.runtime import RayWorkerPool
    from tests.test_cluster import ci_config

    pool = RayWorkerPool(ci_config("train.cpu_slice_ms=30"))
    try:
        for where in pool.locations():
            slices = {thread_slice_ns(where["pid"], thread) for thread in os.listdir(f"/proc/{where['pid']}/task")}
            assert where["cpu_slice_ms"] == 30.0 and slices == {30_000_000}, (where, slices)
    finally:
        pool.close()
