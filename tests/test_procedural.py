"""Procedural indoor scenes: reproducibility, layout limits, colours, closure, connectivity."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import open3d as o3d
import pytest
import trimesh
from scipy import ndimage

from colmar.app.cli import main
from colmar.errors import SceneError
from colmar.scenes.procedural import (
    EVAL_SEED_START,
    TRAIN_SEED_START,
    eval_seeds,
    generate_procedural_mesh,
    train_seeds,
)

REPO_ROOT = Path(__file__).resolve().parents[1]
CLEARANCE = 0.2
# Offsets keep sample points off wall faces, which lie on round coordinates.
GRID_OFFSET = 0.0123

# (seed, n_rooms) covering every room count, plus seeds with their drawn count.
LAYOUT_CASES = [(11, 1), (12, 2), (13, 3), (14, 4), (15, 5), (16, 6), (17, 7), (18, 8)] + [
    (seed, None) for seed in (0, 1, 2, 3)
]


def ply_bytes(mesh: trimesh.Trimesh) -> bytes:
    return trimesh.exchange.ply.export_ply(mesh, encoding="binary")


def raycasting_scene(mesh: trimesh.Trimesh) -> o3d.t.geometry.RaycastingScene:
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(np.asarray(mesh.vertices, dtype=np.float32)),
        o3d.core.Tensor(np.asarray(mesh.faces, dtype=np.uint32)),
    )
    return scene


def footprint_grid(mesh: trimesh.Trimesh, z: float, step: float) -> tuple[np.ndarray, tuple]:
    """Points on a regular grid over the plan at height z, and the grid's (ny, nx) shape."""
    x0, y0, x1, y1 = mesh.metadata["colmar"]["footprint"]
    xs = np.arange(x0 + GRID_OFFSET, x1, step)
    ys = np.arange(y0 + GRID_OFFSET, y1, step)
    grid_x, grid_y = np.meshgrid(xs, ys)
    points = np.stack([grid_x.ravel(), grid_y.ravel(), np.full(grid_x.size, z)], axis=1)
    return points.astype(np.float32), grid_x.shape


def clearance(scene: o3d.t.geometry.RaycastingScene, points: np.ndarray) -> np.ndarray:
    return scene.compute_distance(o3d.core.Tensor(points)).numpy()


def hit_distance(
    scene: o3d.t.geometry.RaycastingScene, points: np.ndarray, direction: tuple[float, float, float]
) -> np.ndarray:
    """Distance along `direction` to the first surface, inf where nothing is hit."""
    rays = np.concatenate([points, np.broadcast_to(direction, points.shape)], axis=1)
    return scene.cast_rays(o3d.core.Tensor(rays.astype(np.float32)))["t_hit"].numpy()


def first_hit_from_behind(
    scene: o3d.t.geometry.RaycastingScene, points: np.ndarray, direction: tuple[float, float, float]
) -> np.ndarray:
    """Whether the first surface along `direction` faces away (outward normals)."""
    rays = np.concatenate([points, np.broadcast_to(direction, points.shape)], axis=1)
    normals = scene.cast_rays(o3d.core.Tensor(rays.astype(np.float32)))["primitive_normals"]
    return normals.numpy() @ np.asarray(direction, dtype=np.float32) > 0


def indoors(scene: o3d.t.geometry.RaycastingScene, points: np.ndarray) -> np.ndarray:
    up = hit_distance(scene, points, (0.0, 0.0, 1.0))
    down = hit_distance(scene, points, (0.0, 0.0, -1.0))
    return np.isfinite(up) & np.isfinite(down)


# ------------------------------------------------------------ reproducibility


def test_same_seed_gives_identical_ply_bytes():
    assert ply_bytes(generate_procedural_mesh(5)) == ply_bytes(generate_procedural_mesh(5))
    assert ply_bytes(generate_procedural_mesh(5, n_rooms=3)) == ply_bytes(
        generate_procedural_mesh(5, n_rooms=3)
    )


def test_ply_bytes_are_identical_in_another_process():
    seeds = (0, 7, 123)
    here = [hashlib.sha256(ply_bytes(generate_procedural_mesh(s))).hexdigest() for s in seeds]
    script = (
        "import hashlib, trimesh\n"
        "from colmar.scenes.procedural import generate_procedural_mesh\n"
        f"for s in {seeds!r}:\n"
        "    m = generate_procedural_mesh(s)\n"
        "    data = trimesh.exchange.ply.export_ply(m, encoding='binary')\n"
        "    print(hashlib.sha256(data).hexdigest())\n"
    )
    # A different hash seed would expose any set/dict-order dependence.
    env = {**os.environ, "PYTHONHASHSEED": "12345"}
    result = subprocess.run(
        [sys.executable, "-c", script], cwd=REPO_ROOT, env=env,
        capture_output=True, text=True, check=True, timeout=120,
    )
    assert result.stdout.split() == here


def test_different_seeds_give_different_meshes():
    digests = {hashlib.sha256(ply_bytes(generate_procedural_mesh(s))).hexdigest() for s in range(6)}
    assert len(digests) == 6


# --------------------------------------------------------------------- layout


def test_drawn_room_count_is_within_2_to_8():
    counts = [generate_procedural_mesh(seed).metadata["colmar"]["rooms"] for seed in range(20)]
    assert all(2 <= c <= 8 for c in counts)
    assert len(set(counts)) >= 3


@pytest.mark.parametrize("n_rooms", [1, 4, 8])
def test_room_count_override_builds_that_many_rooms(n_rooms):
    mesh = generate_procedural_mesh(21, n_rooms=n_rooms)
    layout = mesh.metadata["colmar"]
    assert layout["rooms"] == n_rooms
    assert len(layout["room_boxes"]) == n_rooms
    # Only room floors reach the slab's underside, one colour per floor.
    slab_bottom = mesh.vertices[:, 2] < -0.1 + 1e-6
    assert len(np.unique(mesh.visual.vertex_colors[slab_bottom], axis=0)) == n_rooms


@pytest.mark.parametrize("seed, n_rooms", LAYOUT_CASES)
def test_floor_height_and_extent_are_plausible(seed, n_rooms):
    mesh = generate_procedural_mesh(seed, n_rooms)
    layout = mesh.metadata["colmar"]
    (x0, y0, z0), (x1, y1, z1) = mesh.bounds
    assert -0.2 <= z0 <= 0.0
    assert 2.4 <= layout["ceiling_height"] <= 3.0
    assert layout["ceiling_height"] < z1 <= 3.2
    assert x1 - x0 <= 20.5 and y1 - y0 <= 20.5
    fx0, fy0, fx1, fy1 = layout["footprint"]
    assert (fx1 - fx0) * (fy1 - fy0) <= 70.0 + 1e-6
    for bx0, by0, bx1, by1 in layout["room_boxes"]:
        # Interiors are cells less a wall thickness; cells are 2.5-5 m a side.
        assert 2.4 - 1e-6 <= bx1 - bx0 <= 4.9 + 1e-6
        assert 2.4 - 1e-6 <= by1 - by0 <= 4.9 + 1e-6
    assert len(mesh.faces) < 20_000


def test_doors_have_door_sizes_and_at_least_join_all_rooms():
    for seed in range(10):
        layout = generate_procedural_mesh(seed).metadata["colmar"]
        assert len(layout["doors"]) >= layout["rooms"] - 1
        for door in layout["doors"]:
            assert 0.9 - 1e-9 <= door["width"] <= 1.1 + 1e-9
            assert door["height"] == pytest.approx(2.1)


# -------------------------------------------------------------------- colours


def test_every_part_has_its_own_colour():
    mesh = generate_procedural_mesh(3)
    colors = mesh.visual.vertex_colors
    assert colors.dtype == np.uint8 and colors.shape == (len(mesh.vertices), 4)
    assert np.all(colors[:, 3] == 255)
    assert len(np.unique(colors, axis=0)) >= 10
    # Parts share no vertices, so no triangle mixes two parts' colours.
    face_colors = colors[mesh.faces]
    assert np.all(face_colors == face_colors[:, :1])


# ----------------------------------------------------------- closure, clutter


@pytest.mark.parametrize("seed, n_rooms", LAYOUT_CASES)
def test_points_indoors_hit_geometry_in_every_direction(seed, n_rooms):
    mesh = generate_procedural_mesh(seed, n_rooms)
    height = mesh.metadata["colmar"]["ceiling_height"]
    scene = raycasting_scene(mesh)
    points, _ = footprint_grid(mesh, z=1.2, step=0.2)
    points = points[clearance(scene, points) >= CLEARANCE]
    assert len(points) >= 50

    up = hit_distance(scene, points, (0.0, 0.0, 1.0))
    down = hit_distance(scene, points, (0.0, 0.0, -1.0))
    assert np.all(np.isfinite(up)) and np.all(np.isfinite(down))
    # The ceiling's underside and the floor's top bound every vertical ray.
    assert np.max(1.2 + up) == pytest.approx(height, abs=1e-4)
    assert np.min(1.2 - down) == pytest.approx(0.0, abs=1e-4)
    assert np.all(1.2 - down >= -1e-4)
    # Closed exterior: no horizontal way out either.
    for angle in np.linspace(0.0, 2 * np.pi, 8, endpoint=False):
        sideways = hit_distance(scene, points, (np.cos(angle), np.sin(angle), 0.0))
        assert np.all(np.isfinite(sideways))


@pytest.mark.parametrize("seed, n_rooms", LAYOUT_CASES)
def test_every_room_has_clutter_below_the_ceiling_margin(seed, n_rooms):
    mesh = generate_procedural_mesh(seed, n_rooms)
    layout = mesh.metadata["colmar"]
    height = layout["ceiling_height"]
    scene = raycasting_scene(mesh)
    assert all(1 <= count <= 5 for count in layout["items_per_room"])
    start = height - 0.02
    for bx0, by0, bx1, by1 in layout["room_boxes"]:
        xs = np.arange(bx0 + GRID_OFFSET, bx1, 0.05)
        ys = np.arange(by0 + GRID_OFFSET, by1, 0.05)
        grid_x, grid_y = np.meshgrid(xs, ys)
        points = np.stack([grid_x.ravel(), grid_y.ravel(), np.full(grid_x.size, start)], axis=1)
        top = start - hit_distance(scene, points.astype(np.float32), (0.0, 0.0, -1.0))
        assert np.max(top) <= height - 0.5 + 1e-4  # nothing reaches within 0.5 m of the ceiling
        assert np.max(top) > 0.3  # something stands on this room's floor


# --------------------------------------------------------------- connectivity


@pytest.mark.parametrize("seed, n_rooms", LAYOUT_CASES)
def test_free_space_is_one_region_through_the_doors(seed, n_rooms):
    mesh = generate_procedural_mesh(seed, n_rooms)
    scene = raycasting_scene(mesh)
    points, shape = footprint_grid(mesh, z=1.0, step=0.1)
    # Unsigned distance cannot tell the hollow of a big cabinet from a room, but a ray
    # from inside a solid first meets a face from behind. (Open3D's parity-based
    # occupancy streaks along box edges, so it is not used.)
    free = (
        (clearance(scene, points) >= CLEARANCE)
        & indoors(scene, points)
        & ~first_hit_from_behind(scene, points, (0.0, 0.0, 1.0))
    )
    labels, _ = ndimage.label(free.reshape(shape))
    labels = labels.ravel()
    sizes = np.bincount(labels)[1:]
    largest = labels == int(np.argmax(sizes)) + 1
    assert sizes.max() >= 0.9 * free.sum()

    # Every room is mostly free and reached by the largest region through its doors.
    for bx0, by0, bx1, by1 in mesh.metadata["colmar"]["room_boxes"]:
        in_room = (
            (points[:, 0] > bx0) & (points[:, 0] < bx1)
            & (points[:, 1] > by0) & (points[:, 1] < by1)
        )
        assert np.sum(free & in_room) >= 0.3 * np.sum(in_room)
        assert np.sum(largest & in_room) >= 0.9 * np.sum(free & in_room)


# ----------------------------------------------------------------- seed splits


def test_seed_splits_are_disjoint_ranges():
    assert TRAIN_SEED_START == 0 and EVAL_SEED_START == 1_000_000
    assert train_seeds(3) == [0, 1, 2]
    assert eval_seeds(2) == [1_000_000, 1_000_001]
    assert not set(train_seeds(50)) & set(eval_seeds(50))


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: generate_procedural_mesh(-1), "seed must be >= 0, got -1"),
        (lambda: generate_procedural_mesh(0, n_rooms=0), "room count must be 1-8, got 0"),
        (lambda: generate_procedural_mesh(0, n_rooms=9), "room count must be 1-8, got 9"),
        (lambda: train_seeds(0), "seed count must be >= 1, got 0"),
        (lambda: eval_seeds(-3), "seed count must be >= 1, got -3"),
        (lambda: train_seeds(EVAL_SEED_START + 1), f"seed count {EVAL_SEED_START + 1} would run into the next split"),
    ],
)
def test_bad_input_raises_scene_error_naming_the_value_and_the_range(call, message):
    with pytest.raises(SceneError, match=message):
        call()


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--seed", "1", "--rooms", "0"], "procedural room count must be 1-8, got 0"),
        (["--seed", "1", "--rooms", "50"], "procedural room count must be 1-8, got 50"),
        (["--seed", "-1"], "procedural seed must be >= 0, got -1"),
    ],
)
def test_cli_generate_rejects_bad_rooms_and_seeds_with_one_line(flags, message, tmp_path, capsys):
    out = tmp_path / "scene.ply"
    assert main(["scenes", "generate", *flags, "--out", str(out)]) == 2
    assert capsys.readouterr().err.strip() == f"colmar: error: {message}"


def test_cli_generate_into_a_folder_is_a_one_line_error(tmp_path, capsys):
    assert main(["scenes", "generate", "--seed", "1", "--rooms", "1", "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err.strip() == f"colmar: error: --out {tmp_path}: a folder; give the mesh file to write"
