"""`colmar view`: the page of a saved episode driven through viser's Python API, a 3DGS fit's test
cameras, the page in headless Chromium (marked `browser`), and the one-line errors."""

import json
import re
import shutil
import socket
import subprocess
import sys

import numpy as np
import pytest

from colmar.app import cli

viser = pytest.importorskip("viser", reason="viser (the `view` extra) is not installed")

from colmar.view.app import build_page  # noqa: E402  (needs viser)
from colmar.view.palette import floor_map_image  # noqa: E402
from colmar.view.targets import ViewTarget, resolve_target  # noqa: E402

CHROMIUM = shutil.which("chromium")
CANVAS_STD_MIN = 8.0  # grey levels; an empty viser canvas is uniform white (std ~0)


@pytest.fixture(scope="module")
def episode_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("view") / "episode"
    assert cli.main(["rollout", "--scene", "procedural:3:rooms=1", "--budget", "6", "--agents", "2",
                     "--save-episode", str(folder)]) == 0
    return folder


@pytest.fixture
def server():
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield server
    server.stop()


def test_step_slider_replays_the_frustums_and_the_scene_tree_names_every_part(server, episode_dir):
    page = build_page(server, resolve_target(str(episode_dir)))
    episode = page.episodes["episode"]
    agents = 2
    for step in (0, 3, 6, 1):
        episode.slider.value = step
        assert episode.shown_frustums == agents * (step + 1)  # the start poses and one view per step
    pose_before = episode.poses[0].position.copy()
    floor_before = episode.floor_map.image.copy()
    episode.slider.value = 6
    assert not np.allclose(pose_before, episode.poses[0].position)  # the pose follows the step
    # The floor shows the team map at the step: more of it known after 6 steps than after 1.
    unknown = np.all(episode.floor_map.image == 255, axis=-1).mean()
    assert unknown < np.all(floor_before == 255, axis=-1).mean()
    codes = episode.episode.floor_maps.codes
    assert len(codes) == 7 and np.array_equal(episode.floor_map.image, floor_map_image(codes[6]))
    names = ["/scene_mesh", "/tsdf_mesh", "/trajectories/agent_0", "/trajectories/agent_1",
             "/frustums/step_000_agent_0", "/frustums/step_006_agent_1", "/floor_map"]
    assert all(server.scene.get_handle_by_name(name) is not None for name in names)
    episode.select_view(3)  # what a click on that frustum does
    assert "agent 1 at step 1" in episode.view_caption.content
    assert np.array_equal(episode.rgb.image, episode.episode.rgb[3])


def test_a_fit_shows_its_splats_and_its_test_cameras_coloured_by_psnr(server, episode_dir, tmp_path):
    from colmar.splat.export import save_ply

    count = 50
    rng = np.random.default_rng(0)
    save_ply({"means": rng.uniform(0, 3, (count, 3)), "scales": np.full((count, 3), -3.0),
              "quats": np.tile([1.0, 0, 0, 0], (count, 1)), "opacities": np.zeros(count),
              "sh0": rng.normal(size=(count, 1, 3))}, tmp_path / "gaussians.ply")
    with np.load(episode_dir / "test_views.npz") as arrays:
        test_count = len(arrays["extrinsics"])
    psnr = list(np.linspace(12.0, 30.0, test_count).round(2))
    (tmp_path / "metrics.json").write_text(json.dumps({"psnr": 20.0, "gaussians": count, "psnr_per_test_view": psnr}))
    camera = json.loads((episode_dir / "episode.json").read_text())["camera"]
    height, width = camera["height"], camera["width"]
    errors = rng.integers(0, 256, (test_count, height, width, 3), dtype=np.uint8)
    comparison = rng.integers(0, 256, (test_count, height, 2 * width, 3), dtype=np.uint8)
    np.savez_compressed(tmp_path / "test_renders.npz", comparison=comparison, errors=errors)  # as reconstruct writes it
    page = build_page(server, ViewTarget("reconstruction", tmp_path), episode_dir)
    fit = page.fits["reconstruction"]
    assert server.scene.get_handle_by_name("/gaussians") is not None
    assert len(fit.test_cameras) == test_count
    worst, best = fit.test_cameras[0].color, fit.test_cameras[-1].color
    assert worst[0] > worst[1] and best[1] > best[0]  # red the worst view, green the best
    fit.select_view(5)
    assert f"PSNR {psnr[5]} dB" in fit.view_caption.content
    assert np.array_equal(fit.error.image, errors[5]) and np.array_equal(fit.comparison.image, comparison[5])


def test_a_job_switches_between_its_methods_episodes(server, episode_dir, tmp_path):
    for method in ("random", "greedy"):
        shutil.copytree(episode_dir, tmp_path / "episodes" / method)
    meta = json.loads((episode_dir / "episode.json").read_text())["metrics"]
    curve = [10.0, 20.0, 30.0, 35.0, 40.0, 45.0]
    (tmp_path / "eval").mkdir()
    (tmp_path / "eval" / "curves.jsonl").write_text(json.dumps({**meta, "coverage_curve": curve}) + "\n")
    page = build_page(server, resolve_target(str(tmp_path)))
    assert set(page.episodes) == {"random", "greedy"} and page.method.value == "greedy"
    assert page.episodes["random"].shown_frustums == 0 and page.episodes["greedy"].shown_frustums == 14
    page.method.value = "random"
    assert page.episodes["greedy"].shown_frustums == 0 and page.episodes["random"].shown_frustums == 14
    page.episodes["random"].slider.value = 2  # the episode's method is random: its curve is recorded
    assert "coverage so far 20.0 %" in page.episodes["random"].progress.content


def test_a_real_service_jobs_folder_shows_each_methods_episode_curve_and_fit(server, tmp_path):
    """Issue 20: the folder the service's runner writes (not one assembled by hand) is viewable as a job."""
    from colmar.config import to_dict
    from colmar.env import EnvConfig
    from services.jobs import make_spec
    from services.runner import run_job

    env = to_dict(EnvConfig(num_agents=2, budget=6))
    spec = make_spec(methods="random,greedy", scenes="procedural:3:rooms=1", agents="2", budgets="6", seeds="1",
                     env=env, reconstruct="all", splat_iterations=10)
    job_dir = tmp_path / "jobs" / "view-job"
    run_job("view-job", spec, job_dir, {"wandb_mode": "disabled"})
    page = build_page(server, resolve_target(str(job_dir)))
    assert set(page.episodes) == set(page.fits) == {"random", "greedy"}
    curves = {json.loads(line)["method"]: json.loads(line)["coverage_curve"]
              for line in (job_dir / "eval" / "curves.jsonl").read_text().splitlines()}
    for method in ("random", "greedy"):
        page.method.value = method
        assert page.episodes[method].shown_frustums > 0
        assert all(page.episodes[other].shown_frustums == 0 for other in page.episodes if other != method)
        page.episodes[method].slider.value = 3  # the job's evaluation curve of this very episode
        assert f"coverage so far {curves[method][2]:.1f} %" in page.episodes[method].progress.content
        assert len(page.fits[method].test_cameras) > 0


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _start_view(path, port: int) -> tuple[subprocess.Popen, str]:
    """`colmar view PATH` as a subprocess, once its URL line is out."""
    process = subprocess.Popen([sys.executable, "-m", "colmar", "view", str(path), "--port", str(port)],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    line = process.stdout.readline()  # blocks until the page is built and served, or the command failed
    match = re.search(r"http://\S+", line)
    if not match:
        process.kill()
        pytest.fail(f"colmar view printed no URL: {line!r}{process.stdout.read()}")
    return process, match.group(0)


@pytest.mark.browser
def test_the_page_draws_the_episode_in_headless_chromium(episode_dir, tmp_path):
    if CHROMIUM is None:
        pytest.skip("Debian's chromium is not installed (deploy/bootstrap.sh installs it)")
    pytest.importorskip("playwright.sync_api", reason="playwright (the `dev` extra) is not installed")
    from PIL import Image

    from colmar.view.browser import screenshot_page

    process, url = _start_view(episode_dir, _free_port())
    try:
        shot, tree = screenshot_page(CHROMIUM, url, tmp_path / "page.png", ready_text="step 6 of 6")
    finally:
        process.send_signal(2)  # Ctrl-C
        output, _ = process.communicate(timeout=20)
    canvas = np.asarray(Image.open(shot).convert("L"), np.float32)[:, :900]  # left of the GUI panel
    assert canvas.std() > CANVAS_STD_MIN
    for name in ("scene_mesh", "trajectories", "frustums"):
        assert f"/{name}" in tree
    assert process.returncode == 0 and "stopped" in output


def test_a_bad_path_is_one_line_and_exit_code_2(capsys):
    assert cli.main(["view", "/no/such/episode", "--port", "0"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("colmar: error: /no/such/episode: not a saved episode")


def test_a_port_in_use_is_one_line_naming_it(capsys):
    with socket.create_server(("127.0.0.1", 0)) as taken:
        port = taken.getsockname()[1]
        assert cli.main(["view", "procedural:3", "--port", str(port)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and f"port {port} is in use" in lines[0]
