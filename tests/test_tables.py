"""`colmar tables`: every table of a preset from kept checkpoints, with bootstrap intervals and one verdict line
per claim; a finished table is reused, a changed one re-run; a bad preset is one line and nothing written."""

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from colmar.app.cli import main
from colmar.baselines.learned import parse_checkpoint_method
from colmar.errors import ColmarError
from colmar.eval.intervals import difference_verdict, interval_estimates, paired_difference, separation
from colmar.eval.preset import Claim, claim_line, load_preset
from colmar.train.checkpoint import load_checkpoint
from conftest import one_line_error, shared_scene, tiny_checkpoint

ROOT = Path(__file__).resolve().parents[1]
SMALL = ["sensor.width=32", "sensor.height=32", "observation.map_size=32", "observation.ego_extent=4.0"]


def rows(method: str, values: list[list[float]], metric: str = "coverage") -> list[dict]:
    """Rows of a [seeds, scenes] score grid."""
    return [{"method": method, "scene": f"s{scene}", "seed": seed, "agents": 2, "budget": 10, metric: value}
            for seed, per_scene in enumerate(values) for scene, value in enumerate(per_scene)]


def test_intervals_separate_only_when_the_scores_do():
    low, high = rows("low", [[40, 42, 41], [39, 43, 40]]), rows("high", [[60, 61, 62], [59, 63, 60]])
    near = rows("near", [[41, 42, 40], [40, 43, 41]])
    estimates = {e["method"]: e for e in interval_estimates(low + high + near, ["low", "high", "near"])}
    assert estimates["low"]["mean_low"] <= estimates["low"]["mean"] <= estimates["low"]["mean_high"]
    assert estimates["low"]["mean"] == pytest.approx(40.833, abs=1e-3) and estimates["low"]["episodes"] == 6
    assert separation(estimates["high"], estimates["low"]) == "better"
    assert separation(estimates["low"], estimates["high"]) == "worse"
    assert separation(estimates["near"], estimates["low"]) == "overlap"
    # lower is better for collisions: the higher rate is the worse one
    few = rows("few", [[0.0, 0.01], [0.0, 0.0]], "collision_rate")
    many = rows("many", [[0.3, 0.4], [0.35, 0.3]], "collision_rate")
    by = {e["method"]: e for e in interval_estimates(few + many, ["few", "many"], "collision_rate")}
    assert separation(by["many"], by["few"]) == "worse"
    claim = Claim(table="t", claim="few collide less", better="few", worse="many", metric="collision_rate", budget=10)
    assert claim_line(claim, few + many).endswith(
        "paired difference -0.335 [-0.370, -0.300] over 4 episodes: **holds**")  # a rate keeps its decimals
    # the same scores give the same intervals, wherever and with whatever else they are computed, and
    # numpy's global generator is left as it was
    state = np.random.get_state()[1].copy()
    again = interval_estimates(low + high, ["low", "high"])
    assert again == [estimates["low"], estimates["high"]] and (np.random.get_state()[1] == state).all()
    one = {e["method"]: e for e in interval_estimates(rows("a", [[10.0]]) + rows("b", [[90.0]]), ["a", "b"])}
    assert separation(one["b"], one["a"]) == "overlap"  # one episode each: no interval, no difference shown


def test_a_paired_difference_finds_what_overlapping_intervals_hide():
    """Scenes differ far more than the methods do (as held-out scenes do): the methods' intervals overlap, but
    `ahead` is better on every episode by 1-2 points, which the per-episode difference shows."""
    behind = rows("behind", [[20, 50, 80, 35], [22, 48, 79, 37], [21, 51, 82, 33]])
    ahead = rows("ahead", [[value + 1 + (seed + scene) % 2 for scene, value in enumerate(per_scene)]
                           for seed, per_scene in enumerate([[20, 50, 80, 35], [22, 48, 79, 37], [21, 51, 82, 33]])])
    estimates = {e["method"]: e for e in interval_estimates(ahead + behind, ["ahead", "behind"])}
    assert separation(estimates["ahead"], estimates["behind"]) == "overlap"
    difference = paired_difference(ahead, behind)
    assert difference["mean"] == pytest.approx(1.5) and 1.0 <= difference["mean_low"] < 1.5 < difference["mean_high"] <= 2.0
    assert difference_verdict(difference) == "better" and difference_verdict(paired_difference(behind, ahead)) == "worse"
    claim = Claim(table="t", claim="ahead beats behind", better="ahead", worse="behind", budget=10)
    line = claim_line(claim, ahead + behind)
    assert "paired difference +1.5 [" in line and line.endswith("over 12 episodes: **holds**")
    # a difference that changes sign from episode to episode holds 0
    mixed = rows("mixed", [[value + (1 if (seed + scene) % 2 else -1) for scene, value in enumerate(per_scene)]
                           for seed, per_scene in enumerate([[20, 50, 80, 35], [22, 48, 79, 37], [21, 51, 82, 33]])])
    assert difference_verdict(paired_difference(mixed, behind)) == "overlap"
    assert claim_line(Claim(table="t", claim="c", better="mixed", worse="behind", budget=10), mixed + behind).endswith(
        "**inconclusive** (its 95 % interval holds 0)")
    with pytest.raises(ColmarError, match="same scene x seed episodes"):
        paired_difference(ahead, behind[:-1])


def test_a_claim_pools_its_training_seeds():
    """Each training seed's pair is differenced on its own episodes and the differences pooled: +1 for seed 0
    and +3 for seed 1 give +2 over twice the episodes (pairing a1 with b0 instead would give +13)."""
    base = [[20, 50, 80, 35], [22, 48, 79, 37], [21, 51, 82, 33]]

    def shifted(method: str, by: float) -> list[dict]:
        return rows(method, [[value + by for value in per_scene] for per_scene in base])

    scores = shifted("a0", 1) + shifted("b0", 0) + shifted("a1", 13) + shifted("b1", 10)
    claim = Claim(table="t", claim="a beats b", better="a0", worse="b0", budget=10,
                  better_seeds=["a1"], worse_seeds=["b1"])
    line = claim_line(claim, scores)
    assert "each pooled over 2 training seeds (with a1 and b1)" in line
    assert "paired difference +2.0 [" in line and line.endswith("over 24 episodes: **holds**")
    assert "a0 " + "{:.1f}".format(np.mean([v + 1 for p in base for v in p] + [v + 13 for p in base for v in p])) in line


def test_the_paper_preset_names_files_that_are_kept(monkeypatch):
    shared_scene("living-room.ply")  # the transfer table's rooms: skipped where ../shared is absent
    monkeypatch.chdir(ROOT)  # its paths are relative to the repository root, where `make tables` runs
    preset = load_preset(ROOT / "configs" / "tables.yaml")
    assert [t.name for t in preset.tables] == ["main", "transfer", "cooperation", "ablations", "cooperation-n4",
                                               "cooperation-seed1", "cooperation-400", "scaling-agents",
                                               "scaling-budget"]
    for table in preset.tables:
        for method in table.methods:
            if method.startswith("ckpt:"):
                assert (ROOT / parse_checkpoint_method(method)[0]).is_file(), method
    assert {c.table for c in preset.claims} == {t.name for t in preset.tables}  # every table tests a claim


def test_tables_run_with_the_action_mask_only_with_checkpoints_that_mask_their_logits(monkeypatch):
    """`overrides: [action_mask=true]` gives the env's mask, but a checkpoint acts on it only when it was exported
    with `colmar export-policy --mask-actions` (policy.action_masking in its config); one exported without it
    collides and scores lower in a table that reads as masked."""
    monkeypatch.chdir(ROOT)
    preset = load_preset(ROOT / "configs" / "tables.yaml")
    masked_tables = [table for table in preset.tables if "action_mask=true" in table.overrides]
    checkpoints = [method for table in masked_tables for method in table.methods if method.startswith("ckpt:")]
    trained = {method: json.loads(load_checkpoint(parse_checkpoint_method(method)[0])["config"])
               for method in checkpoints}
    assert [method for method in checkpoints if not trained[method]["policy"]["action_masking"]] == []


def write_preset(path: Path, ours: Path, single: Path, seeds: int = 2) -> Path:
    preset = {"tables": [{"name": "small", "title": "A small table", "note": "two tiny checkpoints",
                          "methods": ["random", f"ckpt:{ours}@ours", f"ckpt:{single}@single"],
                          "scenes": "procedural:3:rooms=1", "agents": [2], "budgets": [3], "seeds": seeds,
                          "overrides": SMALL}],
              "claims": [{"table": "small", "claim": "ours beats random", "paper": "80 vs 50 %",
                          "better": f"ckpt:{ours}@ours", "worse": "random", "budget": 3}]}
    path.write_text(yaml.safe_dump(preset))
    return path


def test_tables_end_to_end_from_two_tiny_checkpoints(tmp_path, capsys):
    ours, single = tiny_checkpoint(tmp_path / "full"), tiny_checkpoint(tmp_path / "noncoop", "env.num_agents=1")
    preset, out = write_preset(tmp_path / "preset.yaml", ours, single), tmp_path / "tables"
    assert main(["tables", "--preset", str(preset), "--out", str(out), "--quiet"]) == 0
    tables = (out / "tables.md").read_text()
    claims = tables[tables.index("## The paper's claims"):tables.index("## A small table")]
    assert "- **ours beats random** (paper: 80 vs 50 %): here (small, N = 2, T = 3, coverage) ours " in claims
    assert any(f"**{verdict}**" in claims for verdict in ("holds", "does not hold", "inconclusive"))
    small = tables[tables.index("## A small table"):]
    assert "two tiny checkpoints" in small and f"`colmar evaluate --methods random,ckpt:{ours}@ours" in small
    assert "### N = 2, T = 3" in small and "| random | " in small  # the table folder's headings, one level down
    assert "| method | mean [95 % CI] | IQM [95 % CI] | episodes |" in small
    cooperation = small[small.index("### Cooperative vs non-cooperative"):]
    assert cooperation.index("| cooperative | ours |") < cooperation.index("| non-cooperative | single |")
    assert "- non-cooperative (single) vs cooperative (ours), coverage %: " in cooperation
    assert "![small_N2_T3](figures/small_N2_T3.png)" in small and (out / "figures" / "small_N2_T3.png").is_file()
    results = (out / "small" / "results.jsonl").read_text()
    assert len(results.splitlines()) == 3 * 2

    capsys.readouterr()
    assert main(["tables", "--preset", str(preset), "--out", str(out), "--quiet"]) == 0
    assert "table 1/1 small: evaluated before from the same spec and policy files; reusing" in capsys.readouterr().err
    assert (out / "tables.md").read_text() == tables

    write_preset(preset, ours, single, seeds=1)  # a changed table is evaluated again, from its episodes
    assert main(["tables", "--preset", str(preset), "--out", str(out), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "table 1/1 small: 3 episodes into" in err and "3 of 3 episodes finished before, running the other 0" in err
    assert (out / "small" / "results.jsonl").read_text().splitlines() == results.splitlines()[::2]  # seed 0's
    assert json.loads((out / "small" / "table.json").read_text())["spec"]["seeds"] == 1

    retrained = tiny_checkpoint(tmp_path / "retrained", "train.seed=7")  # a row replaced: only its episodes run
    ours.write_bytes(retrained.read_bytes())
    assert main(["tables", "--preset", str(preset), "--out", str(out), "--quiet"]) == 0
    assert "2 of 3 episodes finished before, running the other 1" in capsys.readouterr().err


@pytest.mark.parametrize("change, message", [
    ({"tables": [{"name": "a", "methods": ["random"], "sedes": 2}]}, "tables[0].sedes: unknown key; did you mean"),
    ({"tables": [{"name": "a", "methods": ["randm"]}]}, "tables[0] (a): "),
    ({"tables": [{"name": "a b", "methods": ["random"]}]}, "tables[0].name: 'a b' must be letters"),
    ({"tables": [{"name": "a", "methods": ["random"]}], "claims": [{"table": "b", "better": "random",
                                                                    "worse": "random"}]},
     "claims[0].table: 'b' is not a table of this preset (a)"),
    ({"tables": [{"name": "a", "methods": ["random"]}], "claims": [{"table": "a", "better": "greedy",
                                                                    "worse": "random"}]},
     "claims[0].better: 'greedy' is not a method of table 'a'"),
    ({"tables": [{"name": "a", "methods": ["random", "greedy", "frontier"]}],
      "claims": [{"table": "a", "better": "random", "worse": "greedy", "better_seeds": ["frontier"]}]},
     "claims[0]: better_seeds lists 1 methods and worse_seeds 0; they pair up by position"),
    ({"tables": [{"name": "a", "methods": ["random", "greedy"]}],
      "claims": [{"table": "a", "better": "random", "worse": "greedy", "better_seeds": ["oracle"],
                  "worse_seeds": ["greedy"]}]},
     "claims[0].better_seeds: 'oracle' is not a method of table 'a'"),
    ({"tables": [{"name": "a", "methods": ["random"], "overrides": ["sensor.widht=32"]}]},
     "tables[0] (a): override sensor.widht=32: sensor.widht: unknown key; did you mean 'sensor.width'?"),
    ({"tables": [{"name": "a", "methods": ["random", "ckpt:missing.pt@x"]}]}, "tables[0] (a): "),
    ({"tables": [{"name": "a", "methods": ["random"]}], "claims": [{"table": "a", "better": "random",
                                                                    "worse": "random"}]},
     "claims[0]: better and worse are the same method 'random'"),
])
def test_a_bad_preset_is_one_line_naming_the_file_and_key(tmp_path, capsys, change, message):
    preset = tmp_path / "preset.yaml"
    preset.write_text(yaml.safe_dump(change))
    out = tmp_path / "tables"
    assert main(["tables", "--preset", str(preset), "--out", str(out)]) == 2
    error = one_line_error(capsys)
    assert str(preset) in error and message in error, error
    assert not out.exists()


def test_only_evaluates_the_named_tables_and_writes_tables_md_once_all_are_finished(tmp_path, capsys):
    table = {"methods": ["random"], "scenes": "procedural:3:rooms=1", "agents": [2], "budgets": [3], "seeds": 1,
             "overrides": SMALL}
    preset = tmp_path / "preset.yaml"
    preset.write_text(yaml.safe_dump({"tables": [{"name": "first", **table}, {"name": "second", **table}]}))
    out = tmp_path / "tables"
    assert main(["tables", "--preset", str(preset), "--out", str(out), "--quiet", "--only", "second"]) == 0
    captured = capsys.readouterr()
    assert "## second" in captured.out and "## first" not in captured.out
    assert "not written, 1 of 2 tables not evaluated yet (first)" in captured.err
    assert (out / "second" / "results.jsonl").is_file() and not (out / "first").exists()
    assert not (out / "tables.md").exists()

    assert main(["tables", "--preset", str(preset), "--out", str(out), "--quiet"]) == 0
    assert "table 2/2 second: evaluated before from the same spec and policy files" in capsys.readouterr().err
    tables = (out / "tables.md").read_text()
    assert tables.index("## first") < tables.index("## second")

    assert main(["tables", "--preset", str(preset), "--out", str(out), "--only", "thrid"]) == 2
    error = one_line_error(capsys)
    assert f"--only thrid: not a table of {preset} (first, second)" in error
