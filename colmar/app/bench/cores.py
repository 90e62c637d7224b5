"""Where a machine's cores go during a benchmark: CPU seconds per wall second of this process (the trainer:
its learner, its loop, Ray's driver threads), its rollout-worker actors, the rest of its process tree (Ray's
own daemons: GCS, raylet, agents), everything else on the machine, time a virtual machine's host gave other
guests (steal), and idle.

A thread samples cumulative CPU times every `period_s`; `cores_between(t0, t1)` reads a window afterwards,
interpolated to its ends, so the window can be chosen once the run has logged its iterations. The tree is
re-read every `rescan_s` (a restarted worker is a new process); between rescans a sample reads one stat file
per known process: with 21 processes a sample took 0.5 ms and a rescan 3.3 ms of CPU, so sampling costs the
trainer ~0.4 % of a core."""

from __future__ import annotations

import os
import threading
import time

import numpy as np
import psutil

ROLES = ("rollout_workers", "trainer", "ray", "other", "steal", "idle")
TREE_ROLES = ROLES[:3]


def role_of(process: psutil.Process, own_pid: int) -> str:
    if process.pid == own_pid:
        return "trainer"
    try:
        title = " ".join(process.cmdline())
    except psutil.Error:
        return "ray"
    return "rollout_workers" if title.startswith("ray::RolloutWorker") else "ray"


class CoreUseSampler:
    """Cumulative CPU seconds by role (ROLES) over wall time, sampled on a daemon thread until the `with` ends."""

    def __init__(self, period_s: float = 0.25, rescan_s: float = 2.0):
        self.period_s, self.rescan_s = period_s, rescan_s
        self.own = psutil.Process(os.getpid())
        self.machine_cores = psutil.cpu_count()
        self.samples: list[tuple[float, dict[str, float]]] = []  # (wall time, role -> cumulative CPU seconds)
        self._tree: dict[int, tuple[psutil.Process, str]] = {}  # pid -> (process, its role at the last rescan)
        self._last_cpu: dict[int, float] = {}  # each process's CPU seconds at the previous sample
        self._used = dict.fromkeys(TREE_ROLES, 0.0)  # each process's CPU deltas, added to its role of the moment
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="colmar-core-use", daemon=True)

    def __enter__(self) -> CoreUseSampler:
        self._rescan()
        self._sample()  # the baseline: CPU used before the `with` counts for nobody
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()
        self._sample()  # the window may end right before the sampler stops

    def _rescan(self) -> None:
        """The process tree again, each member's role re-read: a Ray worker process takes its actor's title
        only once the actor is placed on it."""
        self._tree = {process.pid: (process, role_of(process, self.own.pid))
                      for process in [self.own, *self.own.children(recursive=True)]}

    def _sample(self) -> None:
        for pid, (process, role) in self._tree.items():
            try:
                times = process.cpu_times()
            except psutil.Error:
                continue  # ended since the last rescan: what it used until its last sample was counted
            cpu = times.user + times.system
            self._used[role] += cpu - self._last_cpu.get(pid, cpu if not self.samples else 0.0)
            self._last_cpu[pid] = cpu
        machine = psutil.cpu_times()
        busy = machine.user + machine.nice + machine.system + getattr(machine, "irq", 0.0) + \
            getattr(machine, "softirq", 0.0)  # guest time is inside user already
        used = dict(self._used)
        used["other"] = busy - sum(self._used.values())
        used["steal"] = getattr(machine, "steal", 0.0)  # a virtual machine's cores lent to other guests
        used["idle"] = machine.idle + getattr(machine, "iowait", 0.0)
        self.samples.append((time.time(), used))

    def _run(self) -> None:
        next_rescan = time.monotonic() + self.rescan_s
        while not self._stop.wait(self.period_s):
            if time.monotonic() >= next_rescan:
                self._rescan()
                next_rescan = time.monotonic() + self.rescan_s
            self._sample()

    def cores_between(self, start: float, end: float) -> dict[str, float]:
        """Mean cores each role used between wall times `start` and `end` (time.time()); they sum to the
        cores the machine has (psutil's count, which may exceed this process's affinity)."""
        if len(self.samples) < 2 or not self.samples[0][0] <= start < end <= self.samples[-1][0]:
            raise ValueError(f"no core-use samples span {start:.2f}..{end:.2f}")
        times = np.array([t for t, _ in self.samples])

        def at(role: str, moment: float) -> float:
            return float(np.interp(moment, times, [used[role] for _, used in self.samples]))

        return {role: max(0.0, (at(role, end) - at(role, start)) / (end - start)) for role in ROLES}
