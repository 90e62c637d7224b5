"""`colmar evaluate`: the fixed protocol, byte-identical reruns, summary/table/figure files, Ray == in-process,
scaling/budget tables, checkpoints classified into cooperative/non-cooperative and ablation tables."""

import csv
import json
import shutil
from pathlib import Path

import pytest

from colmar import jsonout
from colmar.app.cli import main
from colmar.config import load_config
from colmar.env.config import EnvConfig, RewardConfig
from colmar.errors import ColmarError
from colmar.eval import parse_seeds, plan_episodes
from colmar.eval.statistics import summary_columns
from colmar.scenes.spec import parse_scene_specs
from colmar.train.config import ExperimentConfig
from conftest import tiny_checkpoint

CONFIGS = Path(__file__).resolve().parents[1] / "configs"

SMALL_OVERRIDES = ["sensor.width=32", "sensor.height=32", "observation.map_size=32"]
ARGS = ["evaluate", "--methods", "random,oracle", "--scenes", "procedural:3:rooms=1", "--agents", "2",
        "--budget", "6", "--seeds", "2", "--quiet"]


@pytest.fixture(scope="module")
def first_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("eval-a")
    assert main([*ARGS, "--out", str(out), *SMALL_OVERRIDES]) == 0
    return out


def test_an_earlier_evaluation_is_replaced_only_with_overwrite(first_run, tmp_path, capsys):
    import shutil

    out = tmp_path / "eval"
    shutil.copytree(first_run, out)
    before = (out / "results.jsonl").read_text()
    other = ["evaluate", "--methods", "random", "--scenes", "procedural:3:rooms=1", "--agents", "1", "--budget", "4",
             "--seeds", "1", "--out", str(out), *SMALL_OVERRIDES]
    assert main(other) == 2
    assert f"--out {out}: already holds a result (results.jsonl); pass --overwrite" in capsys.readouterr().err
    assert (out / "results.jsonl").read_text() == before
    assert main([*other, "--overwrite"]) == 0
    assert len((out / "results.jsonl").read_text().splitlines()) == 1
    # off a terminal, plain progress lines on stderr stand in for the bar; stdout has only the results
    captured = capsys.readouterr()
    assert "episode 1/1 done: random on procedural" in captured.err and "episode 1/1" not in captured.out
    # the earlier run's figures (N = 2, oracle) are gone: the folder shows one evaluation
    assert sorted(path.name for path in (out / "figures").iterdir()) == ["coverage_N1_T4.png", "coverage_random.png"]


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
    # one N, one T, no checkpoints: the main table only
    for title in ("Scaling with N", "Budget sweep", "Cooperative vs non-cooperative", "Reward ablations",
                  "Input ablations"):
        assert title not in tables
    info = json.loads((first_run / "protocol.json").read_text())["methods_info"]
    assert (info["random"]["kind"], info["oracle"]["kind"]) == ("baseline", "reference")


def test_same_command_and_seeds_give_identical_results(first_run, tmp_path):
    assert main([*ARGS, "--out", str(tmp_path), *SMALL_OVERRIDES]) == 0
    for name in ("results.jsonl", "curves.jsonl", "summary.csv", "tables.md"):
        assert (tmp_path / name).read_bytes() == (first_run / name).read_bytes(), name


def test_an_interrupted_evaluation_resumes_its_finished_episodes(first_run, tmp_path, monkeypatch, capsys):
    from colmar.eval import protocol

    real_run_one, calls = protocol.run_one, []

    def interrupted_after_three(episode, base, progress=None):
        if len(calls) == 3:
            raise KeyboardInterrupt  # Ctrl-C during the 4th of 4 episodes
        calls.append(episode)
        return real_run_one(episode, base, progress)

    monkeypatch.setattr(protocol, "run_one", interrupted_after_three)
    assert main([*ARGS, "--out", str(tmp_path), *SMALL_OVERRIDES]) == 130
    store = tmp_path / protocol.STORE_NAME
    assert len(store.read_text().splitlines()) == 1 + 3 and not (tmp_path / "results.jsonl").exists()
    # Another protocol in the same folder (other seeds and budget: other episodes) reuses none of them;
    # that run is interrupted too, and its 3 episodes join the store.
    calls.clear()
    assert main([*ARGS[:-3], "--seeds", "0,1", "--budget", "5", "--quiet", "--out", str(tmp_path),
                 *SMALL_OVERRIDES]) == 130
    assert len(calls) == 3
    # Another env config reuses nothing: it replaces the store (interrupted at once).
    calls.clear()
    monkeypatch.setattr(protocol, "run_one", lambda *a, **k: (_ for _ in ()).throw(KeyboardInterrupt))
    other = tmp_path / "other"
    shutil.copytree(tmp_path, other, ignore=shutil.ignore_patterns("other"))
    assert main([*ARGS, "--out", str(other), *SMALL_OVERRIDES, "sensor.max_range=4.0"]) == 130
    assert len((other / protocol.STORE_NAME).read_text().splitlines()) == 1
    # The original command again runs only its 4th episode, and keeps the store.
    monkeypatch.setattr(protocol, "run_one", lambda episode, base, progress=None:
                        calls.append(episode) or real_run_one(episode, base, progress))
    assert main([*ARGS, "--out", str(tmp_path), *SMALL_OVERRIDES]) == 0
    assert len(calls) == 1 and len(store.read_text().splitlines()) == 1 + 3 + 3 + 1
    assert "3 of 4 episodes finished before, running the other 1" in capsys.readouterr().err
    for name in ("results.jsonl", "curves.jsonl", "summary.csv", "tables.md"):
        assert (tmp_path / name).read_bytes() == (first_run / name).read_bytes(), name
    # --overwrite starts over: every episode runs again.
    calls.clear()
    assert main([*ARGS, "--out", str(tmp_path), *SMALL_OVERRIDES, "--overwrite"]) == 0
    assert len(calls) == 4 and len(store.read_text().splitlines()) == 1 + 4


def test_a_resumed_evaluation_runs_only_the_missing_episodes(first_run, tmp_path, monkeypatch):
    from colmar.eval import protocol

    real_run_one, calls = protocol.run_one, []

    def counted(episode, base, progress=None):
        if len(calls) == 2:
            raise KeyboardInterrupt
        calls.append(episode)
        return real_run_one(episode, base, progress)

    monkeypatch.setattr(protocol, "run_one", counted)
    assert main([*ARGS, "--out", str(tmp_path), *SMALL_OVERRIDES]) == 130
    with open(tmp_path / protocol.STORE_NAME, "a") as handle:
        handle.write('{"key": "cut off')  # the line being written when the process died
    calls.clear()
    monkeypatch.setattr(protocol, "run_one", lambda episode, base, progress=None:
                        calls.append(episode) or real_run_one(episode, base, progress))
    assert main([*ARGS, "--out", str(tmp_path), *SMALL_OVERRIDES]) == 0
    assert len(calls) == 2  # the two that had not finished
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


@pytest.mark.parametrize("flags, message", [
    (["--seeds", "0,-1"], "--seeds: seeds must be >= 0, got -1"),
    (["--seeds", "-1"], "--seeds: need at least one seed, got -1"),
    (["--methods", "random,random"], "--methods: 'random' is listed twice; each value may appear once"),
    (["--seeds", "0,0"], "--seeds: 0 is listed twice; each value may appear once"),
    (["--agents", "1,1"], "--agents: 1 is listed twice; each value may appear once"),
    (["--budget", "2,2"], "--budget: 2 is listed twice; each value may appear once"),
    (["--scenes", "procedural:1,procedural-train:2"], "--scenes: 'procedural:1' is listed twice; each value may "
                                                      "appear once"),
])
def test_negative_seeds_and_repeated_values_fail_before_any_episode(flags, message, tmp_path, capsys):
    # a repeat would run the same episodes twice and report them as independent (a smaller standard error)
    defaults = {"--methods": "random", "--scenes": "procedural:1", "--budget": "2", "--seeds": "1"}
    defaults.update(zip(flags[::2], flags[1::2]))
    args = ["evaluate", *(part for flag, value in defaults.items() for part in (flag, value))]
    out = tmp_path / "out"
    assert main([*args, "--out", str(out), "--quiet"]) == 2
    assert capsys.readouterr().err.strip() == f"colmar: error: {message}"
    assert not out.exists()  # failed before any episode


def section(tables: str, title: str) -> str:
    """The text of `## title` up to the next `## ` heading."""
    return tables.split(f"## {title}\n", 1)[1].split("\n## ", 1)[0]


def test_scaling_and_budget_tables_for_several_team_sizes_and_budgets(tmp_path):
    assert main(["evaluate", "--methods", "random,greedy", "--scenes", "procedural:3:rooms=1", "--agents", "1,2",
                 "--budget", "3,6", "--seeds", "1", "--out", str(tmp_path), "--quiet", "--no-figures",
                 *SMALL_OVERRIDES]) == 0
    tables = (tmp_path / "tables.md").read_text()
    scaling, budgets = section(tables, "Scaling with N"), section(tables, "Budget sweep")
    for budget in (3, 6):
        assert f"### T = {budget}\n\n| method | N = 1 | N = 2 |\n|---|---|---|\n| random | " in scaling
    for agents in (1, 2):
        assert f"### N = {agents}\n\n| method | T = 3 | T = 6 |\n|---|---|---|\n| random | " in budgets
    assert scaling.count("| greedy | ") == 2 and budgets.count("| greedy | ") == 2


def test_two_methods_with_one_output_name_are_rejected(tmp_path):
    from colmar.eval.plan import parse_methods

    checkpoint = tiny_checkpoint(tmp_path / "run")
    with pytest.raises(ColmarError, match=r"--methods \(as output names.*'random' is listed twice"):
        parse_methods(f"random,ckpt:{checkpoint}@random")
    with pytest.raises(ColmarError, match="'ours' is listed twice"):
        same_file = tmp_path / "run" / ".." / "run" / "checkpoints" / checkpoint.name
        parse_methods(f"ckpt:{checkpoint}@ours,ckpt:{same_file}@ours")


def test_a_checkpoint_whose_inputs_differ_stops_the_evaluation_before_any_episode(tmp_path, capsys):
    checkpoint = tiny_checkpoint(tmp_path / "run")  # ci.yaml: 32x32 depth and map
    out = tmp_path / "eval"
    assert main(["evaluate", "--methods", f"random,ckpt:{checkpoint}@ours", "--scenes", "procedural:3:rooms=1",
                 "--budget", "2", "--seeds", "1", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"checkpoint {checkpoint} was trained with other inputs than this evaluation gives; add " in err
    assert "observation.map_size=32" in err and not out.exists()


def test_checkpoints_are_classified_into_cooperation_and_reward_ablation_tables(tmp_path):
    checkpoints = {"ours": tiny_checkpoint(tmp_path / "full"),
                   "single": tiny_checkpoint(tmp_path / "noncoop", "env.num_agents=1"),
                   "noteam": tiny_checkpoint(tmp_path / "no-team-bonus", "env.reward.team_bonus=false")}
    methods = ",".join(f"ckpt:{path}@{label}" for label, path in checkpoints.items())
    out = tmp_path / "eval"
    assert main(["evaluate", "--methods", f"random,{methods}", "--scenes", "procedural:3:rooms=1", "--agents", "2",
                 "--budget", "3", "--seeds", "1", "--out", str(out), "--quiet", "--no-figures", *SMALL_OVERRIDES,
                 "observation.ego_extent=4.0"]) == 0
    info = json.loads((out / "protocol.json").read_text())["methods_info"]
    assert info[f"ckpt:{checkpoints['single']}@single"] == {
        "label": "single", "kind": "learned", "trained_agents": 1, "cooperation": "non-cooperative",
        "reward_ablation": "full", "input_ablation": "full"}
    assert info[f"ckpt:{checkpoints['noteam']}@noteam"]["reward_ablation"] == "− team bonus"
    tables = (out / "tables.md").read_text()
    cooperation, rewards = section(tables, "Cooperative vs non-cooperative"), section(tables, "Reward ablations")
    assert "| training | method | coverage % ↑ |" in cooperation
    assert cooperation.index("| cooperative | ours |") < cooperation.index("| non-cooperative | single |")
    assert "| noteam |" not in cooperation and "| random |" not in cooperation  # other reward / not trained
    assert rewards.index("| full | ours |") < rewards.index("| − team bonus | noteam |") and "| single |" not in rewards
    assert "Input ablations" not in tables and "Scaling with N" not in tables


def test_every_ablation_config_loads_and_changes_its_factors_only():
    base = CONFIGS / "ablations" / "base.yaml"
    full = load_config(ExperimentConfig, base)
    assert full == load_config(ExperimentConfig, CONFIGS / "colmar.yaml",
                               ["policy.hint=none", "train.iterations=60", "train.checkpoint_every=10"])
    own_reward = ["env.reward.team_bonus=false", "env.reward.unique_coverage=false"]
    # The session-21 diagnostics continue noncoop-400's weights for 200 updates.
    continued = ["train.iterations=200", "train.checkpoint_every=20", "train.keep_checkpoints=10",
                 "train.init_from=docs/runs/ablations/noncoop-400/policy.pt"]
    changed = {"noncoop": ["env.num_agents=1"], "no-unique-coverage": ["env.reward.unique_coverage=false"],
               "no-team-bonus": ["env.reward.team_bonus=false"], "no-penalties": ["env.reward.penalties=false"],
               "local-only": ["policy.inputs=local"], "global-only": ["policy.inputs=global"],
               "own-reward": own_reward, "own-reward-no-teammates": own_reward + ["policy.inputs=no-teammates"],
               "own-reward-masked": own_reward + ["env.action_mask=true", "policy.action_masking=true"],
               "noncoop-then-team": continued, "noncoop-longer": ["env.num_agents=1"] + continued,
               "noncoop-then-team-own-reward": own_reward + continued,
               "noncoop-then-team-no-contact-penalties": continued + ["env.reward.p_col=0", "env.reward.p_crowd=0"],
               "noncoop-then-team-marginal-credit": continued + ["env.reward.credit=marginal"],
               "marginal-credit": ["env.reward.credit=marginal"]}
    files = sorted(path for path in (CONFIGS / "ablations").glob("*.yaml") if path != base)
    assert {path.stem for path in files} == set(changed)
    for path in files:
        assert load_config(ExperimentConfig, path) == load_config(ExperimentConfig, base, changed[path.stem]) \
            != full, path.name


def test_json_output_writes_nan_and_inf_as_null():
    text = jsonout.dumps({"psnr": float("inf"), "lpips": float("nan"), "per_view": [float("-inf"), 21.5],
                          "pair": (2, float("nan")), "name": "x"})
    assert json.loads(text) == {"psnr": None, "lpips": None, "per_view": [None, 21.5], "pair": [2, None], "name": "x"}
    with pytest.raises(TypeError, match="not JSON serializable"):
        jsonout.dumps({"array": object()})


def test_the_photometric_figure_draws_fits_with_no_error_or_nothing_observed(tmp_path):
    from PIL import Image

    from colmar.eval.figures import ERROR_CLASSES, plot_photometric

    def fit(psnr, psnr_observed, per_view, shares):
        return {"psnr": psnr, "psnr_observed": psnr_observed, "psnr_per_test_view": per_view,
                "error_shares": {"squared_error": dict(zip(ERROR_CLASSES, shares))}}

    fits = {"typical": fit(20.0, 24.0, [18.0, 22.0], [0.5, 0.3, 0.2]),
            "perfect": fit(float("inf"), float("inf"), [float("inf")] * 2, [float("nan")] * 3),
            "saw nothing": fit(9.0, float("nan"), [9.0, 9.0], [0.0, 1.0, 0.0])}
    path = plot_photometric(fits, tmp_path / "photometric.png", "edge cases")
    assert Image.open(path).size[0] >= 800
    # as read back from metrics.json, where nan and inf are null; with the TSDF mesh's PSNR beside
    read_back = {label: {**fit, "tsdf_mesh_psnr": 15.0} for label, fit in json.loads(jsonout.dumps(fits)).items()}
    assert read_back["perfect"]["psnr"] is None and read_back["saw nothing"]["psnr_observed"] is None
    path = plot_photometric(read_back, tmp_path / "photometric_read_back.png", "edge cases, from JSON")
    assert Image.open(path).size[0] >= 800


def test_a_store_written_before_an_option_existed_is_reused_and_one_with_an_unknown_option_is_not(tmp_path):
    from colmar.eval.outputs import EpisodeStore

    config = EnvConfig(num_agents=2, budget=5)
    path = tmp_path / "episodes.jsonl"
    store = EpisodeStore(path, config)
    store.load()
    store.record("an episode", ({"coverage": 1.0}, [1.0]))
    header, entry = path.read_text().splitlines()
    older = json.loads(header)
    del older["env_config"]["reward"]["gain_stride"]  # as a store written before the option was added
    path.write_text(json.dumps(older) + "\n" + entry + "\n")
    assert EpisodeStore(path, config).load() == {"an episode": ({"coverage": 1.0}, [1.0])}
    assert json.loads(path.read_text().splitlines()[0]) == json.loads(header)  # its header brought up to date
    assert EpisodeStore(path, EnvConfig(num_agents=2, budget=5, reward=RewardConfig(gain_stride=2))).load() == {}
    newer = json.loads(header)
    newer["env_config"]["reward"]["an_option_since_removed"] = 1
    path.write_text(json.dumps(newer) + "\n" + entry + "\n")
    assert EpisodeStore(path, config).load() == {}
