"""The one scene-spec grammar every command uses (DESIGN.md, Datasets).

    procedural:SEED[:rooms=N]      one generated scene
    procedural-train:COUNT         the first COUNT scenes of the train split
    procedural-eval:COUNT          the first COUNT scenes of the eval split
    PATH[:up=AXIS][:scale=S]       a mesh file, a Replica scene folder, a GLEAM-Bench
                                   root, or a folder of meshes
Several specs are joined with commas.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from colmar.errors import SceneError
from colmar.scenes import loaders, procedural
from colmar.scenes.scene import Scene, SceneParams


@dataclass(frozen=True)
class SceneSource:
    """Where a scene comes from; cheap to pass around and to send to workers."""

    kind: str  # "procedural" | "mesh" | "replica" | "gleam"
    name: str
    path: str | None = None
    seed: int | None = None
    rooms: int | None = None
    up_axis: str = "z"
    scale: float = 1.0

    def load(self, params: SceneParams = SceneParams()) -> Scene:
        return load_scene(self, params)


def _int_value(text: str, what: str, spec: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise SceneError(f"scene spec {spec!r}: {what} must be an integer, got {text!r}") from None


def _procedural(spec: str, body: str) -> list[SceneSource]:
    seed_text, *options = body.split(":")
    seed = _int_value(seed_text, "seed", spec)
    if seed < 0:
        raise SceneError(f"scene spec {spec!r}: seed must be >= 0, got {seed}")
    rooms = None
    for option in options:
        key, _, value = option.partition("=")
        if key != "rooms":
            raise SceneError(f"scene spec {spec!r}: unknown option {key!r} (procedural takes rooms=N)")
        rooms = _int_value(value, "rooms", spec)
        if not procedural.MIN_ROOMS <= rooms <= procedural.MAX_ROOMS:
            raise SceneError(f"scene spec {spec!r}: rooms must be {procedural.MIN_ROOMS}-{procedural.MAX_ROOMS}, "
                             f"got {rooms}")
    return [SceneSource("procedural", spec if rooms else f"procedural:{seed}", seed=seed, rooms=rooms)]


def _split(spec: str, body: str, seeds) -> list[SceneSource]:
    count = _int_value(body, "COUNT", spec)
    if count < 1:
        raise SceneError(f"scene spec {spec!r}: COUNT must be >= 1")
    try:
        split_seeds = seeds(count)
    except SceneError as error:  # COUNT past the end of the split
        raise SceneError(f"scene spec {spec!r}: {error}") from None
    return [SceneSource("procedural", f"procedural:{seed}", seed=seed) for seed in split_seeds]


def _path_options(spec: str) -> tuple[str, str | None, float | None]:
    path, up_axis, scale = spec, None, None
    while True:
        head, sep, tail = path.rpartition(":")
        if not sep or "=" not in tail:
            return path, up_axis, scale
        key, _, value = tail.partition("=")
        if key == "up":
            up_axis = loaders.normalize_up_axis(value)
        elif key == "scale":
            try:
                scale = float(value)
            except ValueError:
                raise SceneError(f"scene spec {spec!r}: scale must be a number, got {value!r}") from None
        else:
            raise SceneError(f"scene spec {spec!r}: unknown option {key!r} (paths take up=AXIS and scale=S)")
        path = head


def _path(spec: str, up_axis: str | None, scale: float | None) -> list[SceneSource]:
    raw_path, spec_up, spec_scale = _path_options(spec)
    up_axis, scale = spec_up or up_axis, spec_scale if spec_scale is not None else scale
    path = Path(raw_path).expanduser()
    if not path.exists():
        raise SceneError(f"{path}: no such file or folder (scene spec {spec!r})")
    if loaders.is_gleam_root(path):
        return [SceneSource("gleam", f"gleam:{p.stem}", str(p), up_axis=up_axis or "z",
                            scale=scale or loaders.GLEAM_SCALE) for p in loaders.gleam_scene_files(path)]
    if loaders.is_replica_folder(path):
        return [SceneSource("replica", path.name, str(path / "mesh.ply"), up_axis=up_axis or "z", scale=scale or 1.0)]
    if path.is_dir():
        sources = []
        for child in sorted(path.iterdir()):
            if loaders.is_replica_folder(child) or child.suffix.lower() in loaders.MESH_SUFFIXES:
                sources.extend(_path(str(child), up_axis, scale))
        if not sources:
            raise SceneError(f"{path}: folder holds no meshes ({', '.join(loaders.MESH_SUFFIXES)})")
        return sources
    kind = "gleam" if path.parent.name == "obj" and loaders.is_gleam_root(path.parent.parent) else "mesh"
    default_scale = loaders.GLEAM_SCALE if kind == "gleam" else 1.0
    return [SceneSource(kind, path.stem, str(path), up_axis=up_axis or "z",
                        scale=scale if scale is not None else default_scale)]


def parse_scene_spec(spec: str, up_axis: str | None = None, scale: float | None = None) -> list[SceneSource]:
    """Scene sources of one spec; `up_axis`/`scale` are the CLI shorthands for a single path."""
    spec = spec.strip()
    if not spec:
        raise SceneError("empty scene spec")
    kind, sep, body = spec.partition(":")
    if sep and kind == "procedural":
        return _procedural(spec, body)
    if sep and kind == "procedural-train":
        return _split(spec, body, procedural.train_seeds)
    if sep and kind == "procedural-eval":
        return _split(spec, body, procedural.eval_seeds)
    return _path(spec, up_axis, scale)


def parse_scene_specs(specs: str, up_axis: str | None = None, scale: float | None = None) -> list[SceneSource]:
    """Comma-separated specs, in order."""
    return [source for spec in specs.split(",") if spec.strip() for source in parse_scene_spec(spec, up_axis, scale)]


def parse_one_scene(spec: str, command: str, up_axis: str | None = None, scale: float | None = None) -> SceneSource:
    """The one scene of a command that runs one (`rollout`, `bench env`); a spec naming several is refused."""
    sources = parse_scene_specs(spec, up_axis, scale)
    if len(sources) != 1:
        raise SceneError(f"--scene {spec}: names {len(sources)} scenes; `colmar {command}` runs one (e.g. "
                         f"--scene {sources[0].name if sources else 'procedural:0'}); `colmar evaluate --scenes` "
                         f"takes a list")
    return sources[0]


def build_scene(source: SceneSource, params: SceneParams = SceneParams()) -> Scene:
    """Build the scene a source names, afresh; its derived assets are read from (or written to) the disk cache."""
    if source.kind == "procedural":
        mesh = procedural.generate_procedural_mesh(source.seed, n_rooms=source.rooms)
        return Scene(source.name, mesh, params)
    if source.kind == "gleam":
        mesh = loaders.normalize_mesh(loaders.read_mesh(source.path), source.up_axis, source.scale, floor_to_zero=False)
        return Scene(source.name, mesh, params, gt_points=loaders.gleam_gt_points(Path(source.path)))
    mesh = loaders.load_mesh_file(source.path, source.up_axis, source.scale)
    return Scene(source.name, mesh, params)


# The last few scenes of this process, built once (`SceneSource.load`).
load_scene = lru_cache(maxsize=8)(build_scene)
