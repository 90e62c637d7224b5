"""A longer CPU time slice for the threads of a training (Linux's EEVDF scheduler, kernel 6.12 and later).

On two cores an async training runs three busy threads: two rollout workers and the learner. The kernel then
time-shares a core between a worker and the learner in short turns (its base slice, 1.4 ms on 2 cores), so
the worker is preempted ~125 times a second and refills its caches each time. A fair task may ask for a longer
slice with sched_setattr (a SCHED_OTHER task's `sched_runtime`, which the kernel clamps to 0.1-100 ms): each
still gets its fair share of the core, in fewer, longer turns. At 50 ms a worker sharing its core with a
learner, and nothing else, is preempted ~11 times a second and collects ~8 % more per CPU-second; inside
`colmar train` other threads (Ray's, the learner moving between cores) still preempt the workers ~100-200
times a second, and the end-to-end gain measured, ~2.5 %, is within the machine's noise (docs/results.md,
issue 15). Kernels before 6.12 accept and ignore the request, which the read-back shows. No privilege needed.
"""

from __future__ import annotations

import ctypes
import os
import sys

# (sched_setattr, sched_getattr) syscall numbers; Python's os module has neither.
_SYSCALLS = {"x86_64": (314, 315), "aarch64": (274, 275)}


class _SchedAttr(ctypes.Structure):  # struct sched_attr, SCHED_ATTR_SIZE_VER0 (48 bytes)
    _fields_ = [("size", ctypes.c_uint32), ("sched_policy", ctypes.c_uint32), ("sched_flags", ctypes.c_uint64),
                ("sched_nice", ctypes.c_int32), ("sched_priority", ctypes.c_uint32),
                ("sched_runtime", ctypes.c_uint64), ("sched_deadline", ctypes.c_uint64),
                ("sched_period", ctypes.c_uint64)]


def _thread_slice_ms(libc, get: int, thread_id: int) -> float | None:
    attr = _SchedAttr()
    if libc.syscall(get, thread_id, ctypes.byref(attr), ctypes.sizeof(attr), 0) != 0:
        return None
    return attr.sched_runtime / 1e6 if attr.sched_policy == 0 else None


def request_cpu_slice(milliseconds: float) -> float | None:
    """Ask for a `milliseconds` slice for every thread of this process (threads started later inherit it from
    the one that starts them). Returns the slice the kernel reports back for the calling thread, or None where
    it cannot be asked (not Linux, an unknown architecture, a thread not under the fair scheduler) or was not
    taken (a kernel before 6.12 reports 0). `milliseconds` <= 0 asks nothing."""
    if milliseconds <= 0 or not sys.platform.startswith("linux") or os.uname().machine not in _SYSCALLS:
        return None
    set_call, get_call = _SYSCALLS[os.uname().machine]
    libc = ctypes.CDLL(None, use_errno=True)
    for thread in os.listdir("/proc/self/task"):
        thread_id = int(thread)
        # only fair-scheduled threads: setting SCHED_OTHER would move a SCHED_BATCH or SCHED_IDLE one
        if _thread_slice_ms(libc, get_call, thread_id) is None:
            continue
        try:  # the thread's nice stays as it is: sched_setattr sets both
            nice = os.getpriority(os.PRIO_PROCESS, thread_id)
        except OSError:  # the thread ended meanwhile
            continue
        attr = _SchedAttr(size=ctypes.sizeof(_SchedAttr), sched_policy=0, sched_nice=nice,
                          sched_runtime=int(milliseconds * 1e6))
        libc.syscall(set_call, thread_id, ctypes.byref(attr), 0)
    taken = _thread_slice_ms(libc, get_call, 0)
    return taken or None
