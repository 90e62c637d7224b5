"""`colmar evaluate`: the fixed protocol, byte-identical reruns, summary/table/figure files, Ray == in-process."""

import csv
import json

import pytest

from colmar.cli import main
from colmar.eval import parse_seeds, plan_episodes
from colmar.eval.protocol import summary_columns
from colmar.scenes.spec import parse_scene_specs

SMALL_OVERRIDES = ["sensor.width=32", "sensor.height=32", "observation.map_size=32"]
ARGS = ["evaluate", "--methods", "random,oracle", "--scenes", "procedural:3:rooms=1", "--agents", "2",
        "--budget", "6", "--seeds", "2", "--quiet"]


@pytest.fixture(scope="module")
def first_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("eval-a")
    assert main([*ARGS, "--out", str(out), *SMALL_OVERRIDES]) == 0
    return out


def test_seeds_and_episode_plan():
    assert parse_seeds("3") == [0, 1, 2] and parse_seeds("4,9") == [4, 9]
    episodes = plan_episodes(["random", "greedy"], parse_scene_specs("procedural:1,procedural:2"), [1, 2], [10], [0, 1])
    assert len(episodes) == 2 * 2 * 2 * 2
    assert [e.method for e in episodes[:8]] == ["random"] * 8 and episodes[0].seed == 0 and episodes[1].seed == 1


def test_files_rows_and_columns(first_run):
    assert {p.name for p in first_run.iterdir()} >= {"results.jsonl", "curves.jsonl", "summary.csv", "tables.md",
                                                      "protocol.json", "figures"}
    rows = [json.loads(line) for line in (first_run / "results.jsonl").read_text().splitlines()]
    assert len(rows) == 2 * 2  # methods x seeds
    assert list(rows[0]) == ["method", "scene", "agents", "budget", "seed", "coverage", "coverage_all", "accuracy",
                             "chamfer_cm", "collision_rate", "coverage_auc", "steps"]
    curves = [json.loads(line) for line in (first_run / "curves.jsonl").read_text().splitlines()]
    assert all(len(c["coverage_curve"]) == c["budget"] for c in curves)
    with open(first_run / "summary.csv") as handle:
        reader = csv.DictReader(handle)
        summary = list(reader)
    assert reader.fieldnames == summary_columns()
    assert {"coverage_mean", "coverage_se", "chamfer_cm_mean", "collision_rate_se"} <= set(reader.fieldnames)
    assert [(r["method"], r["agents"], r["episodes"]) for r in summary] == \
        [("random", "2", "2"), ("oracle", "2", "2")]
    tables = (first_run / "tables.md").read_text()
    for header in ("coverage % ↑", "coverage (all) % ↑", "accuracy % ↑", "Chamfer (cm) ↓", "collision rate ↓"):
        assert header in tables
    assert "## N = 2, T = 6" in tables
    assert "| oracle (reference, GT access) |" in tables and " ± " in tables
    figures = {p.name for p in (first_run / "figures").iterdir()}
    assert {"coverage_random.png", "coverage_oracle.png", "coverage_N2_T6.png"} <= figures


def test_same_command_and_seeds_give_identical_results(first_run, tmp_path):
    assert main([*ARGS, "--out", str(tmp_path), *SMALL_OVERRIDES]) == 0
    for name in ("results.jsonl", "curves.jsonl", "summary.csv", "tables.md"):
        assert (tmp_path / name).read_bytes() == (first_run / name).read_bytes(), name


def test_ray_workers_give_the_same_results(first_run, tmp_path):
    assert main([*ARGS, "--out", str(tmp_path), "--workers", "2", "--no-figures", *SMALL_OVERRIDES]) == 0
    assert (tmp_path / "results.jsonl").read_bytes() == (first_run / "results.jsonl").read_bytes()
    assert (tmp_path / "curves.jsonl").read_bytes() == (first_run / "curves.jsonl").read_bytes()


def test_unknown_and_checkpoint_methods_fail_clearly(tmp_path, capsys):
    assert main(["evaluate", "--methods", "random,ckpt:runs/x/last.pt@ours", "--out", str(tmp_path), "--quiet"]) == 2
    assert "runs/x/last.pt: checkpoint not found" in capsys.readouterr().err  # checked before any episode runs
    assert not (tmp_path / "results.jsonl").exists()
