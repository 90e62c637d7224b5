"""A core of its own for each rollout worker (Sample Factory's worker CPU affinity).

Two processes stepping the env at once on two cores ran 14-19 % slower unpinned (docs/results.md, issue 15):
the OS moves them between cores, and Open3D's TBB pool, sized from the cores a process may use when Open3D is
imported, adds a second thread per process that competes with the other one. So a worker claims its cores
before it imports Open3D.

The claim is an exclusive `flock` per core on a file in the temp dir, shared by every COLMAR process of the
user on the machine (every Ray node it runs, every training). The OS drops the lock when its process dies, so
a restarted worker finds its core free again and no claim outlives a crash.
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

_held: list = []  # this process's open lock files: its claim lasts while they stay open


def default_lock_dir() -> Path:
    """$COLMAR_CORE_LOCK_DIR, else one folder per user in the temp dir."""
    named = os.environ.get("COLMAR_CORE_LOCK_DIR")
    return Path(named) if named else Path(tempfile.gettempdir()) / f"colmar-cores-{os.getuid()}"


def claim_cores(cpus: float, lock_dir: Path | None = None) -> list[int]:
    """Pin this process to ceil(`cpus`) of its allowed cores that no other claimant holds, the highest
    first (core 0 takes most of the system's interrupts). Returns the cores, or [] where pinning is not
    possible or gains nothing: no affinity API (macOS), `cpus` of 0, as many cores wanted as the process
    may use, or too few free (the process then stays unpinned, as before)."""
    if not hasattr(os, "sched_setaffinity") or cpus <= 0:
        return []
    import fcntl

    allowed = sorted(os.sched_getaffinity(0), reverse=True)
    wanted = math.ceil(cpus)
    if wanted >= len(allowed):
        return []
    lock_dir = lock_dir or default_lock_dir()
    lock_dir.mkdir(parents=True, exist_ok=True)
    claimed: list[tuple[int, object]] = []
    for core in allowed:
        handle = open(lock_dir / f"core-{core}.lock", "w")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        claimed.append((core, handle))
        if len(claimed) == wanted:
            break
    if len(claimed) < wanted:
        for _, handle in claimed:
            handle.close()
        return []
    cores = sorted(core for core, _ in claimed)
    os.sched_setaffinity(0, cores)
    _held.extend(handle for _, handle in claimed)
    return cores
