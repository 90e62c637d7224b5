import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
os.environ.setdefault("WANDB_MODE", "offline")

_EXIT_STATUS = pytest.StashKey[int]()
SHARED_SCENES = Path(__file__).resolve().parents[1].parent / "shared" / "scenes"


@pytest.hookimpl(tryfirst=True)
def pytest_sessionfinish(session, exitstatus):
    session.config.stash[_EXIT_STATUS] = int(exitstatus)


@pytest.hookimpl(tryfirst=True)
def pytest_unconfigure(config):
    # Once in CI (425 passed, summary printed) the process then died of SIGSEGV in the interpreter's own
    # finalisation, where the native libraries the suite loads (Open3D, torch, Ray's core worker, gsplat)
    # tear down their thread pools in no fixed order; `make test` then failed on a green run. Everything
    # the run writes is written by now, so the finalisation is skipped, with pytest's own exit status.
    if _EXIT_STATUS in config.stash:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(config.stash[_EXIT_STATUS])


@pytest.fixture(autouse=True, scope="session")
def _isolated_cache(tmp_path_factory):
    # Tests never read or write the user's ~/.cache/colmar.
    os.environ["COLMAR_CACHE_DIR"] = str(tmp_path_factory.mktemp("colmar-cache"))


@pytest.fixture
def local_ray(tmp_path_factory):
    """A local Ray whose workers claim their cores among themselves (cluster/affinity.py), not against a
    training that may run beside the tests."""
    import ray

    core_locks = tmp_path_factory.mktemp("core-locks")
    ray.init(address="local", num_cpus=2, include_dashboard=False, namespace="colmar",
             runtime_env={"env_vars": {"COLMAR_CORE_LOCK_DIR": str(core_locks)}})
    yield
    ray.shutdown()


@pytest.fixture
def another_ray():
    """A second, unrelated Ray on this machine for the test's length (someone's own driver, a trainer's
    private Ray): code that finds Ray by looking around, not by an address it was given, must not pick it."""
    code = ("import ray, time; ray.init(address='local', num_cpus=1, include_dashboard=False); "
            "print('up', flush=True); time.sleep(900)")
    other = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True,
                             env={**os.environ, "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"})
    try:
        assert other.stdout.readline().strip() == "up"
        yield
    finally:
        other.send_signal(signal.SIGINT)  # its ray.shutdown at exit stops that Ray, and only that one
        try:
            other.wait(60)
        except subprocess.TimeoutExpired:
            other.kill()


def one_line_error(capsys) -> str:
    """What a command printed to stderr, asserted to be one line."""
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0, err
    return err


def shared_scene(name: str) -> Path:
    path = SHARED_SCENES / name
    if not path.is_file():
        pytest.skip(f"{path} not found: ../shared/scenes is only beside the project's own checkout")
    return path


def box_room(size=(6.0, 5.0, 3.0), center=(0.0, 0.0, 1.5), obstacle: bool = False) -> trimesh.Trimesh:
    """A closed box room seen from inside, each wall its own vertices and colour (z-up, metres)."""
    room = trimesh.creation.box(extents=size)
    room.apply_translation(center)
    parts = []
    palette = np.array([[200, 40, 40], [40, 200, 40], [40, 40, 200], [200, 200, 40], [200, 40, 200], [40, 200, 200]])
    sides = [np.flatnonzero(np.abs(room.face_normals @ axis - 1) < 1e-6) for axis in np.vstack([np.eye(3), -np.eye(3)])]
    for index, side in enumerate(sides):
        part = room.submesh([side], append=True)
        part.visual.vertex_colors = np.append(palette[index], 255)
        parts.append(part)
    if obstacle:
        block = trimesh.creation.box(extents=(0.8, 0.8, 1.0))
        block.apply_translation((1.5, 1.0, 0.5))
        block.visual.vertex_colors = [120, 120, 120, 255]
        parts.append(block)
    return trimesh.util.concatenate(parts)


def tiny_checkpoint(run_dir: Path, *overrides: str) -> Path:
    """A checkpoint after one PPO update of configs/ci.yaml (32x32 depth and map): seconds to make."""
    from colmar.config import load_config
    from colmar.train.config import ExperimentConfig
    from colmar.train.trainer import Trainer

    config = load_config(ExperimentConfig, Path(__file__).resolve().parents[1] / "configs" / "ci.yaml",
                         ["train.iterations=1", "train.checkpoint_every=1", "tracking.wandb_mode=disabled", *overrides])
    Trainer(config, run_dir).run(show_progress=False)
    return run_dir / "checkpoints" / "ckpt_000001.pt"
