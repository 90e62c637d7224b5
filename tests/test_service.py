"""The evaluation service on real Ray: a detached named actor, a SQLite store, failures and restarts."""

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
import ray
from ray.cluster_utils import Cluster

from colmar.config import to_dict
from colmar.env import EnvConfig
from colmar.errors import ColmarError
from services import evaluation as service
from services.jobs import JobSpec, JobStore, make_spec
from tests.wandb_records import history_rows, read_records

TINY_ENV = to_dict(EnvConfig(num_agents=1, budget=12))


def tiny_spec(scenes="procedural-eval:1", **changes) -> JobSpec:
    fields = dict(methods="random", scenes=scenes, agents="1", budgets="12", seeds="1", env=TINY_ENV)
    fields.update(changes)
    return make_spec(**fields)


@pytest.fixture
def local_cluster():
    ray.init(address="local", num_cpus=2, include_dashboard=False, namespace="colmar", log_to_driver=False)
    yield
    service.stop_service()
    ray.shutdown()


def wait_state(job_id, states, timeout_s=300):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        entry = service.job(job_id)
        if entry["state"] in states:
            return entry
        time.sleep(0.2)
    raise AssertionError(f"{job_id} never reached {states}: {service.job(job_id)}")


def test_three_jobs_one_failing_survive_a_killed_service(local_cluster, tmp_path):
    broken = tmp_path / "broken.ply"
    broken.write_bytes(b"ply\nformat binary_little_endian 1.0\nthis is not a mesh")
    folder = tmp_path / "service"
    service.start_service(folder, {"wandb_mode": "offline"})
    slow = service.submit(tiny_spec(reconstruct="all", splat_iterations=30), "slow")["id"]
    failing = service.submit(tiny_spec(scenes=str(broken)), "failing")["id"]
    plain = service.submit(tiny_spec(methods="random,greedy"))["id"]
    assert plain.startswith("job-")

    wait_state(slow, ("running",))
    first_pid = service.call("info")["pid"]
    ray.kill(service.service_handle(), no_restart=False)  # the process dies mid-job; Ray restarts the actor
    finished = service.wait_for([slow, failing, plain], timeout_s=600)

    info = service.call("info")
    assert info["pid"] != first_pid and info["requeued"] == [slow]
    by_id = {entry["id"]: entry for entry in finished}
    assert [by_id[i]["state"] for i in (slow, failing, plain)] == ["done", "failed", "done"]
    assert by_id[slow]["attempts"] == 2 and by_id[plain]["attempts"] == 1
    assert "broken.ply" in by_id[failing]["error"] and "Traceback" in by_id[failing]["error"]
    assert by_id[failing]["result"] is None

    result = by_id[slow]["result"]
    job_dir = folder / "jobs" / slow
    assert result["out"] == str(job_dir)
    rows = [json.loads(line) for line in (job_dir / "eval" / "results.jsonl").read_text().splitlines()]
    assert [(r["method"], r["agents"], r["budget"], r["seed"]) for r in rows] == [("random", 1, 12, 0)]
    splat = result["reconstructions"]["random"]
    assert splat["psnr"] > 5 and splat["gaussians"] > 0 and splat["tsdf_mesh_psnr"] > 5  # the map, scored beside
    assert "## 3DGS on 32 held-out test views" in result["tables"] and "| random | " in result["tables"]
    for name in ("episodes/random/views.npz", "episodes/random/tsdf_mesh.ply", "episodes/random/map_progress.png",
                 "splats/random/gaussians.ply", "splats/random/test_views.png", "splats/photometric.png",
                 "splats/psnr_by_distance.png", "result.json"):
        assert (job_dir / name).is_file(), name
    assert [s["method"] for s in by_id[plain]["result"]["summary"]] == ["random", "greedy"]

    # W&B: one offline run of job type "eval" per finished job, with the table's figures.
    run_file, = sorted((job_dir / "wandb").glob("offline-run-*/run-*.wandb"))
    records = read_records(run_file)
    run = next(r.run for r in records if r.WhichOneof("record_type") == "run")
    assert run.job_type == "eval" and run.run_id == f"eval-{slow}"
    history = history_rows(records)
    assert history[-1]["random/N1_T12/coverage_mean"] == pytest.approx(rows[0]["coverage"])
    assert history[-1]["random/3dgs/psnr"] == pytest.approx(splat["psnr"])
    assert history[-1]["random/3dgs/tsdf_mesh_psnr"] == pytest.approx(splat["tsdf_mesh_psnr"])
    images = {path.name.split("_")[0] for path in (run_file.parent / "files" / "media").rglob("*.png")}
    assert {"test", "map", "coverage", "photometric", "psnr"} <= images, images
    assert history[-1]["random/3dgs/nearest_view_m"] == pytest.approx(splat["nearest_view_m"])
    assert list((run_file.parent / "files" / "media" / "table").rglob("summary*.table.json"))

    # Idempotent: the same spec again is the same job, and a new service on the folder reruns nothing.
    again = service.submit(tiny_spec(methods="random,greedy"))
    assert again == {"id": plain, "new": False}
    with pytest.raises(ColmarError, match="different spec"):
        service.submit(tiny_spec(budgets="13"), "slow")
    assert service.stop_service()
    assert service.start_service(folder)["requeued"] == []
    assert [(e["id"], e["state"], e["attempts"]) for e in service.jobs()] == [
        (slow, "done", 2), (failing, "failed", 1), (plain, "done", 1)]


SUBMITTER = """
import random, sys, time
import ray
from cluster.session import NAMESPACE
from services import evaluation as service
from services.jobs import make_spec
address, process, env = sys.argv[1], int(sys.argv[2]), eval(sys.argv[3])
ray.init(address=address, namespace=NAMESPACE, log_to_driver=False)
rng = random.Random(process)
for k in range(10):
    spec = make_spec(methods="random", scenes="procedural-eval:1", agents="1", budgets="6", seeds="1", env=env)
    print(service.submit(spec, f"load-{process}-{k}")["id"], flush=True)
    time.sleep(rng.uniform(0.0, 0.5))
"""


@pytest.mark.slow  # 1.7 min of load; one kill of a busy service is tested in CI (the test above)
def test_jobs_from_three_submitters_end_exactly_once_through_three_service_kills(local_cluster, tmp_path):
    """Issue 19 A.6: 3 processes submit 10 jobs each at once while the service process is SIGKILLed 3 times
    mid-job; every job ends done exactly once, in one row and one folder, and none is lost."""
    import random
    import signal

    folder = tmp_path / "service"
    service.start_service(folder, {"wandb_mode": "disabled"})
    address = ray.get_runtime_context().gcs_address
    env = to_dict(EnvConfig(num_agents=1, budget=6, sensor={"width": 32, "height": 24}))
    started = time.monotonic()
    submitters = [subprocess.Popen([sys.executable, "-c", SUBMITTER, address, str(p), repr(env)],
                                   cwd=Path(__file__).parents[1], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                   text=True) for p in range(3)]
    rng, kills = random.Random(0), []
    while len(kills) < 3:
        info = service.call("info")
        if kills and info["pid"] == kills[-1]:
            continue  # the killed instance's restart is not answering yet
        deadline = time.monotonic() + 120
        while not any(e["state"] == "running" for e in service.jobs()):  # kill mid-job, at a random moment
            assert time.monotonic() < deadline, "no job ever ran"
            time.sleep(0.05)
        time.sleep(rng.uniform(0.0, 0.4))
        os.kill(info["pid"], signal.SIGKILL)
        kills.append(info["pid"])
    for submitter in submitters:
        out, err = submitter.communicate(timeout=300)
        assert submitter.returncode == 0, err
        assert len(out.split()) == 10
    ids = [f"load-{p}-{k}" for p in range(3) for k in range(10)]
    finished = service.wait_for(ids, timeout_s=600)
    seconds = time.monotonic() - started

    assert [entry["state"] for entry in finished] == ["done"] * 30, [e["error"] for e in finished if e["error"]]
    rows = service.jobs()
    assert sorted(entry["id"] for entry in rows) == sorted(ids)  # one row per job: no duplicate, none lost
    assert sorted(path.name for path in (folder / "jobs").iterdir()) == sorted(ids)
    for job_id in ids:
        job_dir = folder / "jobs" / job_id
        assert json.loads((job_dir / "result.json").read_text())["job"] == job_id
        assert len((job_dir / "eval" / "results.jsonl").read_text().splitlines()) == 1
    reruns = sum(entry["attempts"] for entry in rows) - len(ids)
    assert service.call("info")["pid"] not in kills and reruns >= 1  # interrupted jobs ran again
    print(json.dumps({"jobs": len(ids), "submitters": 3, "kills": len(kills), "reruns": reruns, "duplicates": 0,
                      "lost": 0, "wall_s": round(seconds, 1)}))


def test_bad_submissions_name_the_value(tmp_path, capsys):
    with pytest.raises(ColmarError, match="unknown method 'frontir'"):
        tiny_spec(methods="frontir")
    with pytest.raises(ColmarError, match="not-a-checkpoint"):
        tiny_spec(methods=f"ckpt:{tmp_path / 'not-a-checkpoint.pt'}")
    with pytest.raises(ColmarError, match="reconstruct='some'"):
        tiny_spec(reconstruct="some")
    with pytest.raises(ColmarError, match="--splat-iterations"):
        tiny_spec(splat_iterations=0)
    with pytest.raises(ColmarError, match="--scenes: 'procedural:1' is listed twice"):
        tiny_spec(scenes="procedural:1,procedural-train:2")  # the train split starts at seed 1
    from services.jobs import check_job_id
    with pytest.raises(ColmarError, match="job id"):
        check_job_id("../escape")
    from colmar.app.cli import main

    # Rejected before any cluster is reached: --agents would win in the evaluation, the override elsewhere.
    assert main(["service", "submit", "--methods", "random", "--scenes", "procedural:1", "num_agents=3"]) == 2
    assert "override 'num_agents=3': set num_agents with --agents" in capsys.readouterr().err


def test_the_fitted_episode_is_the_jobs_first_n_and_t_not_the_env_defaults(tmp_path):
    from services.runner import reconstruct_method

    spec = tiny_spec(env=to_dict(EnvConfig()), budgets="6", splat_iterations=2)  # env: N = 4, T = 300
    result = reconstruct_method(spec, "random", EnvConfig(), tmp_path)
    row = json.loads((tmp_path / "episodes" / "random" / "episode.json").read_text())["metrics"]
    assert (row["agents"], row["budget"], row["steps"]) == (1, 6, 6)
    assert result["views"] == 7  # (T + 1) x N


def test_no_service_is_a_clear_error(local_cluster):
    with pytest.raises(ColmarError, match="colmar service start"):
        service.jobs()


def test_store_requeues_interrupted_jobs_in_order_and_reports_corruption(tmp_path):
    store = JobStore(tmp_path / "jobs.sqlite")
    for name in ("a", "b", "c"):
        assert store.add(name, tiny_spec())
    assert not store.add("a", tiny_spec())
    assert store.claim_next()[0] == "a" and store.claim_next()[0] == "b"
    store.finish("b", error="boom")
    assert JobStore(tmp_path / "jobs.sqlite").requeue_interrupted() == ["a"]
    assert [store.claim_next()[0] for _ in range(2)] == ["a", "c"] and store.claim_next() is None
    assert store.get("a")["attempts"] == 2
    corrupt = tmp_path / "corrupt.sqlite"
    corrupt.write_bytes(os.urandom(4096))
    with pytest.raises(ColmarError, match="corrupt.sqlite"):
        JobStore(corrupt)


def test_a_stopped_services_jobs_are_read_from_its_store_read_only_without_ray(tmp_path, capsys):
    from colmar.app.cli import main

    store = JobStore(tmp_path / "jobs.sqlite")
    store.add("done-one", tiny_spec())
    store.add("queued-one", tiny_spec(seeds="2"))
    store.claim_next()
    store.finish("done-one", error="boom")
    before = (tmp_path / "jobs.sqlite").read_bytes()
    assert main(["service", "status", "--store", str(tmp_path), "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert [(entry["id"], entry["state"]) for entry in listed] == [("done-one", "failed"), ("queued-one", "queued")]
    assert main(["service", "show", "done-one", "--store", str(tmp_path)]) == 0
    assert "traceback of the failure:\nboom" in capsys.readouterr().out
    assert (tmp_path / "jobs.sqlite").read_bytes() == before  # read-only: the store is not touched
    assert main(["service", "status", "--store", str(tmp_path / "elsewhere")]) == 2
    assert f"{tmp_path / 'elsewhere' / 'jobs.sqlite'}: no job store here" in capsys.readouterr().err
    assert not (tmp_path / "elsewhere").exists()


def colmar_cli(*args, address, timeout=300):
    env = {**os.environ, "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "WANDB_MODE": "offline"}
    done = subprocess.run([sys.executable, "-m", "colmar", "service", *args, "--address", address], env=env,
                          capture_output=True, text=True, timeout=timeout)
    return done.returncode, done.stdout, done.stderr


def test_cli_drives_a_service_that_outlives_each_command(tmp_path):
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 2, "include_dashboard": False})
    try:
        address = cluster.address
        rc, _, err = colmar_cli("status", address=address)
        assert rc == 2 and "colmar service start" in err
        rc, out, err = colmar_cli("start", "--dir", str(tmp_path / "svc"), "--wandb-mode", "disabled",
                                  address=address)
        assert rc == 0 and f"{tmp_path / 'svc'}/jobs.sqlite" in out, err
        rc, out, err = colmar_cli("submit", "--methods", "random", "--scenes", "procedural-eval:1", "--agents", "1",
                                  "--budget", "8", "--seeds", "1", "--id", "cli-job", "--wait", "sensor.width=32",
                                  "sensor.height=32",
                                  address=address)
        assert rc == 0, err
        assert out.startswith("cli-job: queued") and "job cli-job: done" in out and "| random |" in out
        assert re.search(r"^job cli-job: (queued|running) \(attempt \d\)", err, re.M), err  # progress while waiting
        assert re.search(r"^job cli-job: done \(attempt 1\)", err, re.M), err
        rc, out, _ = colmar_cli("status", address=address)
        assert rc == 0 and re.search(r"^cli-job\s+done\s+1\s+random", out, re.M), out
        rc, _, err = colmar_cli("show", "no-such-job", address=address)
        assert rc == 2 and "no job 'no-such-job'" in err
        assert colmar_cli("stop", address=address)[0] == 0
        assert colmar_cli("start", "--dir", str(tmp_path / "svc"), address=address)[0] == 0
        rc, out, _ = colmar_cli("status", "cli-job", "--json", address=address)
        assert rc == 0 and json.loads(out)[0]["state"] == "done"
        assert colmar_cli("stop", address=address)[0] == 0
    finally:
        cluster.shutdown()


def test_trainer_queues_each_eval_iteration_and_goes_on(local_cluster, tmp_path, capsys):
    from colmar.config import load_config
    from colmar.train.config import ExperimentConfig
    from colmar.train.trainer import Trainer
    from services.submitter import TrainingEvaluations

    config = load_config(ExperimentConfig, Path(__file__).parents[1] / "configs" / "ci.yaml", [
        "train.iterations=2", "train.eval_every=1", "train.checkpoint_every=2", "train.keep_checkpoints=1",
        "evaluation.seeds=1", "evaluation.reconstruct=none", "env.budget=8", "ppo.rollout_steps=8"])
    run_dir = tmp_path / "run"
    evaluations = TrainingEvaluations(config, run_dir, private_cluster=True)
    trainer = Trainer(config, run_dir, evaluation_hook=evaluations)
    trainer.run(show_progress=False)
    expected = [f"train-{trainer.run_id}-iter00000{i}" for i in (1, 2)]
    assert evaluations.submitted == expected
    # Iteration 1 is no checkpoint_every iteration, yet its job has its own weights, kept from pruning.
    assert sorted(p.name for p in (run_dir / "eval-checkpoints").iterdir()) == ["ckpt_000001.pt", "ckpt_000002.pt"]
    assert [p.name for p in (run_dir / "checkpoints").glob("*.pt")] == ["ckpt_000002.pt"]
    finished = evaluations.wait(show_progress=False)
    assert [e["state"] for e in finished] == ["done", "done"]
    assert [e["result"]["summary"][0]["label"] for e in finished] == ["iter-1", "iter-2"]
    assert finished[0]["spec"]["origin"]["iteration"] == 1

    service.stop_service()  # a missing service costs a warning, never the training
    evaluations(trainer, run_dir / "checkpoints" / "ckpt_000002.pt")
    assert "not submitted" in capsys.readouterr().err and evaluations.submitted == expected
