"""The Ray runtime against real Ray: local workers, a 2-node cluster, worker deaths, job submission."""

import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import ray
from ray.cluster_utils import Cluster

from cluster.runtime import RayWorkerPool
from colmar.config import load_config
from colmar.train.config import ExperimentConfig
from colmar.train.trainer import Trainer

REPO = Path(__file__).resolve().parents[1]
CI = REPO / "configs" / "ci.yaml"
# Ray 2.60 clusters use token auth; clients read ~/.ray/auth_token only with RAY_AUTH_MODE=token.
ENV = {**os.environ, "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "WANDB_MODE": "offline", "RAY_AUTH_MODE": "token",
       "PATH": f"{Path(sys.executable).parent}:{os.environ['PATH']}"}


def ci_config(*overrides):
    return load_config(ExperimentConfig, CI, ["train.workers=2", *overrides])


def read_metrics(run_dir):
    return [json.loads(line) for line in (Path(run_dir) / "metrics.jsonl").read_text().splitlines()]


def test_local_two_worker_training_writes_checkpoints_and_metrics(local_ray, tmp_path):
    config = ci_config()
    pool = RayWorkerPool(config)
    locations = pool.locations()
    assert len({where["pid"] for where in locations}) == 2
    if len(os.sched_getaffinity(0)) >= 2:  # each on a core of its own (train.pin_workers)
        claims = [where["cores"] for where in locations]
        assert all(len(claim) == 1 for claim in claims) and claims[0] != claims[1]
    Trainer(config, tmp_path / "run", pool=pool).run(show_progress=False)
    rows = read_metrics(tmp_path / "run")
    assert [row["iteration"] for row in rows] == [1, 2, 3, 4]
    assert all(row["fragments"] == 2 and row["stale_fragments"] == 0 for row in rows)
    assert {"worker_0_env_steps_per_s", "worker_1_env_steps_per_s"} <= rows[-1].keys()
    assert rows[-1]["env_steps"] == 4 * 2 * 16 * 2  # iterations x workers x steps x agents
    assert len(list((tmp_path / "run" / "checkpoints").glob("ckpt_*.pt"))) == 2


def test_two_node_cluster_runs_workers_on_both_nodes(tmp_path):
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    cluster.add_node(num_cpus=1)
    try:
        ray.init(address=cluster.address, namespace="colmar")
        cluster.wait_for_nodes()
        config = ci_config("train.iterations=1")
        pool = RayWorkerPool(config)
        nodes = {where["node_id"] for where in pool.locations()}
        assert len(nodes) == 2
        Trainer(config, tmp_path / "run", pool=pool).run(show_progress=False)
        assert read_metrics(tmp_path / "run")[-1]["fragments"] == 2
    finally:
        ray.shutdown()
        cluster.shutdown()


class KillDuringCollection(RayWorkerPool):
    """Kills worker 1 in the middle of iteration 2's collection, by the given method; before iteration 6's
    collection waits until Ray has it back (a restart under the suite's load may take longer than 4 iterations)."""

    def __init__(self, config, method):
        super().__init__(config)
        self.method, self.calls = method, 0

    def collect(self, steps):
        self.calls += 1
        if self.calls == 2:
            victim = self.workers[1]
            if self.method == "ray.kill":
                threading.Timer(0.5, lambda: ray.kill(victim, no_restart=False)).start()
            else:  # a hard exit inside the actor process, 0.5 s into the collection
                ray.get(victim.__ray_call__.remote(
                    lambda actor: threading.Timer(0.5, os._exit, (1,)).start() or True))
        if self.calls == 6:
            self._wait_until_restarted(1)
        return super().collect(steps)


# ray.kill takes the same path as a crash once Ray reports it: the slow marker keeps CI to the crash
@pytest.mark.parametrize("method", [pytest.param("ray.kill", marks=pytest.mark.slow), "os._exit"])
def test_killed_worker_is_logged_dropped_and_comes_back(local_ray, tmp_path, method):
    config = ci_config("train.iterations=7", "ppo.rollout_steps=48", "env.budget=48")
    Trainer(config, tmp_path / "run", pool=KillDuringCollection(config, method)).run(show_progress=False)
    rows = read_metrics(tmp_path / "run")
    assert [row["iteration"] for row in rows] == list(range(1, 8))
    failed = rows[1]
    assert failed["fragments"] == 1 and failed["events"][0]["event"] == "worker_failed"
    assert failed["events"][0]["worker"] == 1
    # While Ray restarts the actor its calls fail fast and are dropped; then it delivers again,
    # collecting with the weights of the current iteration (stale fragments would be rejected).
    assert rows[-1]["fragments"] == 2 and rows[-1]["stale_fragments"] == 0


def test_recollect_mode_fetches_the_lost_fragment_again(local_ray, tmp_path):
    config = ci_config("train.iterations=2", "train.on_worker_failure=recollect", "ppo.rollout_steps=48",
                       "env.budget=48")
    Trainer(config, tmp_path / "run", pool=KillDuringCollection(config, "ray.kill")).run(show_progress=False)
    rows = read_metrics(tmp_path / "run")
    assert rows[1]["fragments"] == 2 and rows[1]["events"][0]["action"] == "recollect"


class HangDuringCollection(RayWorkerPool):
    """Worker 1 stops answering, alive, in iteration 2: its collection sleeps for an hour."""

    def collect(self, steps):
        self.calls = getattr(self, "calls", 0) + 1
        if self.calls == 2:
            def hang(actor):
                actor.collector.collect = lambda steps: time.sleep(3600)
                return True

            ray.get(self.workers[1].__ray_call__.remote(hang))
        return super().collect(steps)


def test_a_hung_worker_is_killed_after_the_timeout_and_the_run_goes_on(local_ray, tmp_path):
    config = ci_config("train.iterations=3", "train.worker_timeout_s=15", "train.on_worker_failure=recollect",
                       "ppo.rollout_steps=48", "env.budget=48")
    started = time.monotonic()
    Trainer(config, tmp_path / "run", pool=HangDuringCollection(config)).run(show_progress=False)
    assert time.monotonic() - started < 600  # not the hour the worker sleeps
    rows = read_metrics(tmp_path / "run")
    assert [row["iteration"] for row in rows] == [1, 2, 3]
    assert "events" not in rows[0]  # the first collection, which waits for the constructors, is not timed
    events = rows[1]["events"]
    assert [(event["event"], event["worker"]) for event in events] == [("worker_hung", 1), ("worker_failed", 1)]
    assert rows[1]["fragments"] == 2  # killed, restarted by Ray, and its fragment collected again
    assert rows[2]["fragments"] == 2 and "events" not in rows[2]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow  # 1.5 min: a real `ray start --head` and a job; the two-node test covers the cluster in CI
def test_ray_start_head_and_job_submit_succeeds(tmp_path):
    port, dashboard = _free_port(), _free_port()
    ray_bin = shutil.which("ray", path=ENV["PATH"])
    subprocess.run([ray_bin, "start", "--head", f"--port={port}", "--num-cpus=2", "--dashboard-host=127.0.0.1",
                    f"--dashboard-port={dashboard}", "--disable-usage-stats"], check=True, env=ENV,
                   capture_output=True, timeout=180)
    try:
        address = f"http://127.0.0.1:{dashboard}"
        run_dir = tmp_path / "job-run"
        submitted = subprocess.run(
            [ray_bin, "job", "submit", "--address", address, "--working-dir", str(REPO), "--",
             "python", "-m", "colmar", "train", "--config", "configs/ci.yaml", "--workers", "1", "--iterations", "2",
             "--run-dir", str(run_dir), "--quiet"], env=ENV, capture_output=True, text=True, timeout=600)
        assert submitted.returncode == 0, submitted.stdout[-3000:] + submitted.stderr[-3000:]
        job_id = next(line.split("'")[1] for line in submitted.stdout.splitlines() if "submitted successfully" in line)
        status = subprocess.run([ray_bin, "job", "status", "--address", address, job_id], env=ENV,
                                capture_output=True, text=True, timeout=60)
        plain = re.sub(r"\x1b\[[0-9;]*m", "", status.stdout)
        assert f"Job '{job_id}' succeeded" in plain, plain
        assert [row["iteration"] for row in read_metrics(run_dir)] == [1, 2]
    finally:
        subprocess.run([ray_bin, "stop", "--force"], env=ENV, capture_output=True, timeout=120)


def test_killed_trainer_resumes_to_the_same_final_iteration(tmp_path):
    run_dir = tmp_path / "run"
    command = [sys.executable, "-m", "colmar", "train", "--config", str(CI), "--workers", "0", "--iterations", "6",
               "--quiet", "train.checkpoint_every=1"]
    trainer = subprocess.Popen([*command, "--run-dir", str(run_dir)], env=ENV, cwd=REPO,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    metrics = run_dir / "metrics.jsonl"
    deadline = time.time() + 300
    while time.time() < deadline and not (metrics.exists() and len(metrics.read_text().splitlines()) >= 3):
        time.sleep(0.2)
    os.killpg(trainer.pid, signal.SIGKILL)
    trainer.wait()
    assert len(read_metrics(run_dir)) < 6
    resumed = subprocess.run([sys.executable, "-m", "colmar", "train", "--resume", str(run_dir), "--iterations", "6",
                              "--quiet"], env=ENV, cwd=REPO, capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    rows = read_metrics(run_dir)
    assert [row["iteration"] for row in rows] == [1, 2, 3, 4, 5, 6]
    assert [row["env_steps"] for row in rows] == [32 * i for i in range(1, 7)]


def test_a_lost_ray_head_ends_training_with_one_line_and_the_resume_command(tmp_path):
    """Issue 19 A.4: the cluster's head stops mid-run; the trainer exits 3 with one line, and resumes."""
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 2, "include_dashboard": False})
    # The head's processes took this process's environment: its auth mode (an earlier ray.init may have set
    # RAY_AUTH_MODE here) must be the trainer's too, or the cluster cancels the trainer's actors.
    env = {key: value for key, value in ENV.items() if key != "RAY_AUTH_MODE"}
    if "RAY_AUTH_MODE" in os.environ:
        env["RAY_AUTH_MODE"] = os.environ["RAY_AUTH_MODE"]
    run_dir = tmp_path / "run"
    trainer = subprocess.Popen([sys.executable, "-m", "colmar", "train", "--config", str(CI), "--workers", "1",
                                "--iterations", "1000", "--quiet", "--address", cluster.address,
                                "--run-dir", str(run_dir), "train.checkpoint_every=1"],
                               env=env, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        metrics = run_dir / "metrics.jsonl"
        deadline = time.time() + 300
        while time.time() < deadline and not (metrics.exists() and len(metrics.read_text().splitlines()) >= 2):
            assert trainer.poll() is None, trainer.communicate()[1][-3000:]
            time.sleep(0.2)
    finally:
        cluster.shutdown()  # the head and its workers stop; the trainer's process is not Ray's
    lost_at = time.monotonic()
    _, err = trainer.communicate(timeout=120)
    seconds = time.monotonic() - lost_at
    assert trainer.returncode == 3, err[-3000:]
    ours = [line for line in err.splitlines() if line.startswith("colmar:")]  # beside Ray's own C++ log lines
    assert len(ours) == 1 and re.fullmatch(
        # said by the trainer, or by the process watching it when Ray ended the trainer first
        rf"colmar: error: .*the Ray cluster .*went away.*; `colmar train --resume "
        rf"{re.escape(str(run_dir))}` continues from ckpt_\d+\.pt", ours[0]), err[-3000:]
    assert seconds < 60, seconds
    done = len(read_metrics(run_dir))
    resumed = subprocess.run([sys.executable, "-m", "colmar", "train", "--resume", str(run_dir), "--workers", "0",
                              "--iterations", str(done + 1), "--quiet"], env=ENV, cwd=REPO, capture_output=True,
                             text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert [row["iteration"] for row in read_metrics(run_dir)] == list(range(1, done + 2))
    print(json.dumps({"fault": "ray head lost", "exit_s": round(seconds, 1), "line": ours[0]}))


def test_a_head_whose_port_closes_late_is_still_seen_going_away():
    """The race behind the lost-head test's rare failure: the driver ends when the head's raylet stops, the
    head's GCS port closes seconds later. The supervisor watches the port for a while, not once."""
    from colmar.app.train import stops_answering

    server = socket.create_server(("127.0.0.1", 0))
    address = f"127.0.0.1:{server.getsockname()[1]}"
    threading.Timer(2.0, server.close).start()
    assert stops_answering(address, watch_s=10.0)
    server = socket.create_server(("127.0.0.1", 0))
    try:
        started = time.monotonic()
        assert not stops_answering(f"127.0.0.1:{server.getsockname()[1]}", watch_s=1.0)
        assert time.monotonic() - started < 5
    finally:
        server.close()


def test_ctrl_c_stops_a_ray_training_promptly_with_one_line(tmp_path):
    """Issue 19: Ctrl-C (SIGINT to the terminal's process group) ends a Ray-worker run within seconds."""
    run_dir = tmp_path / "run"
    trainer = subprocess.Popen([sys.executable, "-m", "colmar", "train", "--config", str(CI), "--workers", "1",
                                "--iterations", "1000", "--quiet", "--run-dir", str(run_dir)],
                               env=ENV, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               start_new_session=True)
    metrics = run_dir / "metrics.jsonl"
    deadline = time.time() + 300
    while time.time() < deadline and not (metrics.exists() and metrics.read_text().count("\n") >= 2):
        assert trainer.poll() is None, trainer.communicate()[1][-3000:]
        time.sleep(0.2)
    os.killpg(trainer.pid, signal.SIGINT)
    interrupted_at = time.monotonic()
    _, err = trainer.communicate(timeout=120)
    seconds = time.monotonic() - interrupted_at
    assert trainer.returncode == 130, err[-3000:]
    assert [line for line in err.splitlines() if line.startswith("colmar:")] == ["colmar: interrupted"], err[-3000:]
    assert seconds < 30, seconds
    print(json.dumps({"fault": "ctrl-c", "exit_s": round(seconds, 1)}))


class CountingRayPool(RayWorkerPool):
    """Counts the collections it hands to workers and those still running when it closes."""

    submitted = 0
    in_flight_at_close = 0

    def _submit(self, index, steps):
        self.submitted += 1
        return super()._submit(index, steps)

    def close(self):
        self.in_flight_at_close = len(self._in_flight)
        super().close()


# lag 0 (what was collected during an update is dropped and collected again) runs under the slow marker
@pytest.mark.parametrize("lag", [1, pytest.param(0, marks=pytest.mark.slow)])
def test_async_mode_bounds_the_policy_lag_and_counts_dropped_fragments(local_ray, tmp_path, lag):
    config = ci_config("train.mode=async", f"train.max_policy_lag={lag}", "train.iterations=4")
    pool = CountingRayPool(config)
    Trainer(config, tmp_path / "run", pool=pool).run(show_progress=False)
    rows = read_metrics(tmp_path / "run")
    assert [row["iteration"] for row in rows] == [1, 2, 3, 4]
    assert all(row["fragments"] == 2 and row["policy_lag_max"] <= lag for row in rows)
    # Every fragment a worker was asked for was learned from, dropped and counted, or still running at the end
    # (no timing assumed: a slow worker may legitimately deliver a fragment past the bound).
    used_or_dropped = sum(row["fragments"] + row["stale_fragments"] for row in rows)
    assert pool.submitted == used_or_dropped + pool.in_flight_at_close
    # The progress line's rate: async fragments cost the whole iteration (their wait may be ~0 s), not the wait.
    for before, row in zip(rows, rows[1:]):
        steps = row["env_steps"] - before["env_steps"]
        assert row["env_steps_per_s"] == pytest.approx(steps / row["iteration_seconds"])
    if lag:  # workers collect on during the update: iteration 2 starts with fragments of the first weights
        assert rows[1]["policy_lag_max"] == 1
    else:  # what was collected during an update is one update old: dropped, counted, collected again
        assert sum(row["stale_fragments"] for row in rows[1:]) >= 2


class InterruptedRayPool(RayWorkerPool):
    """Interrupted on its third collection, as a trainer stopped with Ctrl-C."""

    calls = 0

    def collect(self, steps):
        self.calls += 1
        if self.calls == 3:
            raise KeyboardInterrupt("simulated stop")
        return super().collect(steps)


def test_a_resumed_ray_run_continues_exactly_as_an_uninterrupted_one(local_ray, tmp_path):
    from tests.test_train import assert_same_learning

    config = ci_config("train.iterations=4", "train.checkpoint_every=2", "train.learner_threads=1", "env.budget=12",
                       "train.slots_per_worker=2")
    Trainer(config, tmp_path / "straight", pool=RayWorkerPool(config)).run(show_progress=False)
    with pytest.raises(KeyboardInterrupt):
        Trainer(config, tmp_path / "resumed", pool=InterruptedRayPool(config)).run(show_progress=False)
    Trainer(config, tmp_path / "resumed", resume=True, pool=RayWorkerPool(config)).run(show_progress=False)
    assert_same_learning(read_metrics(tmp_path / "resumed"), read_metrics(tmp_path / "straight"))
