"""Each rollout worker on a core of its own: claims in real processes, released when a claimant dies (a real
local Ray pool's workers holding distinct cores: tests/test_cluster.py)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

CORES = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
needs_two_cores = pytest.mark.skipif(len(CORES) < 2, reason="pinning needs a process allowed two cores or more")

CLAIMANT = """
import json, os, sys
from pathlib import Path
from cluster.affinity import claim_cores
cores = claim_cores(1, Path(sys.argv[1]))
print(json.dumps([cores, sorted(os.sched_getaffinity(0))]), flush=True)
sys.stdin.read()  # hold the claim until the test closes stdin
"""


def claimant(lock_dir):
    """A process that claims one core and holds it; returns it with (claimed, its affinity) as read back."""
    process = subprocess.Popen([sys.executable, "-c", CLAIMANT, str(lock_dir)], stdin=subprocess.PIPE,
                               stdout=subprocess.PIPE, text=True, cwd=Path(__file__).resolve().parents[1])
    claimed, allowed = json.loads(process.stdout.readline())
    return process, claimed, allowed


def release(process):
    process.stdin.close()
    process.wait(timeout=30)


@needs_two_cores
def test_claimants_get_distinct_cores_until_none_is_free_and_a_dead_ones_core_is_free_again(tmp_path):
    holders, claims = [], []
    for _ in CORES:
        process, claimed, allowed = claimant(tmp_path)
        holders.append(process)
        claims.append(claimed)
        assert len(claimed) == 1 and allowed == claimed  # pinned to the one core it claimed
    assert sorted(core for claim in claims for core in claim) == CORES
    assert claims[0] == [CORES[-1]]  # the highest first: core 0 takes the interrupts
    extra, claimed, allowed = claimant(tmp_path)
    assert claimed == [] and allowed == CORES  # none free: stays as it was
    release(extra)
    holders[0].kill()  # dies without releasing anything itself: the OS drops its lock
    holders[0].wait(timeout=30)
    again, claimed, _ = claimant(tmp_path)
    assert claimed == claims[0]
    for process in [again, *holders[1:]]:
        release(process)


def test_the_worker_module_and_the_configs_load_no_open3d_before_the_worker_claims_its_core():
    """Ray imports cluster.worker (and the config it is built from) in the worker before the actor's
    __init__ claims a core: Open3D loaded then would size its thread pool for every core."""
    probe = "import sys, cluster.worker, colmar.train.config; print('open3d' in sys.modules)"
    loaded = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert loaded.stdout.strip() == "False"
