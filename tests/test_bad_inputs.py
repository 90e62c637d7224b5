"""The bad-input sweep (issue 19 B): each bad input through the CLI gives one clear line naming the
value, exit code 2, and leaves nothing written."""

import numpy as np
import pytest
import trimesh

from colmar.app.cli import main
from conftest import one_line_error

EVAL = ["evaluate", "--methods", "random", "--scenes", "procedural:3:rooms=1", "--seeds", "1", "--quiet"]
SUBMIT = ["service", "submit", "--methods", "random", "--scenes", "procedural:3:rooms=1", "--seeds", "1"]


@pytest.mark.parametrize("args, message", [
    (["--agents", "1,,2"], "--agents: expected integers separated by commas, got '1,,2'"),
    (["--agents", "2,"], "--agents: expected integers separated by commas, got '2,'"),
    (["--agents", "0"], "--agents: team sizes must be 1-8, got 0"),
    (["--agents", "100"], "--agents: team sizes must be 1-8, got 100"),
    (["--budget", "0"], "--budget: budgets must be >= 1, got 0"),
    (["--budget", "-1"], "--budget: budgets must be >= 1, got -1"),
    (["--methods", "random,,greedy"], "--methods: an empty item in 'random,,greedy'"),
])
def test_evaluate_and_service_submit_share_one_rule_for_lists_and_ranges(args, message, tmp_path, capsys):
    out = tmp_path / "ev"
    assert main([*EVAL, "--out", str(out), *args]) == 2
    assert message in one_line_error(capsys)
    assert not out.exists()
    # The service refuses the same spec at submit, before it looks for a cluster or queues anything.
    assert main([*SUBMIT, "--address", "127.0.0.1:1", *args]) == 2
    assert message in one_line_error(capsys)


def test_service_submit_refuses_a_timeout_that_is_not_positive(capsys):
    assert main([*SUBMIT, "--address", "127.0.0.1:1", "--wait", "--timeout", "-1"]) == 2
    assert "--timeout -1: seconds --wait waits must be positive" in one_line_error(capsys)


def test_a_command_that_runs_one_scene_refuses_a_list(capsys):
    assert main(["rollout", "--scene", "procedural-eval:2", "--budget", "2"]) == 2
    assert "--scene procedural-eval:2: names 2 scenes; `colmar rollout` runs one" in one_line_error(capsys)
    assert main(["rollout", "--scene", "procedural:1,procedural:2", "--budget", "2"]) == 2
    assert "names 2 scenes" in one_line_error(capsys)


def test_scenes_info_takes_the_same_lists_as_evaluate(capsys):
    assert main(["scenes", "info", "procedural:1:rooms=1,procedural:2:rooms=1"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0] + ":" + line.split(":")[1] for line in out] == ["procedural:1", "procedural:2"]


def test_scenes_generate_writes_the_format_its_extension_names_and_never_overwrites(tmp_path, capsys):
    obj = tmp_path / "gen.obj"
    assert main(["scenes", "generate", "--seed", "3", "--rooms", "1", "--out", str(obj)]) == 0
    assert obj.read_text().lstrip().startswith(("#", "v "))  # OBJ text, not PLY bytes
    assert len(trimesh.load(obj, file_type="obj", force="mesh").faces) > 0
    before = obj.read_bytes()
    assert main(["scenes", "generate", "--seed", "4", "--out", str(obj)]) == 2
    assert f"--out {obj}: already exists; pass --overwrite" in one_line_error(capsys)
    assert obj.read_bytes() == before
    assert main(["scenes", "generate", "--seed", "4", "--rooms", "1", "--out", str(obj), "--overwrite"]) == 0
    assert obj.read_bytes() != before
    assert main(["scenes", "generate", "--seed", "3", "--out", str(tmp_path / "gen.xyz")]) == 2
    assert "unknown mesh format '.xyz'" in one_line_error(capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["gen.obj"]  # no partial file left behind


def test_a_text_file_named_obj_is_not_a_mesh(tmp_path, capsys):
    fake = tmp_path / "notes.obj"
    fake.write_text("shopping list\nmilk\n")
    assert main(["scenes", "info", str(fake)]) == 2
    assert f"{fake}: not a mesh: no vertices found" in one_line_error(capsys)


@pytest.mark.parametrize("side, message", [
    (5000.0, "5,000.0 x 5,000.0 x 3,000.0 m is too large for an indoor scene (at most 100 m a side); a mesh in "
             "millimetres needs --scale 0.001"),
    (80.0, "80.0 x 80.0 x 48.0 m makes"),
])
def test_a_mesh_in_the_wrong_units_is_refused_before_anything_is_allocated(side, message, tmp_path, capsys):
    huge = tmp_path / "room.ply"
    trimesh.creation.box(extents=(side, side, 0.6 * side)).export(huge)
    assert main(["scenes", "info", str(huge)]) == 2
    assert message in one_line_error(capsys)


def test_a_wrong_up_axis_is_named_in_one_warning_line(tmp_path, capsys):
    from colmar.scenes.procedural import generate_procedural_mesh

    y_up = tmp_path / "room.ply"
    mesh = generate_procedural_mesh(5, n_rooms=2)
    mesh.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))  # z-up -> y-up
    mesh.export(y_up)
    assert main(["scenes", "info", str(y_up), "--up-axis", "z"]) == 0
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith(f"colmar: warning: {y_up}: up axis z looks wrong")
    assert "the mesh looks y-up (--up-axis y" in err
    assert main(["scenes", "info", str(y_up), "--up-axis", "y"]) == 0
    assert capsys.readouterr().err == ""


def test_a_named_address_where_no_ray_answers_is_one_line_within_seconds(capsys):
    import time

    started = time.monotonic()
    assert main(["service", "status", "--address", "127.0.0.1:1"]) == 2
    assert "no Ray cluster answers at 127.0.0.1:1" in one_line_error(capsys)
    assert time.monotonic() - started < 10
    assert main(["service", "status", "--address", "nonsense"]) == 2
    assert "--address 'nonsense': expected HOST:PORT" in one_line_error(capsys)


def test_a_service_command_without_an_address_never_joins_an_unrelated_ray(another_ray, tmp_path):
    import os
    import subprocess
    import sys

    # RAY_TMPDIR: where Ray keeps its record of the cluster `ray start` made; none there. Ray's own "auto"
    # address would have joined `another_ray`, e.g. a trainer's private Ray, and a service started there
    # would end with it.
    env = {key: value for key, value in os.environ.items() if key != "RAY_ADDRESS"}
    done = subprocess.run([sys.executable, "-m", "colmar", "service", "status"], capture_output=True, text=True,
                          env={**env, "RAY_TMPDIR": str(tmp_path)}, timeout=120)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "no cluster made by `ray start` on this machine" in lines[0], done.stderr


def test_a_service_command_leaves_a_later_local_ray_working(capsys):
    # Once Ray is imported, its auth mode is fixed; setting RAY_AUTH_MODE then only reached the GCS of the
    # next local cluster, which refused its own driver (every later Ray test of a CI run failed). Ray's own
    # ray.init sets RAY_AUTH_MODE consistently for itself and its children: tests leave that one alone.
    import os

    import ray

    mode = os.environ.get("RAY_AUTH_MODE")
    assert main(["service", "status", "--address", "127.0.0.1:1"]) == 2
    assert os.environ.get("RAY_AUTH_MODE") == mode
    ray.init(address="local", num_cpus=1, include_dashboard=False)
    try:
        assert ray.get(ray.put(7)) == 7
    finally:
        ray.shutdown()


def test_ctrl_c_in_submit_wait_says_the_job_keeps_running_and_how_to_follow_it(monkeypatch, capsys):
    from services import commands, evaluation

    monkeypatch.setattr(commands, "connect_cluster", lambda address: None)
    monkeypatch.setattr(evaluation, "submit", lambda spec, job_id: {"id": "job-7", "new": True})
    monkeypatch.setattr(evaluation, "wait_for", lambda *a, **k: (_ for _ in ()).throw(KeyboardInterrupt))
    assert main([*SUBMIT, "--wait"]) == 130
    assert capsys.readouterr().err.strip() == (
        "colmar: stopped waiting; job job-7 keeps running in the service: follow it with `colmar service status "
        "job-7`, see its result with `colmar service show job-7`")
