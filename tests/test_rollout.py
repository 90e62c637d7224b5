"""`colmar rollout`: one episode from the CLI, its results row and the saved episode for 3DGS."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from colmar.app.cli import main
from tests.conftest import shared_scene


def _reject_constant(name: str):
    raise AssertionError(f"{name} in JSON output: not JSON (RFC 8259); write null")


def last_json_line(text: str) -> dict:
    """The last line of `text` parsed as strict JSON (no NaN / Infinity)."""
    return json.loads(text.strip().splitlines()[-1], parse_constant=_reject_constant)


def test_rollout_json_row_and_saved_episode(tmp_path, capsys):
    out = tmp_path / "episode"
    assert main(["rollout", "--method", "random", "--scene", "procedural:3:rooms=1", "--agents", "2", "--budget", "6",
                 "--seed", "1", "--json", "--save-episode", str(out), "sensor.width=32", "sensor.height=32",
                 "observation.map_size=32"]) == 0
    row = last_json_line(capsys.readouterr().out)
    for key in ("method", "scene", "agents", "budget", "seed", "coverage", "coverage_all", "accuracy", "chamfer_cm",
                "collision_rate"):
        assert key in row
    assert (row["agents"], row["budget"], row["steps"]) == (2, 6, 6)
    assert 0 <= row["coverage_all"] <= row["coverage"] <= 100
    with np.load(out / "views.npz") as views:
        assert views["rgb"].shape == (14, 96, 128, 3) and views["depth"].shape == (14, 96, 128)  # (T+1) x N views
        assert views["extrinsics"].shape == (14, 4, 4) and (views["depth"] > 0).mean() > 0.5
    meta = json.loads((out / "episode.json").read_text())
    assert meta["metrics"] == row and meta["camera"]["width"] == 128
    assert meta["supersample"] == 3  # the test views of `colmar reconstruct` are rendered the same way
    with np.load(out / "test_views.npz") as test:  # the scene's held-out views travel with the episode
        assert test["rgb"].shape == (32, 96, 128, 3) and test["extrinsics"].shape == (32, 4, 4)
    with np.load(out / "tsdf_points.npz") as cloud:
        assert len(cloud["points"]) > 100
    curve = meta["coverage_curve"]  # coverage after each step, for the viewer's step slider
    assert len(curve) == 6 and curve == sorted(curve) and curve[-1] == pytest.approx(row["coverage"], abs=1e-3)
    assert sorted(path.name for path in out.iterdir()) == ["episode.json", "floor_maps.npz", "test_views.npz",
                                                           "tsdf_mesh.ply", "tsdf_points.npz", "views.npz"]
    with np.load(out / "floor_maps.npz") as floor:  # the team's map after each step, for the viewer's floor
        assert floor["codes"].shape[0] == 7 and float(floor["floor_height"]) == pytest.approx(0.0, abs=0.05)


def test_an_interrupted_save_leaves_no_episode_and_no_truncated_file(tmp_path, monkeypatch, capsys):
    from colmar.splat import testviews

    out = tmp_path / "episode"
    args = ["rollout", "--scene", "procedural:3:rooms=1", "--budget", "3", "--save-episode", str(out),
            "sensor.width=32", "sensor.height=32", "observation.map_size=32"]
    assert main(args) == 0
    monkeypatch.setattr(testviews, "render_test_views", lambda *a, **k: (_ for _ in ()).throw(KeyboardInterrupt))
    assert main([*args, "--overwrite", "--seed", "2"]) == 130  # Ctrl-C while the episode is being written
    # The earlier episode stopped being one before anything was replaced; nothing half-written is left.
    assert sorted(path.name for path in out.iterdir()) == ["floor_maps.npz", "test_views.npz", "tsdf_mesh.ply",
                                                           "tsdf_points.npz", "views.npz"]
    assert main(["reconstruct", str(out), "--out", str(tmp_path / "rec")]) == 2
    assert "episode.json" in capsys.readouterr().err


def test_a_fit_interrupted_while_scored_keeps_the_fit_and_nothing_that_reads_as_one(tmp_path, monkeypatch,
                                                                                   capsys):
    from colmar.splat import fit

    episode, out = tmp_path / "episode", tmp_path / "fit"
    assert main(["rollout", "--scene", "procedural:3:rooms=1", "--budget", "2", "--save-episode", str(episode),
                 "sensor.width=32", "sensor.height=32", "observation.map_size=32"]) == 0
    assert main(["reconstruct", str(episode), "--out", str(out), "--iterations", "2"]) == 0
    err = capsys.readouterr().err  # off a terminal: plain progress lines, then the scoring phase
    assert "random on procedural:3:rooms=1: step 2/2" in err  # the rollout's, likewise
    assert "fitting 3DGS: step 2/2" in err and "scoring on the held-out test views" in err
    earlier = (out / "gaussians.ply").read_bytes()
    monkeypatch.setattr(fit, "evaluate_views", lambda *a, **k: (_ for _ in ()).throw(KeyboardInterrupt))
    assert main(["reconstruct", str(episode), "--out", str(out), "--iterations", "3", "--overwrite"]) == 130
    names = sorted(path.name for path in out.iterdir())
    assert "metrics.json" not in names and not [name for name in names if name.startswith(".")]
    assert (out / "gaussians.ply").read_bytes() != earlier  # the new fit (minutes on a real episode) is kept


def test_outputs_and_flag_keys_are_checked_before_any_episode(tmp_path, capsys):
    a_file = tmp_path / "a_file"
    a_file.write_text("results must not be lost to this")
    small = ["--scene", "procedural:3:rooms=1", "--budget", "2"]
    for command, message in [
            (["rollout", *small, "--save-episode", str(a_file)], f"--save-episode {a_file}: exists and is not a folder"),
            (["rollout", *small, "--figures", str(a_file / "figs")],
             f"--figures {a_file / 'figs'}: cannot be written ({a_file} is not a writable folder)"),
            (["rollout", *small, "budget=5"], "override 'budget=5': set budget with --budget"),
            (["evaluate", "--methods", "random", "--scenes", "procedural:3:rooms=1", "--budget", "2", "--seeds", "1",
              "--out", str(a_file), "--quiet"], f"--out {a_file}: exists and is not a folder"),
            (["evaluate", "--methods", "random", "--out", str(tmp_path / "ev"), "num_agents=3"],
             "override 'num_agents=3': set num_agents with --agents"),
            (["reconstruct", str(tmp_path), "--out", str(a_file)], f"--out {a_file}: exists and is not a folder")]:
        assert main(command) == 2, command
        assert message in capsys.readouterr().err
    assert a_file.read_text() == "results must not be lost to this" and not (tmp_path / "ev").exists()


def test_same_seed_same_row(capsys):
    command = ["rollout", "--method", "random", "--scene", "procedural:3:rooms=1", "--budget", "5", "--json",
               "sensor.width=32", "sensor.height=32", "observation.map_size=32"]
    rows = []
    for _ in range(2):
        assert main(command) == 0
        text = capsys.readouterr().out
        assert text.startswith("{")  # stdout holds the row alone: the progress bar goes to stderr
        rows.append(json.loads(text))
    assert rows[0] == rows[1]


def test_unknown_method_is_a_one_line_error(capsys):
    assert main(["rollout", "--method", "smart", "--budget", "2"]) == 2
    assert "unknown method 'smart'" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # argparse's usage error, exit 2
        main(["rollout", "--seed", "-1", "--budget", "2"])
    assert "argument --seed: a seed is >= 0, got -1" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # a mistyped flag is answered with the command's own usage
        main(["rollout", "--budgt", "2"])
    err = capsys.readouterr().err
    assert err.startswith("usage: colmar rollout ") and "colmar rollout: error: unrecognized arguments: --budgt" in err


@pytest.mark.shared
@pytest.mark.parametrize("name", ["living-room.ply", "bathroom.ply"])
def test_random_rollout_on_shared_scenes_from_the_cli(name, capsys, tmp_path):
    relative = os.path.relpath(shared_scene(name))  # as a user types it
    assert main(["rollout", "--method", "random", "--scene", relative, "--up-axis", "y",
                 "--agents", "2", "--budget", "10", "--json", "--save-episode", str(tmp_path / "ep")]) == 0
    row = last_json_line(capsys.readouterr().out)
    assert row["steps"] == 10 and row["coverage"] > 0
    # The saved episode names the mesh absolutely: `colmar reconstruct` may run from another folder.
    assert json.loads((tmp_path / "ep" / "episode.json").read_text())["scene"]["path"] == str(shared_scene(name))


def test_reconstruct_a_saved_episode_from_the_cli(tmp_path, capsys):
    episode, out = tmp_path / "episode", tmp_path / "splat"
    assert main(["rollout", "--method", "frontier", "--scene", "procedural:3:rooms=1", "--budget", "8",
                 "--save-episode", str(episode), "--json"]) == 0
    capsys.readouterr()
    assert main(["reconstruct", str(episode), "--out", str(out), "--iterations", "40", "--backend", "cpu",
                 "--json", "init_voxel=0.2", "depth_weight=2"]) == 0
    result = last_json_line(capsys.readouterr().out)
    for key in ("psnr", "ssim", "lpips", "depth_l1_cm", "gaussians", "seconds"):
        assert key in result
    assert result["psnr"] > 10 and 0 < result["ssim"] <= 1 and 0 <= result["lpips"] <= 1
    assert result["psnr_observed"] >= result["psnr"]  # what the team saw reconstructs better than what it missed
    from colmar.splat.export import load_ply

    assert len(load_ply(out / "gaussians.ply")["means"]) == result["gaussians"]
    from PIL import Image

    with np.load(out / "test_renders.npz") as renders:  # the tiles `colmar view` shows; blue marks unseen surfaces
        errors, comparison = renders["errors"], renders["comparison"]
    assert errors.shape == (32, 96, 128, 3) and comparison.shape == (32, 96, 256, 3)
    # The figures: the tiles at their own size (8 error maps or 4 pairs a row), under column titles and,
    # for the errors, over a colour scale.
    assert Image.open(out / "test_errors.png").size[0] == 8 * 128 and Image.open(out / "test_errors.png").size[1] > 4 * 96 + 40
    assert Image.open(out / "test_views.png").size[0] == 4 * 256 and Image.open(out / "test_views.png").size[1] > 8 * 96
    metrics = json.loads((out / "metrics.json").read_text())
    per_view = metrics["psnr_per_test_view"]
    fit = metrics["fit_config"]  # every setting of the fit, the overrides among them
    assert (fit["init_voxel"], fit["depth_weight"], fit["iterations"], fit["eps2d"]) == (0.2, 2.0, 40, 0.01)
    assert sum(metrics["error_shares"]["squared_error"].values()) == pytest.approx(1.0)
    unseen_pixels = metrics["error_shares"]["pixels"]["unseen_surface"] * 32 * 96 * 128
    assert unseen_pixels > 1000  # an 8-step episode leaves much unseen
    assert (errors[..., 2] == 255).sum() == pytest.approx(unseen_pixels, abs=0.5)
    assert result["unseen_error_pct"] == pytest.approx(100 * metrics["error_shares"]["squared_error"]["unseen_surface"],
                                                       abs=0.05)
    assert len(per_view) == result["test_views"] == 32 and abs(np.mean(per_view) - result["psnr"]) < 0.01
    # The fit renders its own (training) views better than held-out ones; the gap and the test views'
    # distance to the episode's cameras say how far the views pin the scene down.
    assert result["train_psnr"] > result["psnr"] + 1
    nearest = metrics["nearest_view_m_per_test_view"]
    assert len(nearest) == 32 and min(nearest) > 0 and abs(np.mean(nearest) - result["nearest_view_m"]) < 1e-3
    # PSNR stratified by that distance: every test view in one band, each band its views' mean
    bands = result["psnr_by_nearest_view"]
    assert sum(band["views"] for band in bands.values()) == 32
    for name, band in bands.items():
        low, high = (float(name[3:-2]), np.inf) if name.startswith(">=") else map(float, name[:-2].split("-"))
        inside = [p for p, d in zip(per_view, nearest) if low <= d < high]
        assert band == {"psnr": pytest.approx(np.mean(inside), abs=0.01), "views": len(inside)}
    assert result["observed_area_m2"] > 0 and result["gaussians"] <= result["gaussian_budget"]
    assert np.isfinite(result["psnr_surface"])  # the pixels with a surface within the sensor range
    # how the fit treated the others, and how many there are (the share scoring's no_surface class has)
    assert result["rgb_loss_pixels"] == "all"
    assert result["no_surface_pixel_pct"] == pytest.approx(100 * metrics["error_shares"]["pixels"]["no_surface"], abs=0.01)
    # A finished fit is not replaced by mistake; --overwrite replaces it (and so does a re-saved episode)
    assert main(["reconstruct", str(episode), "--out", str(out), "--iterations", "5"]) == 2
    assert f"--out {out}: already holds a result (metrics.json); pass --overwrite" in capsys.readouterr().err
    assert json.loads((out / "metrics.json").read_text())["iterations"] == 40
    assert main(["rollout", "--method", "frontier", "--scene", "procedural:3:rooms=1", "--budget", "8",
                 "--save-episode", str(episode)]) == 2
    assert f"--save-episode {episode}: already holds a result (episode.json)" in capsys.readouterr().err
    assert main(["reconstruct", str(episode), "--out", str(out), "--iterations", "5", "--overwrite"]) == 0
    assert json.loads((out / "metrics.json").read_text())["iterations"] == 5
    capsys.readouterr()
    # A time limit ends the fit early; "iterations" then counts the steps that ran. Without --json: a table.
    assert main(["reconstruct", str(episode), "--out", str(tmp_path / "timed"), "--iterations", "100000",
                 "--max-seconds", "2", "--backend", "cpu"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    table = dict(line.split(maxsplit=1) for line in lines[:-1])
    assert 0 < int(table["iterations"]) < 100000
    assert lines[-1].startswith(f"results in {tmp_path / 'timed'}: gaussians.ply")


def test_nearest_episode_camera_is_the_distance_between_camera_centres():
    from colmar.geometry import Pose, extrinsic_matrix
    from colmar.splat.reconstruct import nearest_episode_camera_m

    def views(*poses):  # orientation must not matter: only where each camera is
        return np.stack([extrinsic_matrix(Pose(*pose)) for pose in poses])

    episode = views((0, 0, 1, 0.0), (2, 0, 1, 1.5, -0.3))
    test = views((0.3, 0, 1, 2.0), (2, 0.4, 1.3, -1.0, 0.2), (0, 0, 1, 3.0))
    assert nearest_episode_camera_m(test, episode) == pytest.approx([0.3, 0.5, 0.0], abs=1e-9)


def test_reconstruct_rejects_a_folder_that_is_not_an_episode(tmp_path, capsys):
    assert main(["reconstruct", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "not a saved episode" in capsys.readouterr().err
    assert main(["reconstruct", str(tmp_path / "nothing"), "--out", str(tmp_path / "o")]) == 2
    assert f"{tmp_path / 'nothing'}: no such folder" in capsys.readouterr().err


def test_reconstruct_names_the_corrupt_file_of_an_episode(tmp_path, capsys):
    episode = tmp_path / "episode"
    assert main(["rollout", "--method", "random", "--scene", "procedural:3:rooms=1", "--budget", "2",
                 "--save-episode", str(episode), "sensor.width=32", "sensor.height=32", "observation.map_size=32"]) == 0
    capsys.readouterr()
    good = {name: (episode / name).read_bytes() for name in ("views.npz", "episode.json", "test_views.npz")}
    views, meta, test = episode / "views.npz", episode / "episode.json", episode / "test_views.npz"
    with np.load(test) as arrays:
        one_view = {key: arrays[key][:1] for key in arrays.files}
    np.savez(tmp_path / "one_view.npz", **one_view)
    np.savez(tmp_path / "rgb_only.npz", rgb=one_view["rgb"])
    for name, broken, message in [
            ("views.npz", good["views.npz"][:500], f"{views}: unreadable (corrupt, truncated or not an .npz "
                                                   f"archive: BadZipFile)"),
            ("views.npz", b"some text", f"{views}: unreadable (corrupt, truncated or not an .npz archive: ValueError)"),
            ("views.npz", (tmp_path / "rgb_only.npz").read_bytes(),
             f"{views}: no array depth, extrinsics; it needs the arrays rgb, depth, extrinsics"),
            ("test_views.npz", good["test_views.npz"][:500], f"{test}: unreadable (corrupt, truncated"),
            ("test_views.npz", (tmp_path / "one_view.npz").read_bytes(), f"{test}: 1 test views, expected 32"),
            ("episode.json", b"{not json", f"{meta}: unreadable episode metadata (JSONDecodeError"),
            ("episode.json", b'{"camera": {}}', f"{meta}: unreadable episode metadata (KeyError: 'no scene, env_config")]:
        (episode / name).write_bytes(broken)
        assert main(["reconstruct", str(episode), "--out", str(tmp_path / "out"), "--max-seconds", "20"]) == 2
        err = capsys.readouterr().err
        assert message in err, err
        assert "allow_pickle" not in err  # numpy's advice to load a foreign file unsafely is not passed on
        assert not (tmp_path / "out").exists()  # stopped before the fit, which creates it
        (episode / name).write_bytes(good[name])
    if not torch.cuda.is_available():
        assert main(["reconstruct", str(episode), "--out", str(tmp_path / "out"), "--backend", "gsplat"]) == 2
        assert "--backend gsplat needs a CUDA GPU" in capsys.readouterr().err
    for override, message in [("init_voxl=0.05", "init_voxl: unknown key; did you mean 'init_voxel'?"),
                              ("densify=maybe", "densify: expected true or false, got 'maybe'"),
                              ("iterations=5", "override 'iterations=5': set iterations with --iterations"),
                              ("sh_degree=5", "override sh_degree=5: sh_degree: 5 is above the maximum 3"),
                              ("batch_size=0", "override batch_size=0: batch_size: 0 is below the minimum 1")]:
        assert main(["reconstruct", str(episode), "--out", str(tmp_path / "out"), override]) == 2
        err = capsys.readouterr().err
        assert message in err, err
        assert not (tmp_path / "out").exists()
    # LPIPS weights are loaded before the fit, so that their absence costs no fit
    from colmar.splat import metrics as splat_metrics

    splat_metrics.lpips_model.cache_clear()
    try:
        os.environ[splat_metrics.LPIPS_WEIGHTS_ENV] = str(tmp_path / "missing.ckpt")
        assert main(["reconstruct", str(episode), "--out", str(tmp_path / "out")]) == 2
        assert f"{tmp_path / 'missing.ckpt'}: unreadable LPIPS AlexNet weights (FileNotFoundError" in \
            capsys.readouterr().err
        assert not (tmp_path / "out").exists()
    finally:
        del os.environ[splat_metrics.LPIPS_WEIGHTS_ENV]
        splat_metrics.lpips_model.cache_clear()
    # a diverging fit says so (before: NaN renders, then a traceback from the .ply writer)
    assert main(["reconstruct", str(episode), "--out", str(tmp_path / "diverged"), "--iterations", "20",
                 "lr_scales=1000", "lr_means=1000"]) == 2
    assert "the 3DGS fit diverged at step " in capsys.readouterr().err
    for flags, message in [(["--iterations", "0"], "--iterations 0: a fit needs at least 1 step"),
                           (["--max-seconds", "-1"], "--max-seconds -1.0: must be above 0")]:
        assert main(["reconstruct", str(episode), "--out", str(tmp_path / "out"), *flags]) == 2
        assert message in capsys.readouterr().err
        assert not (tmp_path / "out").exists()
    with np.load(views) as arrays:  # an episode that saw nothing
        np.savez(views, **{key: np.zeros_like(arrays[key]) if key == "depth" else arrays[key] for key in arrays.files})
    np.savez(episode / "tsdf_points.npz", points=np.zeros((0, 3)), colors=np.zeros((0, 3)))
    assert main(["reconstruct", str(episode), "--out", str(tmp_path / "out")]) == 2
    assert f"{episode}: the episode saw no surface" in capsys.readouterr().err


def test_a_saved_episode_needs_no_scene_mesh_to_be_reconstructed(tmp_path, capsys):
    from colmar.splat.reconstruct import episode_test_views, load_episode

    episode = tmp_path / "episode"
    assert main(["rollout", "--method", "random", "--scene", "procedural:3:rooms=1", "--budget", "2",
                 "--save-episode", str(episode), "sensor.width=32", "sensor.height=32", "observation.map_size=32"]) == 0
    meta, views, _, _ = load_episode(episode)
    saved = episode_test_views(episode, meta, views.camera)
    (episode / "test_views.npz").rename(tmp_path / "test_views.npz")
    rendered = episode_test_views(episode, meta, views.camera)  # an older episode: rendered from the scene
    for name in ("rgb", "depth", "viewmats"):
        assert np.array_equal(getattr(saved, name), getattr(rendered, name)), name
    moved_mesh = json.loads((episode / "episode.json").read_text())
    moved_mesh["scene"].update(kind="mesh", path=str(tmp_path / "moved.ply"))
    (episode / "episode.json").write_text(json.dumps(moved_mesh))
    assert main(["reconstruct", str(episode), "--out", str(tmp_path / "out"), "--iterations", "2"]) == 2
    assert f"{tmp_path / 'moved.ply'}: no such file" in capsys.readouterr().err  # before the fit
    assert not (tmp_path / "out").exists()
    (tmp_path / "test_views.npz").rename(episode / "test_views.npz")
    assert main(["reconstruct", str(episode), "--out", str(tmp_path / "out"), "--iterations", "2", "--json"]) == 0
    result = last_json_line(capsys.readouterr().out)
    assert result["test_views"] == 32
    saved = last_json_line((tmp_path / "out" / "metrics.json").read_text().replace("\n", " "))
    assert saved["psnr"] == result["psnr"] and saved["fit"]["views"] == result["views"]
    assert (tmp_path / "out" / "psnr_by_distance.png").is_file()
    # nor Open3D (a GPU machine may have none): the whole command, in a fresh process, never imports it
    probe = ("import sys\nfrom colmar.app.cli import main\n"
             f"assert main(['reconstruct', {str(episode)!r}, '--out', {str(tmp_path / 'fresh')!r}, "
             "'--iterations', '2']) == 0\nassert 'open3d' not in sys.modules, 'open3d was imported'")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]


def test_the_tsdf_mesh_is_scored_as_the_fit_is(tmp_path, capsys, monkeypatch):
    """--score-tsdf-mesh renders the episode's map at the test views as they were rendered: given the
    scene's own mesh as its map, it reproduces the test views; a missing map stops before the fit."""
    from colmar.scenes.spec import parse_scene_spec
    from colmar.splat.reconstruct import episode_test_views, load_episode, tsdf_mesh_metrics
    from colmar.splat.testviews import observed_masks

    episode = tmp_path / "episode"
    assert main(["rollout", "--method", "frontier", "--scene", "procedural:3:rooms=1", "--budget", "6",
                 "--save-episode", str(episode), "sensor.width=32", "sensor.height=32", "observation.map_size=32"]) == 0
    assert main(["reconstruct", str(episode), "--out", str(tmp_path / "out"), "--iterations", "2",
                 "--score-tsdf-mesh", "--json"]) == 0
    result = last_json_line(capsys.readouterr().out)
    mesh = json.loads((tmp_path / "out" / "metrics.json").read_text())["tsdf_mesh"]
    # (psnr_observed may be null: on flat-coloured walls a map can match a view's few observed pixels exactly)
    assert result["tsdf_mesh_psnr"] == mesh["psnr"] and 8 < mesh["psnr"] < 30 and 0 < mesh["ssim"] < 1
    from PIL import Image

    # ground truth | the team's TSDF mesh | 3DGS, 3 test views a row
    with np.load(tmp_path / "out" / "test_renders.npz") as renders:  # ground truth | TSDF mesh | 3DGS per view
        assert renders["tsdf_comparison"].shape == (32, 96, 3 * 128, 3)
    assert Image.open(tmp_path / "out" / "test_views_tsdf_mesh.png").size[0] == 9 * 128  # 3 views a row

    meta, views, _, _ = load_episode(episode)
    test = episode_test_views(episode, meta, views.camera)
    parse_scene_spec("procedural:3:rooms=1")[0].load().mesh.export(episode / "tsdf_mesh.ply")
    exact, _ = tsdf_mesh_metrics(episode, meta, test, observed_masks(test, views))
    assert exact["psnr"] > 40 and exact["depth_l1_cm"] < 0.1 and exact["ssim"] > 0.99

    (episode / "tsdf_mesh.ply").write_text("not a mesh")
    assert main(["reconstruct", str(episode), "--out", str(tmp_path / "out2"), "--score-tsdf-mesh"]) == 2
    assert f"{episode / 'tsdf_mesh.ply'}: unreadable TSDF mesh (ValueError" in capsys.readouterr().err
    (episode / "tsdf_mesh.ply").unlink()
    assert main(["reconstruct", str(episode), "--out", str(tmp_path / "out2"), "--score-tsdf-mesh"]) == 2
    assert f"{episode / 'tsdf_mesh.ply'}: no such file" in capsys.readouterr().err
    monkeypatch.setitem(sys.modules, "colmar.sensing.renderer", None)  # as where Open3D does not import
    assert main(["reconstruct", str(episode), "--out", str(tmp_path / "out2"), "--score-tsdf-mesh"]) == 2
    assert "--score-tsdf-mesh renders with Open3D, which does not import here" in capsys.readouterr().err
    assert not (tmp_path / "out2").exists()


def test_rollout_figures_show_map_progress_and_trajectories(tmp_path):
    from colmar.env import EnvConfig
    from colmar.rollout import run_episode

    out = tmp_path / "figures"
    run_episode("frontier", "procedural:3:rooms=1", EnvConfig(num_agents=2, budget=12), 0, figures=out)
    assert (out / "map_progress.png").stat().st_size > 10_000 and (out / "trajectories.png").is_file()


def test_map_snapshots_are_taken_at_the_chosen_steps():
    from colmar.env import EnvConfig, ReconstructionEnv
    from colmar.eval.figures import EpisodeMaps

    env = ReconstructionEnv("procedural:3:rooms=1", EnvConfig(num_agents=2, budget=12))
    env.reset(seed=0)
    maps = EpisodeMaps(steps=(3, 10))
    maps.record(env)
    while env.agents:
        env.step({agent: 6 for agent in env.agents})
        maps.record(env)
    assert sorted(maps.snapshots) == [3, 10, 12]  # the last step is kept when the budget ends first
    assert len(maps.positions) == 13 and maps.snapshots[12].shape == env.scene.grid.shape[:2]
    # the map only learns: no column goes back to unknown
    assert ((maps.snapshots[3] != 0) <= (maps.snapshots[12] != 0)).all()


def test_an_observer_sees_the_start_and_every_step_with_its_actions():
    from colmar.env import EnvConfig
    from colmar.rollout import run_episode_with_curve

    class Observer:
        def __init__(self):
            self.seen = []

        def record(self, env, actions):
            self.seen.append((env.step_count, actions))

    observer = Observer()
    row, _ = run_episode_with_curve("random", "procedural:3:rooms=1", EnvConfig(num_agents=2, budget=5), 0,
                                    observers=[observer])
    assert [step for step, _ in observer.seen] == list(range(6)) and observer.seen[0][1] is None
    assert all(sorted(actions) == ["agent_0", "agent_1"] for _, actions in observer.seen[1:])
    assert row == run_episode_with_curve("random", "procedural:3:rooms=1", EnvConfig(num_agents=2, budget=5), 0)[0]


def test_method_colmar_runs_the_shipped_policy_with_the_inputs_it_was_trained_with(capsys):
    from colmar.policy.pretrained import pretrained_path

    shipped = pretrained_path("colmar")
    assert shipped.stat().st_size <= 5_000_000
    # The caller's 32x32 sensor does not reach the policy: it runs with its trained inputs.
    assert main(["rollout", "--method", "colmar", "--scene", "procedural:3:rooms=1", "--agents", "2", "--budget", "4",
                 "--json", "sensor.width=32", "sensor.height=32"]) == 0
    row = last_json_line(capsys.readouterr().out)
    assert row["method"] == "colmar" and row["steps"] == 4 and row["coverage"] > 0


@pytest.mark.shared
def test_method_colmar_runs_on_a_shared_real_room(capsys):
    room = shared_scene("bathroom.ply")
    assert main(["rollout", "--method", "colmar", "--scene", str(room), "--up-axis", "y", "--agents", "2",
                 "--budget", "3", "--json"]) == 0
    assert last_json_line(capsys.readouterr().out)["coverage"] > 0


def test_a_missing_shipped_policy_is_one_clear_error(tmp_path, monkeypatch, capsys):
    from colmar.policy import pretrained

    monkeypatch.setattr(pretrained, "PRETRAINED_DIR", tmp_path)
    assert main(["rollout", "--method", "colmar", "--scene", "procedural:3:rooms=1", "--budget", "2"]) == 2
    error = capsys.readouterr().err.strip()
    assert error.count("\n") == 0 and "missing from this install" in error and str(tmp_path) in error


def test_export_policy_keeps_weights_and_config_only(tmp_path, capsys):
    from colmar.baselines.learned import CheckpointPolicy
    from colmar.env import ReconstructionEnv
    from colmar.train.rollouts import observation_tensors

    run = tmp_path / "run"
    ci = Path(__file__).resolve().parents[1] / "configs" / "ci.yaml"
    assert main(["train", "--config", str(ci), "--workers", "0", "--iterations", "2", "--run-dir", str(run),
                 "--quiet", "tracking.wandb_mode=disabled"]) == 0
    out = tmp_path / "policy.pt"
    assert main(["export-policy", str(run), "--out", str(out)]) == 0
    payload = torch.load(out, weights_only=True)
    assert set(payload["learner"]) == {"model"} and payload["iteration"] == 2
    full = torch.load(sorted((run / "checkpoints").glob("*.pt"))[-1], weights_only=True)
    for key, value in full["learner"]["model"].items():
        assert torch.equal(payload["learner"]["model"][key], value)
    assert out.stat().st_size < sorted((run / "checkpoints").glob("*.pt"))[-1].stat().st_size
    assert not CheckpointPolicy(str(out), "exported").greedy  # loads as a policy that samples, as in training
    argmax = tmp_path / "argmax.pt"
    assert main(["export-policy", str(run), "--out", str(argmax), "--act", "argmax"]) == 0
    assert "acts by argmax" in capsys.readouterr().out
    policy = CheckpointPolicy(str(argmax))
    env = ReconstructionEnv("procedural:0", policy.config.env)
    observations, _ = env.reset(seed=4)
    policy.reset(env, 4)
    batch = observation_tensors({key: np.stack([observations[a][key] for a in env.agents])
                                 for key in observations[env.agents[0]]})
    most_likely = policy.model(batch)[0].argmax(-1).tolist()
    assert [policy.act(env, observations)[agent] for agent in env.agents] == most_likely
    # --mask-actions: the same weights, and the moves into the scene get no probability where the file runs
    masked = tmp_path / "masked.pt"
    assert main(["export-policy", str(argmax), "--out", str(masked), "--mask-actions"]) == 0
    assert "colliding moves masked" in capsys.readouterr().out
    policy = CheckpointPolicy(str(masked), adopt_inputs=True)
    assert policy.config.env.action_mask and policy.config.policy.action_masking
    for key, value in torch.load(masked, weights_only=True)["learner"]["model"].items():
        assert torch.equal(payload["learner"]["model"][key], value)
    env = ReconstructionEnv("procedural:0", policy.env_config_for(env.config))
    observations, _ = env.reset(seed=4)
    policy.reset(env, 4)
    while env.agents:
        actions = policy.act(env, observations)
        assert all(observations[agent]["action_mask"][action] == 1 for agent, action in actions.items())
        observations, *_ = env.step(actions)


def test_colmar_methods_lists_every_method_the_commands_take(capsys):
    from colmar.baselines import METHODS, check_method

    assert main(["methods"]) == 0
    names = [line.split()[0] for line in capsys.readouterr().out.splitlines()]
    assert set(METHODS) <= set(names) and "ckpt:PATH[@label]" in names
    for name in names:
        if not name.startswith("ckpt:"):
            check_method(name)
