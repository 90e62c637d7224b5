import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from colmar.app.cli import main
from colmar.errors import SceneError
from colmar.scenes import loaders
from colmar.scenes.scene import Scene, SceneParams
from colmar.scenes.spec import parse_scene_spec, parse_scene_specs
from tests.conftest import box_room, shared_scene


def write_ply(mesh: trimesh.Trimesh, path: Path) -> Path:
    path.write_bytes(trimesh.exchange.ply.export_ply(mesh, encoding="binary"))
    return path


def y_up(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The same room stored y-up, as rendering tools write it: (x, y, z) -> (x, z, -y)."""
    vertices = mesh.vertices[:, [0, 2, 1]] * [1, 1, -1]
    return trimesh.Trimesh(vertices, mesh.faces, vertex_colors=mesh.visual.vertex_colors, process=False)


@pytest.mark.parametrize("axis", ["y", "-y", "x", "-x", "z", "-z"])
def test_up_axis_is_rotated_to_z_without_mirroring(axis):
    rotation = loaders.up_axis_rotation(axis)[:3, :3]
    up = np.zeros(3)
    up["xyz".index(axis[-1])] = -1 if axis.startswith("-") else 1
    np.testing.assert_allclose(rotation @ up, [0, 0, 1], atol=1e-12)
    assert np.isclose(np.linalg.det(rotation), 1.0)


def test_y_up_mesh_loads_z_up_with_floor_at_zero(tmp_path):
    room = box_room(size=(4.0, 3.0, 2.5), center=(0.0, 0.0, 1.25))
    path = write_ply(y_up(room), tmp_path / "room.ply")
    mesh = loaders.load_mesh_file(path, up_axis="y", scale=2.0)
    extent = mesh.bounds[1] - mesh.bounds[0]
    np.testing.assert_allclose(extent, [8.0, 6.0, 5.0], atol=1e-6)
    assert abs(mesh.bounds[0, 2]) < 1e-9
    assert mesh.visual.vertex_colors.shape == (len(mesh.vertices), 4)


def test_bad_mesh_files_give_one_clear_error(tmp_path):
    with pytest.raises(SceneError, match="no such file"):
        loaders.read_mesh(tmp_path / "missing.ply")
    corrupt = tmp_path / "corrupt.ply"
    corrupt.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 99\n\x00\x01garbage")
    with pytest.raises(SceneError, match="corrupt.ply: cannot read mesh: corrupt, truncated or not a mesh file"):
        loaders.read_mesh(corrupt)
    empty = tmp_path / "empty.obj"
    empty.write_text("# nothing here\n")
    with pytest.raises(SceneError, match="empty.obj"):
        loaders.read_mesh(empty)
    with pytest.raises(SceneError, match="up axis"):
        loaders.normalize_up_axis("w")


def test_mesh_without_free_space_is_rejected(tmp_path):
    tiny = trimesh.creation.box(extents=(0.2, 0.2, 0.2))
    path = write_ply(tiny, tmp_path / "tiny.ply")
    with pytest.raises(SceneError, match="no free space"):
        parse_scene_spec(str(path))[0].load()


def test_scene_flight_volume_gt_samples_and_start_poses():
    scene = Scene("box", box_room(obstacle=True), SceneParams(gt_max_samples=20_000))
    lo, hi = scene.bounds
    centers = scene.grid.cell_centers()[scene.flight_mask]
    assert len(centers) > 1000
    assert (scene.clearance(centers) >= scene.params.agent_radius - 1e-6).all()
    assert ((centers > lo) & (centers < hi)).all()
    # the obstacle's inside is not part of the flight volume
    assert not scene.in_flight_volume(np.array([[1.5, 1.0, 0.5]]))[0]
    assert len(scene.gt_points) == 20_000
    assert np.abs(scene.renderer.distance(scene.gt_points)).max() < 1e-4  # samples lie on the surface
    poses = scene.sample_start_poses(4, np.random.default_rng(0))
    assert poses.shape == (4, 5)
    assert scene.in_flight_volume(poses[:, :3]).all()
    gaps = np.linalg.norm(poses[:, None, :3] - poses[None, :, :3], axis=-1)[np.triu_indices(4, 1)]
    assert gaps.min() >= 0.5
    again = scene.sample_start_poses(4, np.random.default_rng(0))
    np.testing.assert_array_equal(poses, again)


def test_derived_data_is_cached_by_content(tmp_path, monkeypatch):
    monkeypatch.setenv("COLMAR_CACHE_DIR", str(tmp_path / "cache"))
    first = Scene("box", box_room(), SceneParams(gt_max_samples=5_000))
    files = sorted(p.name for p in (tmp_path / "cache").iterdir())
    assert len(files) == 1  # flight volume (GT samples are computed lazily)
    first.gt_points
    assert len(list((tmp_path / "cache").iterdir())) == 2
    second = Scene("same box, other name", box_room(), SceneParams(gt_max_samples=5_000))
    np.testing.assert_array_equal(first.gt_points, second.gt_points)
    assert len(list((tmp_path / "cache").iterdir())) == 2
    Scene("bigger", box_room(size=(7.0, 5.0, 3.0)), SceneParams(gt_max_samples=5_000))
    assert len(list((tmp_path / "cache").iterdir())) == 3


def test_replica_folder_with_quads(tmp_path):
    folder = tmp_path / "room_0"
    folder.mkdir()
    room = box_room(size=(3.0, 3.0, 2.5), center=(0, 0, 1.25))
    vertices = room.vertices
    # Replica stores quads with colours; write every wall as one quad of its four vertices.
    quads = [np.flatnonzero(np.abs(room.face_normals @ a - 1) < 1e-6) for a in np.vstack([np.eye(3), -np.eye(3)])]
    lines = ["ply", "format ascii 1.0", f"element vertex {len(vertices)}", "property float x", "property float y",
             "property float z", "property uchar red", "property uchar green", "property uchar blue",
             f"element face {len(quads)}", "property list uchar int vertex_indices", "end_header"]
    colors = room.visual.vertex_colors
    lines += [f"{x} {y} {z} {c[0]} {c[1]} {c[2]}" for (x, y, z), c in zip(vertices, colors)]
    for faces in quads:
        a, b, c = room.faces[faces[0]]
        d = (set(room.faces[faces[1]]) - {a, b, c}).pop()
        # order the 4 corners around the quad
        corner = [a, b, c, d]
        centre = vertices[corner].mean(0)
        normal = room.face_normals[faces[0]]
        ref = vertices[a] - centre
        angle = [np.arctan2(np.dot(np.cross(ref, vertices[v] - centre), normal), np.dot(ref, vertices[v] - centre)) for v in corner]
        lines.append("4 " + " ".join(str(corner[i]) for i in np.argsort(angle)))
    (folder / "mesh.ply").write_text("\n".join(lines) + "\n")
    sources = parse_scene_spec(str(folder))
    assert [s.kind for s in sources] == ["replica"]
    scene = sources[0].load(SceneParams(gt_max_samples=2000))
    assert scene.info()["triangles"] == 12
    assert scene.flight_mask.any()


def test_gleam_bench_layout_in_centimetres(tmp_path):
    root = tmp_path / "stage1_512"
    for name in loaders.GLEAM_FOLDERS:
        (root / name).mkdir(parents=True)
    room = box_room(size=(400.0, 300.0, 250.0), center=(0.0, 0.0, 125.0))
    room.export(root / "obj" / "house_7.obj")
    gt = trimesh.sample.sample_surface(room, 3000, seed=1)[0]
    np.save(root / "gt" / "house_7.npy", gt)
    (root / "urdf" / "house_7.urdf").write_text("<robot name='house_7'/>")
    sources = parse_scene_spec(str(root))
    assert [(s.kind, s.name) for s in sources] == [("gleam", "gleam:house_7")]
    scene = sources[0].load()
    np.testing.assert_allclose(scene.bounds, [[-2.0, -1.5, 0.0], [2.0, 1.5, 2.5]], atol=1e-6)
    assert len(scene.gt_points) == 3000
    assert np.abs(scene.renderer.distance(scene.gt_points)).max() < 1e-4


def test_scene_spec_grammar(tmp_path):
    assert [s.seed for s in parse_scene_spec("procedural-train:3")] == [0, 1, 2]
    assert [s.seed for s in parse_scene_spec("procedural-eval:2")] == [1_000_000, 1_000_001]
    one = parse_scene_spec("procedural:7:rooms=1")[0]
    assert (one.seed, one.rooms) == (7, 1)
    path = write_ply(box_room(), tmp_path / "room.ply")
    source = parse_scene_spec(f"{path}:up=-y:scale=0.5")[0]
    assert (source.kind, source.up_axis, source.scale, source.path) == ("mesh", "-y", 0.5, str(path))
    assert parse_scene_spec(str(path), up_axis="y")[0].up_axis == "y"
    write_ply(box_room(size=(5.0, 5.0, 3.0)), tmp_path / "other.ply")
    assert [s.name for s in parse_scene_spec(str(tmp_path))] == ["other", "room"]
    assert len(parse_scene_specs(f"procedural:1,{path},procedural-eval:2")) == 4
    for bad, message in [("procedural:x", "seed must be an integer"), ("procedural-eval:0", "COUNT"),
                         (str(tmp_path / "nope.ply"), "no such file"), (f"{path}:color=red", "unknown option"),
                         (f"{path}:scale=big", "scale must be a number"), ("procedural:1:size=3", "unknown option"),
                         ("procedural:1:rooms=0", r"'procedural:1:rooms=0': rooms must be 1-8, got 0"),
                         ("procedural:1:rooms=50", "rooms must be 1-8, got 50"),
                         ("procedural:-1", r"'procedural:-1': seed must be >= 0, got -1"),
                         ("procedural-train:2000000", r"'procedural-train:2000000': seed count 2000000 would run")]:
        with pytest.raises(SceneError, match=message):
            parse_scene_spec(bad)


def test_cli_scenes_info_json_and_errors(tmp_path, capsys):
    path = write_ply(y_up(box_room()), tmp_path / "room.ply")
    assert main(["scenes", "info", str(path), "--up-axis", "y", "--json"]) == 0
    info = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert {"triangles", "bounds", "flight_volume", "gt_samples"} <= info.keys()
    np.testing.assert_allclose(np.subtract(*info["bounds"][::-1]), [6.0, 5.0, 3.0], atol=1e-6)
    assert main(["scenes", "info", str(path), "--up-axis=-y"]) == 0
    assert main(["scenes", "info", str(path), "--up-axis", "-y"]) == 2
    assert "--up-axis=-y" in capsys.readouterr().err
    assert main(["scenes", "info", str(tmp_path / "missing.ply")]) == 2
    error = capsys.readouterr().err.strip()
    assert error.count("\n") == 0 and "missing.ply" in error
    assert main(["scenes", "info", "procedural:1:rooms=0"]) == 2  # one line, not a traceback
    assert capsys.readouterr().err.strip() == \
        "colmar: error: scene spec 'procedural:1:rooms=0': rooms must be 1-8, got 0"


def test_cli_help_runs_without_heavy_imports():
    result = subprocess.run([sys.executable, "-c", "import sys; from colmar.app.cli import main; "
                             "import contextlib, io\nwith contextlib.redirect_stdout(io.StringIO()):\n"
                             "    try: main(['--help'])\n    except SystemExit: pass\n"
                             "print('open3d' in sys.modules, 'torch' in sys.modules)"], capture_output=True, text=True)
    assert result.stdout.strip() == "False False"


@pytest.mark.shared
@pytest.mark.parametrize("name", ["living-room.ply", "bathroom.ply"])
def test_shared_scenes_load_y_up_with_indoor_flight_volume(name):
    source = parse_scene_spec(str(shared_scene(name)), up_axis="y")[0]
    scene = source.load()
    info = scene.info()
    assert info["triangles"] > 100_000
    assert 1.0 < info["flight_volume"]["cubic_metres"] < 80.0
    centers = scene.grid.cell_centers()[scene.flight_mask]
    # indoors: every flight cell is below a ceiling (the backdrop behind windows is excluded)
    assert np.isfinite(scene.renderer.first_hit(centers, np.tile([0, 0, 1.0], (len(centers), 1)))).all()
    assert info["gt_samples"] == scene.params.gt_max_samples or info["gt_samples"] > 10_000


def test_cli_scenes_generate_writes_the_seeded_scene(tmp_path, capsys):
    out = tmp_path / "scene.ply"
    assert main(["scenes", "generate", "--seed", "5", "--rooms", "2", "--out", str(out)]) == 0
    assert "triangles" in capsys.readouterr().out
    again = tmp_path / "again.ply"
    assert main(["scenes", "generate", "--seed", "5", "--rooms", "2", "--out", str(again)]) == 0
    assert out.read_bytes() == again.read_bytes()
    assert main(["scenes", "info", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["triangles"] > 0


def test_cli_scenes_prepare_fills_the_disk_cache_in_worker_processes(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("COLMAR_CACHE_DIR", str(tmp_path / "cache"))
    spec = "procedural:3:rooms=1"
    assert main(["scenes", "prepare", spec, "--workers", "2", "--json", "env.sensor.width=32",
                 "env.sensor.height=32"]) == 0
    summary = json.loads(capsys.readouterr().out.splitlines()[0])
    assert summary["scene"] == "procedural:3:rooms=1" and 0 < summary["observable"] <= summary["gt_samples"]
    kinds = sorted(path.name.split("-")[0] for path in (tmp_path / "cache").glob("*.npz"))
    assert kinds == ["flight", "gt", "observable"]
    # The env with that sensor reads them: nothing new is computed.
    from colmar.env import EnvConfig, ReconstructionEnv
    from colmar.env.config import SensorConfig
    ReconstructionEnv(spec, EnvConfig(num_agents=1, sensor=SensorConfig(width=32, height=32))).reset(seed=0)
    assert len(list((tmp_path / "cache").glob("*.npz"))) == 3
    assert main(["scenes", "prepare", spec, "--workers", "0"]) == 2
    assert "--workers 0" in capsys.readouterr().err


def test_the_floor_is_found_under_the_flight_volume_whichever_way_the_normals_face():
    from conftest import box_room

    from colmar.scenes.scene import Scene

    assert abs(Scene("box", box_room(obstacle=True)).floor_height) < 1e-6  # outward normals: the floor faces down
    # A 10 cm slab across the floor, 5 cm above and below it: the floor is the slab's top, not the lowest point.
    slab = trimesh.util.concatenate([box_room(), trimesh.creation.box(extents=(6.2, 5.2, 0.1))])
    assert abs(Scene("slab", slab).floor_height - 0.05) < 1e-6
