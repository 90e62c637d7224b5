"""The page of a `colmar view` target, and the server that serves it: loopback by default, one line
with its URL, Ctrl-C stops it. A port in use is one ColmarError naming it, before anything loads."""

from __future__ import annotations

import contextlib
import errno
import io
import socket
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from colmar.errors import ColmarError, SceneError
from colmar.view.targets import ViewTarget, resolve_target


@dataclass
class Page:
    """What a page shows, for driving it from Python: episodes and fits by name, the shared scene mesh,
    and the method switch of an evaluation job."""

    episodes: dict = field(default_factory=dict)  # name -> EpisodeScene
    fits: dict = field(default_factory=dict)  # name -> SplatScene
    scene_mesh: object = None
    method: object = None  # the job's method dropdown


def build_page(server, target: ViewTarget, episode_folder: Path | None = None) -> Page:
    """Fill `server`'s scene and GUI with `target`; `episode_folder` gives a reconstruction's test cameras."""
    from colmar.view import data
    from colmar.view.episode_scene import EpisodeScene
    from colmar.view.splat_scene import SplatScene

    page = Page()
    if target.kind == "scene":
        page.scene_mesh = _add_scene_mesh(server, target.scene)
    elif target.kind == "episode":
        episode = data.load_episode(target.path)
        page.scene_mesh = _add_scene_mesh(server, episode.scene)
        page.episodes["episode"] = EpisodeScene(server, episode, "")
    elif target.kind == "reconstruction":
        fit = data.load_reconstruction(target.path, episode_folder)
        page.fits["reconstruction"] = SplatScene(server, fit, "")
        _look_at(server, fit.means.min(axis=0), fit.means.max(axis=0))
    else:
        job = data.load_job(target.path)
        page.scene_mesh = _add_scene_mesh(server, next(iter(job.episodes.values())).scene)
        for method, episode in job.episodes.items():
            page.episodes[method] = EpisodeScene(server, episode, f"/{method}")
            if method in job.reconstructions:
                page.fits[method] = SplatScene(server, job.reconstructions[method], f"/{method}/splats")
        page.method = _add_method_switch(server, page)
    if page.scene_mesh is not None:
        with server.gui.add_folder("scene"):
            toggle = server.gui.add_checkbox("scene mesh", initial_value=True)
            toggle.on_update(lambda _: setattr(page.scene_mesh, "visible", toggle.value))
    return page


def _add_scene_mesh(server, source):
    """The scene's mesh at `/scene_mesh`, the camera looking down on it; None (with a warning line) where
    it cannot be loaded, e.g. an episode whose mesh file is not on this machine."""
    try:
        scene = source.load()
    except SceneError as error:
        print(f"colmar view: warning: the scene mesh is not shown ({error})", file=sys.stderr)
        return None
    from colmar.view.geometry import without_ceiling

    _look_at(server, *scene.bounds)
    return server.scene.add_mesh_trimesh("/scene_mesh", without_ceiling(scene.mesh))


def _look_at(server, low: np.ndarray, high: np.ndarray) -> None:
    """Start browsers looking down at the box [low, high] from above one side, whole in view."""
    center, size = (low + high) / 2, float(np.linalg.norm(high - low))
    server.initial_camera.look_at = center
    server.initial_camera.position = center + np.array([0.0, -0.45, 0.75]) * size


def _add_method_switch(server, page: Page):
    """An evaluation job's dropdown: the chosen method's episode and fit are shown, the others hidden."""
    methods = list(page.episodes)

    def show(method: str) -> None:
        for name in methods:
            page.episodes[name].set_visible(name == method)
            if name in page.fits:
                page.fits[name].set_visible(name == method)

    dropdown = server.gui.add_dropdown("method", methods, initial_value=methods[0], order=-1.0)
    dropdown.on_update(lambda _: show(dropdown.value))
    show(methods[0])
    return dropdown


def check_port_free(host: str, port: int) -> None:
    """One ColmarError naming the port when it is taken (viser itself would quietly take the next one)."""
    if port == 0:  # any free port
        return
    try:
        with socket.create_server((host, port)):
            pass
    except OSError as error:
        if error.errno == errno.EADDRINUSE:
            raise ColmarError(f"port {port} is in use on {host} (another `colmar view`?); pick another with "
                              f"--port, or --port 0 for any free one") from None
        raise ColmarError(f"cannot listen on {host}:{port} ({error.strerror or error})") from None


def page_url(host: str, port: int) -> str:
    shown = socket.gethostname() if host in ("0.0.0.0", "::", "") else host
    return f"http://{'[' + shown + ']' if ':' in shown else shown}:{port}"


def serve(path: str, host: str = "127.0.0.1", port: int = 8080, episode_folder: str | None = None) -> int:
    """Serve the page of `path` until Ctrl-C; returns 0 once stopped."""
    try:
        import viser
    except ImportError as error:
        raise ColmarError(f"`colmar view` needs viser, COLMAR's `view` extra ({error}); install it with "
                          f"`pip install -e '.[view]'` (`make setup` does)") from None
    check_port_free(host, port)
    target = resolve_target(path)
    if episode_folder is not None and target.kind != "reconstruction":
        raise ColmarError(f"--episode gives a reconstruction's test cameras; {path} is a {target.kind}")
    # viser prints a banner of its own on start and a line on stop: this command's one line says it all.
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host=host, port=port, label="COLMAR", verbose=False)
    try:
        if port and server.get_port() != port:  # taken between the check and the bind
            raise ColmarError(f"port {port} is in use on {host}; pick another with --port")
        build_page(server, target, Path(episode_folder) if episode_folder else None)
        print(f"colmar view: {target.kind} {path} at {page_url(host, server.get_port())} (Ctrl-C stops)",
              flush=True)
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        print("colmar view: stopped", flush=True)
        return 0
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()
