"""Configs, the single-process training loop, checkpoints, resume and W&B offline files."""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from colmar.app.cli import main
from colmar.config import load_config
from colmar.errors import ColmarError, ConfigError
from colmar.plots import plot_training
from colmar.train import checkpoint as ckpt
from colmar.train.config import ExperimentConfig
from colmar.train.trainer import LocalWorkers, Trainer
from tests.wandb_records import history_rows, read_records, run_files

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
CI = CONFIGS / "ci.yaml"
DOCS_RUNS = Path(__file__).resolve().parents[1] / "docs" / "runs"


def ci_config(*overrides):
    return load_config(ExperimentConfig, CI, list(overrides))


def read_metrics(run_dir):
    return [json.loads(line) for line in (Path(run_dir) / "metrics.jsonl").read_text().splitlines()]


def test_misspelt_key_fails_before_work_naming_key_file_and_suggestion(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("ppo:\n  learning_rate: 3e-4\n")
    with pytest.raises(ConfigError, match=r"bad\.yaml: ppo\.learning_rate: unknown key"):
        load_config(ExperimentConfig, bad)
    bad.write_text("ppo:\n  clip_coeff: 0.2\n")
    with pytest.raises(ConfigError, match=r"did you mean 'ppo\.clip_coef'"):
        load_config(ExperimentConfig, bad)
    with pytest.raises(ConfigError, match=r"env\.sensor\.width: expected an integer"):
        load_config(ExperimentConfig, None, ["env.sensor.width=wide"])
    with pytest.raises(ConfigError, match=r"env\.num_agents: 9 is above the maximum 8"):
        load_config(ExperimentConfig, None, ["env.num_agents=9"])
    with pytest.raises(ConfigError, match=r"train\.device: 'tpu' is not one of"):
        load_config(ExperimentConfig, None, ["train.device=tpu"])
    with pytest.raises(ConfigError, match="not found"):
        load_config(ExperimentConfig, tmp_path / "missing.yaml")


def test_exponent_numbers_without_a_dot_are_numbers():
    # YAML 1.1 (PyYAML) reads 3e-4 as a string; as a float key it means 0.0003, on the command line or in a file
    assert load_config(ExperimentConfig, None, ["ppo.lr=3e-4"]).ppo.lr == 3e-4
    assert load_config(ExperimentConfig, None, ["ppo.lr=2.5E-2"]).ppo.lr == 0.025
    with pytest.raises(ConfigError, match=r"env\.sensor\.width: expected an integer, got '1e2'"):
        load_config(ExperimentConfig, None, ["env.sensor.width=1e2"])
    with pytest.raises(ConfigError, match=r"ppo\.lr: expected a number, got 'e-4'"):
        load_config(ExperimentConfig, None, ["ppo.lr=e-4"])


def test_cli_rejects_a_bad_config_with_one_line(tmp_path, capsys):
    assert main(["train", "--config", str(CI), "--run-dir", str(tmp_path / "run"), "ppo.lrr=1e-3"]) == 2
    error = capsys.readouterr().err.strip()
    # the bad key came from the command line, not from ci.yaml
    assert error == "colmar: error: override ppo.lrr=1e-3: ppo.lrr: unknown key; did you mean 'ppo.lr'?"
    assert not (tmp_path / "run").exists()  # failed before any work
    assert main(["config", "ppo.lrr=1"]) == 2
    assert capsys.readouterr().err.strip() == \
        "colmar: error: override ppo.lrr=1: ppo.lrr: unknown key; did you mean 'ppo.lr'?"
    assert main(["train", "--resume", str(tmp_path / "no-run")]) == 2
    assert f"--resume {tmp_path / 'no-run'}: not a run directory (no config.yaml" in capsys.readouterr().err


def test_config_errors_name_the_file_or_the_override_that_set_the_key(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("ppo:\n  lr: -1\n")
    with pytest.raises(ConfigError, match=r"^.*bad\.yaml: ppo\.lr: -1\.0 is below the minimum"):
        load_config(ExperimentConfig, bad, ["env.num_agents=2"])
    assert load_config(ExperimentConfig, bad, ["ppo.lr=0.1"]).ppo.lr == 0.1  # an override may mend the file
    with pytest.raises(ConfigError, match=r"^override env\.num_agents=9: env\.num_agents: 9 is above the maximum"):
        load_config(ExperimentConfig, CI, ["env.num_agents=9"])
    with pytest.raises(ConfigError, match=r"^override ppo=\{lrr: 1\}: ppo\.lrr: unknown key"):
        load_config(ExperimentConfig, CI, ["ppo.lr=0.1", "ppo={lrr: 1}"])  # a section replaced by a later override
    # an unknown section is blamed on the override that reached into it, not on the defaults
    with pytest.raises(ConfigError, match=r"^override pop\.lr=0\.1: pop: unknown key; did you mean 'ppo'\?"):
        load_config(ExperimentConfig, None, ["pop.lr=0.1"])
    bad.write_text("ppo:\n  lrr: 1\n")
    with pytest.raises(ConfigError, match=r"^.*bad\.yaml: ppo\.lrr: unknown key"):
        load_config(ExperimentConfig, bad, ["ppo.lr=0.1"])


def test_a_config_lays_its_keys_over_the_base_it_names(tmp_path):
    (tmp_path / "recipes").mkdir()
    (tmp_path / "recipes" / "base.yaml").write_text("ppo:\n  lr: 0.001\n  update_epochs: 3\nenv:\n  budget: 50\n")
    variant = tmp_path / "variant.yaml"
    variant.write_text("base: recipes/base.yaml\nppo:\n  lr: 0.002\n")
    config = load_config(ExperimentConfig, variant, ["env.budget=60"])
    assert (config.ppo.lr, config.ppo.update_epochs, config.env.budget) == (0.002, 3, 60)
    variant.write_text("base: missing.yaml\n")
    with pytest.raises(ConfigError, match=r"variant\.yaml: base .*missing\.yaml: config file not found$"):
        load_config(ExperimentConfig, variant)
    (tmp_path / "recipes" / "base.yaml").write_text("base: ../variant.yaml\n")
    variant.write_text("base: recipes/base.yaml\n")
    with pytest.raises(ConfigError, match=r"base\.yaml: base \.\./variant\.yaml: configs include each other$"):
        load_config(ExperimentConfig, variant)
    (tmp_path / "recipes" / "base.yaml").write_text("ppo:\n  lrr: 1\n")
    with pytest.raises(ConfigError, match=r"variant\.yaml: ppo\.lrr: unknown key"):
        load_config(ExperimentConfig, variant)


def test_default_config_holds_the_paper_settings():
    config = load_config(ExperimentConfig, CONFIGS / "default.yaml")
    assert (config.env.num_agents, config.env.budget) == (4, 300)
    ppo = config.ppo
    assert (ppo.lr, ppo.clip_coef, ppo.gamma, ppo.gae_lambda, ppo.ent_coef, ppo.vf_coef, ppo.update_epochs,
            ppo.rollout_steps) == (1e-4, 0.1, 0.99, 0.95, 0.01, 0.5, 2, 128)


@pytest.mark.parametrize("path", sorted(path.relative_to(CONFIGS).as_posix() for path in
                                        [*CONFIGS.glob("*.yaml"), *CONFIGS.glob("ablations/*.yaml")]
                                        if path.name != "tables.yaml"))
def test_every_recipe_in_configs_loads_and_starts_from_a_kept_file(path):
    """The recipes the docs cite run as written: strictly valid, and a `train.init_from` names a file the
    repository keeps (the tables' preset, configs/tables.yaml, is tested in test_tables)."""
    config = load_config(ExperimentConfig, CONFIGS / path)
    if config.train.init_from:
        assert (CONFIGS.parent / config.train.init_from).is_file(), config.train.init_from


def test_training_writes_run_directory_checkpoints_and_wandb_files(tmp_path):
    run_dir = tmp_path / "run"
    Trainer(ci_config(), run_dir).run(show_progress=False)
    rows = read_metrics(run_dir)
    assert [row["iteration"] for row in rows] == [1, 2, 3, 4]
    assert [row["env_steps"] for row in rows] == [32, 64, 96, 128]  # 16 steps x 1 slot x 2 agents
    for key in ("episode_reward_mean", "entropy", "policy_loss", "value_loss", "approx_kl", "clip_fraction",
                "frontier_ratio_mean", "map_quality_mean", "env_steps_per_s", "reward_coverage", "reward_team"):
        assert key in rows[-1]
    assert rows[-1]["episode_reward_mean"] is not None  # budget 16 = rollout 16: an episode ends every iteration
    assert [p.name for p in ckpt.list_checkpoints(run_dir)] == ["ckpt_000002.pt", "ckpt_000004.pt"]
    assert load_config(ExperimentConfig, run_dir / "config.yaml") == ci_config()
    payload = ckpt.load_checkpoint(ckpt.latest_checkpoint(run_dir))
    assert payload["iteration"] == 4 and payload["env_steps"] == 128
    # W&B's own offline run file holds the config, every iteration's metrics and the checkpoint artifact
    (wandb_file,) = run_files(run_dir)
    records = read_records(wandb_file)
    history = history_rows(records)
    assert [row["_step"] for row in history] == [1, 2, 3, 4]
    assert history[-1]["entropy"] == pytest.approx(rows[-1]["entropy"])
    artifacts = [r.artifact for r in records if r.WhichOneof("record_type") == "artifact"]
    assert artifacts and all(a.type == "model" for a in artifacts)
    run_record = next(r.run for r in records if r.WhichOneof("record_type") == "run")
    assert run_record.run_id == payload["wandb_run_id"]
    assert "env" in {item.key for item in run_record.config.update}
    assert plot_training(run_dir).is_file()


class CrashingPool(LocalWorkers):
    """Dies on its Nth collection, as a killed trainer would."""

    def __init__(self, config, crash_on: int):
        super().__init__(config)
        self.calls, self.crash_on = 0, crash_on

    def collect(self, steps):
        self.calls += 1
        if self.calls == self.crash_on:
            raise KeyboardInterrupt("simulated crash")
        return super().collect(steps)


def test_resume_continues_counters_and_metrics_without_gap_or_duplicate(tmp_path):
    run_dir = tmp_path / "run"
    config = ci_config("train.iterations=6", "train.checkpoint_every=2")
    trainer = Trainer(config, run_dir, pool=CrashingPool(config, crash_on=4))
    with pytest.raises(KeyboardInterrupt):
        trainer.run(show_progress=False)
    assert [row["iteration"] for row in read_metrics(run_dir)] == [1, 2, 3]  # iteration 3 was never checkpointed
    resumed = Trainer(config, run_dir, resume=True)
    assert (resumed.iteration, resumed.env_steps, resumed.learner.updates) == (2, 64, 2)
    resumed.run(show_progress=False)
    rows = read_metrics(run_dir)
    assert [row["iteration"] for row in rows] == [1, 2, 3, 4, 5, 6]
    assert [row["env_steps"] for row in rows] == [32 * i for i in range(1, 7)]
    # the same W&B run id continues in a second offline run folder
    ids = {path.parent.name.rsplit("-", 1)[-1] for path in run_files(run_dir)}
    assert ids == {ckpt.load_checkpoint(ckpt.latest_checkpoint(run_dir))["wandb_run_id"]}


# Everything in a metrics.jsonl line that the learning produced (timings and wall-clock fields aside).
TIMING = ("time", "seconds", "per_s", "stage_ms/", "cores_used")  # what the machine decides, not the learning


def learning_figures(rows):
    return [{key: value for key, value in row.items() if not any(part in key for part in TIMING)} for row in rows]


def assert_same_learning(resumed_rows, uninterrupted_rows):
    assert len(resumed_rows) == len(uninterrupted_rows)
    for resumed, straight in zip(learning_figures(resumed_rows), learning_figures(uninterrupted_rows)):
        assert resumed.keys() == straight.keys()
        for key, value in straight.items():
            assert resumed[key] == (pytest.approx(value, rel=1e-5, abs=1e-6) if isinstance(value, float) else value), \
                (straight["iteration"], key)


@pytest.mark.parametrize("overrides", [(), ("teacher.method=frontier", "policy.hint=greedy"),
                                       ("policy.actions=frontier-goals",)],
                         ids=["plain", "hint-and-teacher", "goals"])
def test_a_resumed_run_continues_exactly_as_an_uninterrupted_one(tmp_path, overrides):
    # Episodes span iterations (T = 12, fragments of 16 steps over 2 slots): a resume lands mid-episode.
    config = ci_config("train.iterations=4", "train.checkpoint_every=2", "train.learner_threads=1", "env.budget=12",
                       "train.slots_per_worker=2", *overrides)
    Trainer(config, tmp_path / "straight").run(show_progress=False)
    with pytest.raises(KeyboardInterrupt):
        Trainer(config, tmp_path / "resumed", pool=CrashingPool(config, crash_on=3)).run(show_progress=False)
    Trainer(config, tmp_path / "resumed", resume=True).run(show_progress=False)
    assert_same_learning(read_metrics(tmp_path / "resumed"), read_metrics(tmp_path / "straight"))


def test_resuming_a_finished_run_says_there_is_nothing_to_train(tmp_path, capsys):
    run_dir = tmp_path / "run"
    Trainer(ci_config("train.iterations=2", "train.checkpoint_every=2"), run_dir).run()
    # off a terminal the progress bar gives way to plain lines on stderr (logs, `ray job logs`)
    lines = [line for line in capsys.readouterr().err.splitlines() if line.startswith("iteration ")]
    assert [line.split(":")[0] for line in lines] == ["iteration 1/2", "iteration 2/2"] and "env-steps/s" in lines[-1]
    assert main(["train", "--resume", str(run_dir), "--workers", "0", "--quiet"]) == 0
    captured = capsys.readouterr()
    assert f"{run_dir}: already at iteration 2 of 2, nothing to train (`--iterations N` trains on to N)" in captured.err
    assert "(iteration 2, 64 agent-steps)" in captured.out
    assert [row["iteration"] for row in read_metrics(run_dir)] == [1, 2]
    # trained on with --iterations: the run's config.yaml says what it now follows
    assert main(["train", "--resume", str(run_dir), "--workers", "0", "--quiet", "--iterations", "3"]) == 0
    assert [row["iteration"] for row in read_metrics(run_dir)] == [1, 2, 3]
    assert yaml.safe_load((run_dir / "config.yaml").read_text())["train"]["iterations"] == 3


def test_bad_checkpoints_give_clear_errors(tmp_path):
    good = ckpt.save_checkpoint(tmp_path, {"iteration": 1, "weights": {"w": torch.zeros(3)}}, keep=3)
    assert ckpt.load_checkpoint(good)["iteration"] == 1
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(good.read_bytes()[:200])
    with pytest.raises(ckpt.CheckpointError, match="truncated.pt: not a readable COLMAR checkpoint"):
        ckpt.load_checkpoint(truncated)
    foreign = tmp_path / "foreign.pt"
    torch.save({"state_dict": {"w": torch.zeros(2)}}, foreign)
    with pytest.raises(ckpt.CheckpointError, match="foreign.pt: not a COLMAR checkpoint"):
        ckpt.load_checkpoint(foreign)
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"\x00not a checkpoint at all")
    with pytest.raises(ckpt.CheckpointError, match="garbage.pt"):
        ckpt.load_checkpoint(garbage)
    with pytest.raises(ckpt.CheckpointError, match="no checkpoints"):
        ckpt.latest_checkpoint(tmp_path / "empty-run")
    # a run folder where its checkpoint was meant: pointed at the checkpoint it holds
    with pytest.raises(ckpt.CheckpointError, match=f"{tmp_path}: a folder, not a checkpoint file; pass a .pt file, "
                                                   f"e.g. its latest, {good}"):
        ckpt.load_checkpoint(tmp_path)


def test_checkpoints_keep_only_the_last_k(tmp_path):
    for iteration in range(1, 6):
        ckpt.save_checkpoint(tmp_path, {"iteration": iteration}, keep=2)
    assert [p.name for p in ckpt.list_checkpoints(tmp_path)] == ["ckpt_000004.pt", "ckpt_000005.pt"]
    assert not list((tmp_path / "checkpoints").glob("*.tmp"))


def test_ctrl_c_while_a_checkpoint_is_written_is_an_interrupt_and_leaves_no_file(tmp_path, monkeypatch):
    """Seen in CI: SIGINT inside torch.save surfaced as the zip writer's RuntimeError, so the run exited 1, not 130."""
    ckpt.save_checkpoint(tmp_path, {"iteration": 1}, keep=3)

    def interrupted_save(obj, handle):
        try:
            raise KeyboardInterrupt
        finally:
            raise RuntimeError("[enforce fail at inline_container.cc:671] . unexpected pos 44864 vs 44816")

    monkeypatch.setattr(ckpt.torch, "save", interrupted_save)
    with pytest.raises(KeyboardInterrupt):
        ckpt.save_checkpoint(tmp_path, {"iteration": 2}, keep=3)
    assert [p.name for p in ckpt.list_checkpoints(tmp_path)] == ["ckpt_000001.pt"]
    assert not list((tmp_path / "checkpoints").glob("*.tmp"))

    def failing_save(obj, handle):
        raise RuntimeError("a real serialization error")

    monkeypatch.setattr(ckpt.torch, "save", failing_save)
    with pytest.raises(RuntimeError, match="a real serialization error"):
        ckpt.save_checkpoint(tmp_path, {"iteration": 3}, keep=3)


def test_refuses_to_overwrite_an_existing_run(tmp_path):
    run_dir = tmp_path / "run"
    Trainer(ci_config("train.iterations=1"), run_dir).run(show_progress=False)
    with pytest.raises(Exception, match="already holds a run"):
        Trainer(ci_config(), run_dir)


def test_init_from_starts_the_weights_from_a_checkpoint_with_a_fresh_optimizer_and_counters(tmp_path):
    source = tmp_path / "source"
    Trainer(ci_config("train.iterations=1"), source).run(show_progress=False)
    trained = ckpt.load_checkpoint(ckpt.latest_checkpoint(source))["learner"]["model"]
    tuned = Trainer(ci_config(f"train.init_from={ckpt.latest_checkpoint(source)}", "train.iterations=1"),
                    tmp_path / "tuned")
    assert all(torch.equal(value, trained[key]) for key, value in tuned.learner.model.state_dict().items())
    assert tuned.iteration == 0 and not tuned.learner.optimizer.state
    tuned.run(show_progress=False)
    assert read_metrics(tmp_path / "tuned")[-1]["iteration"] == 1
    with pytest.raises(ColmarError, match=r"train.init_from .*ckpt_000001.pt: its network differs from this "
                                          r"run's at 'hint_prior.weight'"):
        Trainer(ci_config(f"train.init_from={ckpt.latest_checkpoint(source)}", "policy.hint=frontier"),
                tmp_path / "other")
    assert not (tmp_path / "other").exists()  # refused before the run directory is made
    # A layer that starts at zero may be new (policy.view_gains' scorer): the run starts as the source policy.
    gains = Trainer(ci_config(f"train.init_from={ckpt.latest_checkpoint(source)}", "policy.view_gains=true"),
                    tmp_path / "gains")
    for key, value in gains.learner.model.state_dict().items():
        assert torch.equal(value, trained[key]) if key in trained else key.startswith("gain_score.") and \
            not value.any()


def test_training_with_action_masking(tmp_path):
    with pytest.raises(ConfigError, match="env.action_mask"):
        Trainer(ci_config("policy.action_masking=true"), tmp_path / "bad")
    Trainer(ci_config("policy.action_masking=true", "env.action_mask=true", "train.iterations=1"),
            tmp_path / "run").run(show_progress=False)
    assert read_metrics(tmp_path / "run")[-1]["iteration"] == 1


def test_every_config_key_is_documented_and_listed(capsys):
    from colmar.config import describe

    rows = describe(ExperimentConfig)
    assert len(rows) > 60 and all(help_text for _, _, help_text in rows), [k for k, _, h in rows if not h]
    assert main(["config", "--config", str(CI), "ppo.lr=0.002"]) == 0
    listed = capsys.readouterr().out
    assert "ppo.lr" in listed and "0.002" in listed and "env.sensor.width" in listed
    assert "team size N [1 to 8]" in listed and "[one of: sync, async]" in listed  # what load_config accepts


def test_the_trainer_applies_train_learner_threads(tmp_path):
    import os

    before = torch.get_num_threads()
    try:
        torch.set_num_threads(1)
        Trainer(ci_config("train.learner_threads=3"), tmp_path / "a", pool=object())  # no worker needed
        assert torch.get_num_threads() == 3
        Trainer(ci_config("train.learner_threads=0"), tmp_path / "b", pool=object())
        assert torch.get_num_threads() == len(os.sched_getaffinity(0))
    finally:
        torch.set_num_threads(before)


def test_every_metrics_line_says_where_collection_time_went(tmp_path):
    Trainer(ci_config("train.iterations=1"), tmp_path / "run").run(show_progress=False)
    row = read_metrics(tmp_path / "run")[0]
    stages = {key.removeprefix("stage_ms/"): value for key, value in row.items() if key.startswith("stage_ms/")}
    assert {"env.render", "env.tsdf", "env.occupancy", "env.coverage", "policy", "pack", "other"} <= set(stages)
    assert all(value >= 0 for value in stages.values())
    # Exclusive times: with `other` they add up to the collection time per agent-step.
    total_ms = 1000.0 * row["collect_seconds"] / row["env_steps"]
    assert sum(stages.values()) == pytest.approx(total_ms, rel=0.05)


class PoisonedWorkers(LocalWorkers):
    """Collects normally, then from the second fragment on with a NaN reward in every fragment."""

    def collect(self, steps):
        collection = super().collect(steps)
        if self.collector.policy_version > 0 or getattr(self, "collected", 0):
            collection.fragments[0].rewards[3, 1] = float("nan")
        self.collected = getattr(self, "collected", 0) + 1
        return collection


def test_non_finite_updates_are_skipped_logged_and_stop_the_run_naming_the_last_checkpoint(tmp_path):
    from colmar.errors import ColmarError

    config = ci_config("train.iterations=6", "train.max_skipped_updates=3")
    trainer = Trainer(config, tmp_path / "run", pool=PoisonedWorkers(config))
    with pytest.raises(ColmarError, match=r"iteration 4: 3 updates in a row had a non-finite .*ckpt_000002\.pt"):
        trainer.run(show_progress=False)
    rows = read_metrics(tmp_path / "run")
    assert [row["iteration"] for row in rows] == [1, 2, 3]
    assert rows[0]["skipped"] == 0.0 and "events" not in rows[0]
    assert [row["events"][0]["event"] for row in rows[1:]] == ["update_skipped"] * 2
    assert trainer.learner.updates == 1  # only the first update stands
    payload = ckpt.load_checkpoint(tmp_path / "run" / "checkpoints" / "ckpt_000002.pt")
    assert all(torch.isfinite(value).all() for value in payload["learner"]["model"].values())


def test_a_failed_checkpoint_write_is_one_line_and_leaves_the_previous_one_to_resume_from(tmp_path, monkeypatch,
                                                                                         capsys):
    import errno

    run = tmp_path / "run"
    real_save = torch.save
    calls = []

    def full_disk_on_the_second(obj, handle, *args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            handle.write(b"partial")
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_save(obj, handle, *args, **kwargs)

    monkeypatch.setattr(torch, "save", full_disk_on_the_second)
    assert main(["train", "--config", str(CI), "--workers", "0", "--run-dir", str(run), "--quiet",
                 "tracking.wandb_mode=disabled"]) == 2
    error = capsys.readouterr().err.strip()
    assert error.count("\n") == 0 and "No space left on device" in error and "ckpt_000002.pt is intact" in error
    assert [p.name for p in ckpt.list_checkpoints(run)] == ["ckpt_000002.pt"]  # no half-written file beside it
    assert not list((run / "checkpoints").glob("*.tmp"))
    ckpt.load_checkpoint(run / "checkpoints" / "ckpt_000002.pt")
    monkeypatch.setattr(torch, "save", real_save)
    assert main(["train", "--resume", str(run), "--quiet"]) == 0
    assert [row["iteration"] for row in read_metrics(run)] == [1, 2, 3, 4]


def test_a_teacher_that_is_the_hint_planner_reads_its_actions_from_the_hint():
    from colmar.train.rollouts import RolloutCollector

    collector = RolloutCollector(ci_config("policy.hint=frontier", "teacher.method=frontier", "train.slots_per_worker=2"))
    assert collector.teachers is None  # the planner is not run a second time
    fragment = collector.collect(6)
    hints = fragment.observations["hint"]
    assert hints.shape[:2] == fragment.actions.shape and (hints.sum(-1) == 1).all()
    assert (fragment.teacher_actions == hints.argmax(-1)).all()


def test_a_hint_run_logs_how_often_it_followed_the_planner(tmp_path):
    rows = Trainer(ci_config("policy.hint=frontier", "policy.hint_init=20", "train.iterations=1"),
                   tmp_path / "run").run(show_progress=False)
    assert rows[0]["hint_follow_rate"] == 1.0  # a prior of 20 on the suggestion (e^-20): nothing else is sampled
    plain = Trainer(ci_config("train.iterations=1"), tmp_path / "plain").run(show_progress=False)
    assert "hint_follow_rate" not in plain[0]


def test_the_deviation_reward_pays_what_leaving_the_hint_gained_and_only_where_an_agent_left_it():
    from colmar.train.rollouts import RolloutCollector

    plain = RolloutCollector(ci_config("policy.hint=frontier", "train.slots_per_worker=2"))
    weighted = RolloutCollector(ci_config("policy.hint=frontier", "train.slots_per_worker=2",
                                          "teacher.deviation_weight=0.5"))
    weighted.set_weights(plain.model.state_dict(), 0)
    plain, weighted = plain.collect(8), weighted.collect(8)
    assert plain.deviation_gains is None
    # the same seeds and weights: the same actions and env rewards, the deviation reward on top
    assert (weighted.actions == plain.actions).all()
    left = weighted.actions != weighted.observations["hint"].argmax(-1)
    assert left.any() and (~left).any()
    assert (weighted.deviation_gains[~left] == 0).all() and (weighted.deviation_gains[left] != 0).any()
    np.testing.assert_allclose(weighted.rewards, plain.rewards + 0.5 * weighted.deviation_gains, atol=1e-5)


def test_the_deviation_reward_needs_the_planner_hint(tmp_path):
    with pytest.raises(ConfigError, match="teacher.deviation_weight > 0 needs policy.hint"):
        Trainer(ci_config("teacher.deviation_weight=1"), tmp_path / "run")
    rows = Trainer(ci_config("policy.hint=frontier", "teacher.deviation_weight=1", "train.iterations=1"),
                   tmp_path / "hinted").run(show_progress=False)
    assert np.isfinite(rows[0]["reward_deviation"]) and "stage_ms/deviation" in rows[0]


def test_a_goal_policy_logs_its_decisions_and_its_checkpoint_drives_the_planner(tmp_path):
    """policy.actions: frontier-goals end to end: trained, logged, and run from its checkpoint; one agent with a
    prior of 20 on the planner's own goal replays the frontier baseline's episode."""
    from matplotlib import pyplot as plt

    from colmar.rollout import run_episode
    from colmar.train.rollouts import build_policy

    config = ci_config("policy.actions=frontier-goals", "policy.hint_init=20", "env.num_agents=1",
                       "train.iterations=2", "train.checkpoint_every=2")
    rows = Trainer(config, tmp_path / "goals").run(show_progress=False)
    assert all(0 < row["goal_decision_rate"] < 1 and row["goal_own_choice_rate"] == 1.0 for row in rows)
    assert build_policy(config).num_actions == 4
    plain = tmp_path / "plain"  # the same rows without the goal keys: one panel fewer
    plain.mkdir()
    (plain / "metrics.jsonl").write_text("".join(json.dumps({k: v for k, v in row.items() if not k.startswith("goal_")})
                                                 + "\n" for row in rows))
    width = {name: plt.imread(plot_training(tmp_path / name)).shape[1] for name in ("goals", "plain")}
    assert width["goals"] == pytest.approx(width["plain"] * 5 / 4, rel=0.02)
    episode_config = replace(config.env, budget=30)
    learned = run_episode(f"ckpt:{ckpt.latest_checkpoint(tmp_path / 'goals')}", config.scenes.eval, episode_config, 0)
    frontier = run_episode("frontier", config.scenes.eval, episode_config, 0)
    assert learned["coverage"] == frontier["coverage"] and learned["steps"] == frontier["steps"]


@pytest.mark.parametrize("overrides, message", [
    (("teacher.method=frontier",), "teacher.method: frontier gives primitives"),
    (("policy.hint=frontier",), "takes no policy.hint"),
    (("policy.action_masking=true", "env.action_mask=true"), "takes no policy.action_masking")])
def test_goal_actions_refuse_what_picks_primitives(tmp_path, overrides, message):
    with pytest.raises(ConfigError, match=message):
        Trainer(ci_config("policy.actions=frontier-goals", *overrides), tmp_path / "run")


def test_a_goal_policys_teacher_is_the_gt_goal_chooser_on_its_own_candidates(tmp_path):
    from colmar.train.rollouts import RolloutCollector

    collector = RolloutCollector(ci_config("policy.actions=frontier-goals", "teacher.method=oracle"))
    fragment = collector.collect(16)
    mask = fragment.observations["goal_mask"]
    teacher = fragment.teacher_actions
    assert np.take_along_axis(mask, teacher[..., None], axis=-1).all()  # always a goal on offer
    assert (teacher[mask.sum(-1) == 1] == 0).all() and (mask.sum(-1) > 1).any()
    rows = Trainer(ci_config("policy.actions=frontier-goals", "teacher.method=oracle", "train.iterations=1"),
                   tmp_path / "kickstarted").run(show_progress=False)
    assert 0 < rows[0]["teacher_prob"] <= 1 and rows[0]["distill_weight"] == 1.0


def test_colmar_plot_overlays_several_runs_one_colour_each(tmp_path, capsys):
    import matplotlib.pyplot as plt

    runs = [str(DOCS_RUNS / name) for name in ("autocast-float32-150", "autocast-bfloat16-150")]
    out = tmp_path / "pair.png"
    assert main(["plot", *runs, "--out", str(out)]) == 0
    pixels = plt.imread(out)[..., :3]
    for colour in ((0.12, 0.47, 0.71), (1.0, 0.50, 0.05)):  # matplotlib's C0 and C1: one curve per run
        assert (np.abs(pixels - colour).max(-1) < 0.05).sum() > 500, colour
    own_figure = DOCS_RUNS / "autocast-float32-150" / "figures" / "training_dynamics.png"
    before = own_figure.read_bytes()
    assert main(["plot", *runs]) == 2  # several runs: the figure is no one run's, so --out is asked for
    assert "need --out" in capsys.readouterr().err and own_figure.read_bytes() == before
