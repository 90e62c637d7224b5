"""Precompute every derived artefact of a scene split on all cores: GT samples, flight volume and
observable set, each written to the on-disk scene cache (colmar.scenes.cache).

After this a scene's first use in an env costs a cache read, never an observable-set computation
(seconds per scene) inside a timed training iteration. The artefacts depend on the env config's
agent radius, occupancy cell size and sensor, so the same env config that trains must prepare.
"""

from __future__ import annotations

import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from typing import Callable, Sequence

from colmar.env.config import EnvConfig
from colmar.scenes.spec import SceneSource


def prepare_scene(source: SceneSource, env_config: EnvConfig) -> dict:
    """Build (or read from the disk cache) `source`'s derived artefacts for `env_config`; returns a summary."""
    from colmar.env.reconstruction import camera_of, scene_params_of
    from colmar.metrics import observable_mask
    from colmar.scenes.spec import build_scene

    started = time.perf_counter()
    # Built afresh, not taken from this process's in-memory scenes: every artefact then passes the disk cache.
    scene = build_scene(source, scene_params_of(env_config))
    observable = observable_mask(scene, camera_of(env_config))
    return {"scene": scene.name, "gt_samples": int(len(scene.gt_points)), "observable": int(observable.sum()),
            "flight_cells": int(scene.flight_mask.sum()), "seconds": time.perf_counter() - started}


def prepare_scenes(sources: Sequence[SceneSource], env_config: EnvConfig, workers: int = 1,
                   on_done: Callable[[dict], None] | None = None) -> list[dict]:
    """`prepare_scene` for every source, in `workers` processes (1: in this one); results in source order.

    Processes are spawned, not forked: the caller may hold Ray, torch or Open3D threads.
    """
    def finished(summary: dict) -> dict:
        if on_done is not None:
            on_done(summary)
        return summary

    if workers <= 1 or len(sources) <= 1:
        return [finished(prepare_scene(source, env_config)) for source in sources]
    results: list[dict | None] = [None] * len(sources)
    with ProcessPoolExecutor(max_workers=min(workers, len(sources)), mp_context=get_context("spawn")) as pool:
        futures = {pool.submit(prepare_scene, source, env_config): index for index, source in enumerate(sources)}
        for future in as_completed(futures):
            results[futures[future]] = finished(future.result())
    return results


def prepare_with_progress(sources: Sequence[SceneSource], env_config: EnvConfig, workers: int,
                          show: bool = True, label: str = "preparing scenes") -> list[dict]:
    """`prepare_scenes` with a bar on a terminal, or plain lines on stderr elsewhere (colmar.progress)."""
    import sys

    from colmar.progress import plain_line_due, progress_bar

    with progress_bar(show=show) as progress:
        task = progress.add_task(label, total=len(sources))
        done = 0

        def step(summary: dict) -> None:
            nonlocal done
            done += 1
            progress.update(task, completed=done)
            if plain_line_due(progress, show, done, len(sources)):
                print(f"{label}: {done}/{len(sources)} ({summary['scene']}, {summary['seconds']:.1f} s)",
                      file=sys.stderr, flush=True)

        return prepare_scenes(sources, env_config, workers, step)
