"""Where a process's time goes: seconds accumulated per named stage (env step parts, resets, policy).

One process-wide `StageClock`, always on: a stage costs two `perf_counter` calls (~1 us against
an agent-step's ~10 ms). Times are exclusive: a stage entered inside another pauses the outer
one, so the stages of a run add up to the time they cover. A rollout worker hands its totals out
with every fragment and starts again (`take`).
"""

from __future__ import annotations

import time
from collections import defaultdict
from contextlib import contextmanager


class StageClock:
    def __init__(self):
        self.seconds: defaultdict[str, float] = defaultdict(float)
        self._open: list[list] = []  # [name, time its current stretch began], innermost last

    @contextmanager
    def stage(self, name: str):
        now = time.perf_counter()
        if self._open:  # pause the enclosing stage
            outer = self._open[-1]
            self.seconds[outer[0]] += now - outer[1]
        self._open.append([name, now])
        try:
            yield
        finally:
            now = time.perf_counter()
            inner = self._open.pop()
            self.seconds[inner[0]] += now - inner[1]
            if self._open:
                self._open[-1][1] = now  # the enclosing stage goes on from here

    def take(self) -> dict[str, float]:
        """The seconds per stage since the last take, and start again."""
        taken = dict(self.seconds)
        self.seconds.clear()
        return taken


CLOCK = StageClock()
stage = CLOCK.stage


def fragment_stage_ms(fragments) -> dict[str, float]:
    """Milliseconds per agent-step of each stage over `fragments` (rollouts.Fragment), plus `other`: the
    rest of their collection time (BatchedEnvs' bookkeeping, infos, Python between the stages)."""
    steps = sum(fragment.agent_steps for fragment in fragments)
    if not steps:
        return {}
    totals: defaultdict[str, float] = defaultdict(float)
    for fragment in fragments:
        for name, seconds in fragment.stage_seconds.items():
            totals[name] += seconds
        totals["other"] += fragment.collect_seconds - sum(fragment.stage_seconds.values())
    return {name: 1000.0 * seconds / steps for name, seconds in sorted(totals.items())}
