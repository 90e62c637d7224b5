"""Shared pieces of the benchmark commands: thread pinning, timing, reporting."""

from __future__ import annotations

import os
import platform
import resource
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np

from colmar import jsonout

THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS")


def limit_threads(threads: int, first_core: int = 0) -> None:
    """Pin to `threads` cores from the `first_core`-th one and cap every thread pool. Call before Open3D or
    torch is imported (torch is not imported here: its CUDA build alone maps ~500 MB)."""
    for variable in THREAD_VARIABLES:
        os.environ[variable] = str(threads)
    cores = sorted(os.sched_getaffinity(0))
    os.sched_setaffinity(0, cores[first_core:first_core + threads])
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(threads)


def in_fresh_single_core_process(function: Callable, *args):
    """`function(*args)` in a spawned process pinned to one core whose thread pools are capped before any
    library loads. In the calling process, Open3D's and torch's pools were sized for every core when they were
    first used: pinned later, their threads could share one core (measured within noise, docs/results.md)."""
    return on_single_cores([(function, args)], cores=1)[0]


def on_single_cores(jobs: list[tuple[Callable, tuple]], cores: int) -> list:
    """Each `function(*args)` of `jobs` in its own spawned process (a fresh one per job, so its peak memory is
    its own), pinned to one core with its thread pools capped; at most `cores` at once, each on a core of its
    own. Returns the results in the order of `jobs`."""
    import concurrent.futures
    import multiprocessing
    import queue

    cores = max(1, min(cores, len(os.sched_getaffinity(0))))
    free = queue.Queue()
    for core in range(cores):
        free.put(core)

    def run(job):
        function, args = job
        core = free.get()
        try:
            with concurrent.futures.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"),
                                                        initializer=limit_threads, initargs=(1, core)) as process:
                return process.submit(function, *args).result()
        finally:
            free.put(core)

    saved = {variable: os.environ.get(variable) for variable in THREAD_VARIABLES}
    os.environ.update({variable: "1" for variable in THREAD_VARIABLES})  # inherited by the spawned processes
    try:
        with concurrent.futures.ThreadPoolExecutor(cores) as threads:
            return list(threads.map(run, jobs))
    finally:
        for variable, value in saved.items():
            if value is None:
                os.environ.pop(variable, None)
            else:
                os.environ[variable] = value


def median_ms(function: Callable[[], object], repeats: int) -> float:
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        samples.append(time.perf_counter() - start)
    return 1000.0 * float(np.median(samples))


def peak_rss_mib() -> float:
    """This process's peak resident memory since it started its program. Linux's VmHWM, which a new program
    (exec) starts afresh; getrusage's ru_maxrss is kept across fork and exec, so a spawned child would report
    at least the RSS of the parent that spawned it."""
    status = Path("/proc/self/status")
    if status.exists():
        for line in status.read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0  # kB
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux, bytes on macOS


def machine_description() -> dict:
    return {"cpu": platform.processor() or platform.machine(), "cores_visible": len(os.sched_getaffinity(0)),
            "python": platform.python_version()}


def report(title: str, rows: list[tuple[str, str]], payload: dict, as_json: bool) -> None:
    """Print an aligned two-column table, and the payload as the last line when asked."""
    width = max(len(name) for name, _ in rows)
    print(title)
    for name, value in rows:
        print(f"  {name.ljust(width)}  {value}")
    if as_json:
        print(jsonout.dumps(payload))
