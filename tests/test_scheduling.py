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

PROBE = """
import json, sys, threading
from colmar.scheduling import request_cpu_slice

def slice_ns(thread_id):
    for line in open(f"/proc/self/task/{thread_id}/sched"):
        if line.startswith("se.slice"):
            return int(line.split(":")[1])

before = threading.Thread(target=threading.Event().wait, daemon=True)  # a thread the process had already
before.start()
taken = request_cpu_slice(float(sys.argv[1]))
seen = {}
after = threading.Thread(target=lambda: seen.update(after=slice_ns(threading.get_native_id())))
after.start()
after.join()
print(json.dumps({"taken": taken, "main": slice_ns(threading.get_native_id()), "before": slice_ns(before.native_id),
                  **seen}))
"""


def probe(milliseconds: float) -> dict:
    result = subprocess.run([sys.executable, "-c", PROBE, str(milliseconds)], cwd=REPO, capture_output=True,
                            text=True, check=True)
    return json.loads(result.stdout)


@eevdf_slices
def test_every_thread_runs_with_the_slice_asked_for_and_threads_started_later_inherit_it():
    default = probe(0)
    assert default["taken"] is None and default["main"] == default["before"] == default["after"]
    asked = probe(20)
    assert asked["taken"] == 20.0
    assert asked["main"] == asked["before"] == asked["after"] == 20_000_000  # nanoseconds, as /proc says
    assert default["main"] != 20_000_000


@eevdf_slices
def test_ray_workers_run_with_the_configured_slice(tmp_path):
    import ray

    from cluster.runtime import RayWorkerPool
    from tests.test_cluster import ci_config

    ray.init(address="local", num_cpus=2, include_dashboard=False, namespace="colmar",
             runtime_env={"env_vars": {"COLMAR_CORE_LOCK_DIR": str(tmp_path)}})
    try:
        pool = RayWorkerPool(ci_config("train.cpu_slice_ms=30"))
        for where in pool.locations():
            threads = os.listdir(f"/proc/{where['pid']}/task")
            slices = {Path(f"/proc/{where['pid']}/task/{t}/sched").read_text().split("se.slice")[1].split()[1]
                      for t in threads}
            assert where["cpu_slice_ms"] == 30.0 and slices == {"30000000"}, (where, slices)
        pool.close()
    finally:
        ray.shutdown()
