"""What `colmar view PATH` shows: a saved episode, a reconstruction, an evaluation job folder of the
service, or a scene spec; a PATH that is none of them is one ColmarError naming what it takes."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from colmar.errors import ColmarError, SceneError

TAKES = ("a saved episode (`colmar rollout --save-episode`), a reconstruction (`colmar reconstruct --out`), "
         "an evaluation job folder of the service, or a scene spec")


@dataclass(frozen=True)
class ViewTarget:
    kind: str  # "episode" | "reconstruction" | "job" | "scene"
    path: Path | None = None  # the folder, for every kind but "scene"
    scene: object = None  # the SceneSource of a "scene"


def is_episode(folder: Path) -> bool:
    return (folder / "episode.json").is_file()


def is_reconstruction(folder: Path) -> bool:
    return (folder / "gaussians.ply").is_file()


def job_methods(folder: Path) -> list[str]:
    """The methods (folder names, sorted) with a saved episode in a job folder's episodes/."""
    episodes = folder / "episodes"
    return sorted(child.name for child in episodes.iterdir() if is_episode(child)) if episodes.is_dir() else []


def resolve_target(text: str) -> ViewTarget:
    from colmar.scenes.spec import parse_one_scene

    path = Path(text).expanduser()
    if path.is_dir():
        if is_episode(path):
            return ViewTarget("episode", path)
        if is_reconstruction(path):
            return ViewTarget("reconstruction", path)
        if job_methods(path):
            return ViewTarget("job", path)
        if (path / "eval").is_dir():  # a job submitted without --reconstruct saved no episode
            raise ColmarError(f"{path}: an evaluation job without saved episodes (nothing to show: submit it with "
                              f"--reconstruct to save one episode per method)")
    try:
        return ViewTarget("scene", scene=parse_one_scene(text, "view"))
    except SceneError as error:
        raise ColmarError(f"{text}: not {TAKES} ({error})") from None
