"""The throughput benchmarks at CI size: they run end to end on a real local Ray and print their JSON line."""

import json
from pathlib import Path

import psutil
import pytest

from colmar.app.cli import main
from tests.conftest import one_line_error

CI = Path(__file__).resolve().parents[1] / "configs" / "ci.yaml"
SMALL = ["env.sensor.width=32", "env.sensor.height=32", "env.observation.map_size=32", "env.budget=16",
         "scenes.train=procedural:3:rooms=1"]


def last_json(text: str) -> dict:
    return json.loads(text.strip().splitlines()[-1])


def test_bench_rollout_reports_the_env_only_rate_and_where_a_worker_spends_its_time(tmp_path, capsys, another_ray):
    figure = tmp_path / "stages.png"
    before = tmp_path / "before.json"
    before.write_text(json.dumps({"label": "earlier", "stages_ms": {"env.tsdf": 5.0, "policy": 2.0}}))
    assert main(["bench", "rollout", "--workers", "1", "2", "--iterations", "3", "--steps", "8", "--slots", "1",
                 "--json", "--figure", str(figure), "--before", str(before), *SMALL]) == 0
    payload = last_json(capsys.readouterr().out)
    for key in ("env_steps_per_s", "speedup", "learner_update_s", "object_store_mb_5", "env_only_steps_per_s",
                "worker_over_env", "stages_ms", "reset_ms_median", "scene_first_use_ms_median"):
        assert key in payload
    assert payload["env_only_steps_per_s"] > 0 and payload["worker_over_env"] > 0
    assert payload["same_work"] is True  # 1 and 2 workers timed on the same fragments (fixed weights)
    # a worker's CPU seconds per wall second: work was done, and no more than the machine's cores plus Ray's own
    assert all(0.05 < cores <= payload["cores_visible"] + 0.5 for cores in payload["worker_cores_used"].values())
    stages = payload["stages_ms"]
    assert {"env.render", "env.tsdf", "env.occupancy", "policy", "transfer_and_wait"} <= set(stages)
    assert figure.stat().st_size > 10_000


def test_bench_env_measures_the_env_under_overrides(capsys):
    small = ["sensor.width=32", "sensor.height=32", "observation.map_size=32"]
    args = ["bench", "env", "--scene", "procedural:3:rooms=1", "--steps", "6", "--json", *small]
    assert main([*args, "reward.gain_stride=2"]) == 0
    payload = last_json(capsys.readouterr().out)
    assert payload["overrides"] == [*small, "reward.gain_stride=2"] and payload["resolution"] == 32
    assert payload["agent_steps_per_s"] > 0 and payload["steps"] == 6
    assert main([*args, "reward.gain_stride=3"]) == 2
    assert "reward.gain_stride: 3 is not one of" in capsys.readouterr().err


def test_bench_sensing_times_the_compiled_kernels_beside_open3ds(capsys):
    assert main(["bench", "sensing", "--scene", "procedural:3:rooms=1", "--resolution", "32", "--frames", "8",
                 "--threads", "1", "--json"]) == 0
    payload = last_json(capsys.readouterr().out)
    for key in ("render_ms", "integrate_ms", "integrate_open3d_ms", "raycast_ms", "depth_cast_ms", "depth_cast_open3d_ms",
                "occupancy_ms"):
        assert payload[key] > 0, key
    assert payload["agent_step_ms"] == pytest.approx(
        payload["render_ms"] + payload["integrate_ms"] + 2 * payload["depth_cast_ms"], abs=2e-3)
    assert payload["tsdf_blocks"] > 0 and payload["frames"] == 8


def test_bench_train_reports_end_to_end_over_env_only(capsys):
    assert main(["bench", "train", "--config", str(CI), "--iterations", "4", "--json", "train.workers=1",
                 *SMALL]) == 0
    payload = last_json(capsys.readouterr().out)
    assert payload["train_steps_per_s"] > 0 and payload["env_only_steps_per_s"] > 0
    assert payload["train_over_env"] == round(payload["train_steps_per_s"] / payload["env_only_steps_per_s"], 3) or \
        abs(payload["train_over_env"] - payload["train_steps_per_s"] / payload["env_only_steps_per_s"]) < 0.01
    # the baseline brackets the training: the mean of the env-only rate before and after it
    assert payload["env_only_steps_per_s"] == pytest.approx(
        (payload["env_only_before_steps_per_s"] + payload["env_only_after_steps_per_s"]) / 2, abs=0.01)
    # where the cores went while it trained: the roles account for the machine's cores, and the worker's and
    # the learner's shares are each real work (each is near a full core while it runs, the two alternate in sync)
    cores = payload["cores_used"]
    assert set(cores) == {"rollout_workers", "trainer", "ray", "other", "steal", "idle"}
    assert sum(cores.values()) == pytest.approx(psutil.cpu_count(), rel=0.15)
    assert cores["rollout_workers"] > 0.2 and cores["trainer"] > 0.05
    assert payload["worker_steps_per_core_s"] == pytest.approx(payload["train_steps_per_s"] / cores["rollout_workers"],
                                                               rel=0.02)


def test_core_use_sampler_counts_a_busy_child_process_and_the_idle_machine():
    import subprocess
    import sys
    import time

    from colmar.app.bench.cores import CoreUseSampler

    with CoreUseSampler(period_s=0.05, rescan_s=0.1) as sampler:
        spin = subprocess.Popen([sys.executable, "-c", "import time\nend = time.time() + 1.5\nwhile time.time() < end: pass"])
        time.sleep(0.5)
        start = time.time()
        time.sleep(0.8)
        end = time.time()
        spin.wait()
    cores = sampler.cores_between(start, end)
    # a child of this process that is not a rollout worker: up to one core, less when the suite's other process
    # takes its share of the machine
    assert 0.4 < cores["ray"] <= 1.1
    assert cores["trainer"] < 0.2  # this process slept
    with pytest.raises(ValueError, match="no core-use samples span"):
        sampler.cores_between(end, end + 60)


def _threads_seen() -> dict:
    import os

    import torch

    return {"cores": len(os.sched_getaffinity(0)), "torch_threads": torch.get_num_threads(),
            "omp": os.environ["OMP_NUM_THREADS"]}


def test_the_env_only_rate_is_measured_in_a_fresh_process_on_one_core_with_one_thread():
    import os

    from colmar.app.bench.common import in_fresh_single_core_process

    before = os.environ.get("OMP_NUM_THREADS")
    assert in_fresh_single_core_process(_threads_seen) == {"cores": 1, "torch_threads": 1, "omp": "1"}
    assert os.environ.get("OMP_NUM_THREADS") == before  # the caller's environment is restored


def test_bench_splat_scaling_fits_a_multi_room_episode_to_its_own_views(tmp_path, capsys):
    """Issue 22's CI-sized multi-room fit: a 2-room frontier episode (16 steps, 34 views), 150 fit steps in a
    fresh process on one core. 30 steps reach ~21 dB on these views, 150 ~29 dB."""
    figure = tmp_path / "scaling.png"
    assert main(["bench", "splat-scaling", "--scenes", "procedural:7:rooms=2", "--budget-per-room", "8",
                 "--iterations", "150", "--out", str(tmp_path / "out"), "--figure", str(figure), "--json",
                 "refine_every=50"]) == 0
    payload = last_json(capsys.readouterr().out)
    (row,) = payload["scenes"]
    assert payload["fit_overrides"] == ["refine_every=50"]
    assert json.loads((tmp_path / "out" / "fit_0" / "metrics.json").read_text())["fit_config"]["refine_every"] == 50
    assert row["rooms"] == 2 and row["budget"] == 16 and row["views"] == 34
    assert row["train_psnr"] >= 25.0
    assert row["gaussians"] <= row["gaussian_budget"] and row["fit_seconds"] > 0
    assert 0 < row["fit_peak_rss_mib"] <= row["peak_rss_mib"]
    assert json.loads((tmp_path / "out" / "scaling.json").read_text()) == [row]
    assert figure.stat().st_size > 10_000
    # the finished result is not replaced by a repeated command, only with --overwrite
    assert main(["bench", "splat-scaling", "--out", str(tmp_path / "out")]) == 2
    assert "already holds a result (scaling.json); pass --overwrite" in capsys.readouterr().err
    assert json.loads((tmp_path / "out" / "scaling.json").read_text()) == [row]
    # a fit setting that does not exist stops the bench before any episode, naming it
    assert main(["bench", "splat-scaling", "--out", str(tmp_path / "bad"), "refine_evry=50"]) == 2
    assert "refine_evry" in capsys.readouterr().err and not (tmp_path / "bad").exists()


def test_the_reference_variants_are_gsplats_own_defaults_scaled_to_the_steps():
    """At gsplat's 30k steps the variants are the installed gsplat's DefaultStrategy and rasterization defaults;
    at 3k they are those schedules scaled by 0.1, as simple_trainer's steps_scaler scales them."""
    import inspect

    from gsplat.rendering import rasterization
    from gsplat.strategy import DefaultStrategy

    from colmar.app.bench.splat_reference import reference_variants

    def settings(iterations, name):
        return dict(override.split("=") for override in reference_variants(iterations)[name][1])

    strategy = DefaultStrategy()
    assert settings(30_000, "gsplat-densify-schedule") == {
        "refine_start_iter": str(strategy.refine_start_iter), "refine_stop_iter": str(strategy.refine_stop_iter),
        "refine_every": str(strategy.refine_every), "reset_every": str(strategy.reset_every)}
    assert settings(3000, "gsplat-densify-schedule") == {"refine_start_iter": "50", "refine_stop_iter": "1500",
                                                         "refine_every": "10", "reset_every": "300"}
    assert float(settings(3000, "gsplat-grow-grad2d")["grow_grad2d"]) == strategy.grow_grad2d
    assert float(settings(3000, "gsplat-eps2d")["eps2d"]) == inspect.signature(rasterization).parameters["eps2d"].default
    every = reference_variants(3000)
    assert set(every["gsplat-all"][1]) == {o for name, (_, overrides) in every.items() if name != "gsplat-all"
                                           for o in overrides}


@pytest.mark.slow  # 1 min of fits; the variants' settings are checked above without fitting
def test_bench_splat_reference_fits_each_variant_on_the_same_views(tmp_path, capsys):
    """Issue 22's check against gsplat's reference settings, CI-sized: a small frontier episode, our defaults and
    two of gsplat's settings, 60 fit steps each, two fits at a time."""
    out = tmp_path / "reference"
    figure = tmp_path / "reference.png"
    assert main(["bench", "splat-reference", "--scene", "procedural:7", "--budget", "8", "--iterations", "60",
                 "--variants", "gsplat-eps2d", "no-depth-loss", "--parallel", "2", "--out", str(out),
                 "--figure", str(figure), "--json"]) == 0
    payload = last_json(capsys.readouterr().out)
    ours, eps2d, no_depth = payload["variants"]
    assert [ours["variant"], eps2d["variant"], no_depth["variant"]] == ["ours", "gsplat-eps2d", "no-depth-loss"]
    for row in payload["variants"]:
        fitted = json.loads((out / f"fit_{row['variant']}" / "metrics.json").read_text())
        assert fitted["views"] == payload["views"] == ours["views"] > 0  # every fit on the same episode
        assert row["psnr"] == fitted["psnr"] and row["psnr_vs_ours"] == round(row["psnr"] - ours["psnr"], 2)
        assert row["train_psnr"] > 10.0 and row["gaussians"] > 0
    settings = {name: json.loads((out / f"fit_{name}" / "metrics.json").read_text())["fit_config"]
                for name in ("ours", "gsplat-eps2d", "no-depth-loss")}
    assert (settings["ours"]["eps2d"], settings["gsplat-eps2d"]["eps2d"]) == (0.01, 0.3)
    assert (settings["ours"]["depth_weight"], settings["no-depth-loss"]["depth_weight"]) == (1.0, 0.0)
    assert settings["gsplat-eps2d"]["depth_weight"] == 1.0  # one difference at a time
    assert json.loads((out / "reference.json").read_text()) == payload["variants"]
    assert figure.stat().st_size > 5_000
    # the same command again continues what it finished: every fit is reused, none refit
    fitted_at = {name: (out / f"fit_{name}" / "metrics.json").stat().st_mtime_ns for name in settings}
    assert main(["bench", "splat-reference", "--episode", str(out / "episode"), "--iterations", "60", "--variants",
                 "gsplat-eps2d", "no-depth-loss", "--out", str(out), "--overwrite", "--json"]) == 0
    printed = capsys.readouterr().out
    assert "fitting 0 variants" in printed and "3 reused" in printed
    again = last_json(printed)["variants"]
    assert [(r["variant"], r["psnr"]) for r in again] == [(r["variant"], r["psnr"]) for r in payload["variants"]]
    assert {name: (out / f"fit_{name}" / "metrics.json").stat().st_mtime_ns for name in settings} == fitted_at
    # a variant that does not exist: one line naming it, exit 2, before any episode or fit
    assert main(["bench", "splat-reference", "--out", str(tmp_path / "bad"), "--variants", "gsplat-lr"]) == 2
    assert "gsplat-lr" in one_line_error(capsys) and not (tmp_path / "bad").exists()


def test_a_spawned_jobs_peak_memory_is_its_own_not_its_parents():
    """The scaling bench's fits run in spawned processes; getrusage's maxrss survives fork and exec, so each
    child read at least its parent's RSS (every fit of a run reported the same 2100 MiB). VmHWM starts afresh."""
    import numpy as np

    from colmar.app.bench.common import on_single_cores
    from colmar.app.bench.common import peak_rss_mib

    held = np.ones(400 * 2**20 // 8)  # 400 MiB touched in this process
    assert peak_rss_mib() > 400
    (child,) = on_single_cores([(peak_rss_mib, ())], cores=1)
    assert 5 < child < 200
    del held
