"""Mesh loaders: any file trimesh reads, Replica's mesh.ply and the GLEAM-Bench layout.

Every loader returns a z-up, metric trimesh with per-vertex RGBA colours and the
floor at z = 0, and turns library exceptions into a `SceneError` naming the file.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import trimesh

from colmar.errors import SceneError, SceneWarning

UP_AXES = ("x", "-x", "y", "-y", "z", "-z")
MESH_SUFFIXES = (".ply", ".obj", ".glb", ".gltf", ".off", ".stl")
GLEAM_FOLDERS = ("obj", "gt", "urdf")
GLEAM_SCALE = 0.01  # GLEAM-Bench meshes are in centimetres
DEFAULT_GREY = np.array([180, 180, 180, 255], dtype=np.uint8)


def normalize_up_axis(axis: str) -> str:
    value = axis.strip().lower().lstrip("+")
    if value not in UP_AXES:
        raise SceneError(f"up axis {axis!r} is not one of {', '.join(UP_AXES)} (negative axes: --up-axis=-y)")
    return value


# A quarter or half turn about a horizontal coordinate axis, so the other two axes keep
# their meaning (a y-up mesh keeps its x axis: (x, y, z) -> (x, -z, y)).
_UP_TURNS = {"z": (0.0, "x"), "-z": (np.pi, "x"), "y": (np.pi / 2, "x"), "-y": (-np.pi / 2, "x"),
             "x": (-np.pi / 2, "y"), "-x": (np.pi / 2, "y")}


def up_axis_rotation(axis: str) -> np.ndarray:
    """4x4 rotation taking the mesh's up axis to +z (a proper rotation, never a mirror)."""
    angle, about = _UP_TURNS[normalize_up_axis(axis)]
    return trimesh.transformations.rotation_matrix(angle, np.eye(3)["xyz".index(about)])


def read_mesh(path: str | Path) -> trimesh.Trimesh:
    path = Path(path)
    if not path.exists():
        raise SceneError(f"{path}: no such file")
    if path.is_dir():
        raise SceneError(f"{path}: is a folder, not a mesh file")
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as error:  # trimesh raises many types for corrupt files
        raise SceneError(f"{path}: cannot read mesh: corrupt, truncated or not a mesh file "
                         f"({type(error).__name__}: {error})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.vertices) == 0:
        raise SceneError(f"{path}: not a mesh: no vertices found (is it really a {path.suffix or 'mesh'} file?)")
    if len(mesh.faces) == 0:
        raise SceneError(f"{path}: mesh is empty ({len(mesh.vertices):,} vertices, no triangles)")
    if not np.isfinite(mesh.vertices).all():
        raise SceneError(f"{path}: mesh has non-finite vertex coordinates")
    return mesh


def vertex_colors_of(mesh: trimesh.Trimesh) -> np.ndarray:
    """(V, 4) uint8 colours: vertex colours, else baked from texture/material, else grey."""
    try:
        visual = mesh.visual if mesh.visual.kind == "vertex" else mesh.visual.to_color()
        colors = np.asarray(visual.vertex_colors, dtype=np.uint8)
        if colors.shape == (len(mesh.vertices), 4):
            return colors
    except Exception:  # texture that cannot be baked: fall back to grey below
        pass
    return np.tile(DEFAULT_GREY, (len(mesh.vertices), 1))


def normalize_mesh(mesh: trimesh.Trimesh, up_axis: str = "z", scale: float = 1.0,
                   floor_to_zero: bool = True) -> trimesh.Trimesh:
    """Scale to metres, rotate the up axis to +z and (unless the layout fixes it) lowest point to z = 0."""
    if not scale > 0:
        raise SceneError(f"scale must be positive, got {scale}")
    colors = vertex_colors_of(mesh)
    vertices = np.asarray(mesh.vertices, dtype=np.float64) * scale
    rotation = up_axis_rotation(up_axis)[:3, :3]
    vertices = vertices @ rotation.T
    if floor_to_zero:
        vertices[:, 2] -= vertices[:, 2].min()
    return trimesh.Trimesh(vertices=vertices, faces=np.asarray(mesh.faces), vertex_colors=colors, process=False)


def axis_aligned_areas(mesh: trimesh.Trimesh) -> np.ndarray:
    """(3,) m^2 of faces whose normal lies within 25 deg of the x, y and z axis (either sign)."""
    normals, areas = mesh.face_normals, mesh.area_faces
    return np.array([areas[np.abs(normals[:, k]) > 0.9].sum() for k in range(3)])


def up_axis_doubt(mesh: trimesh.Trimesh, up_axis: str) -> str | None:
    """Why `up_axis` looks wrong for this room, or None. Floor, ceiling and the tops of furniture face
    along the up axis and outweigh the walls facing along either horizontal axis (measured on the
    shared rooms, y-up: 57 vs 49 and 34 m^2; 51 vs 36 and 18 m^2). A corridor narrower than it is tall
    can fool this: it is a warning, not a refusal. The sign of the axis cannot be told this way."""
    areas = axis_aligned_areas(mesh)
    claimed = "xyz".index(normalize_up_axis(up_axis)[-1])
    likely = int(np.argmax(areas))
    if likely == claimed or areas[likely] < 1.1 * areas[claimed]:
        return None
    axis = "xyz"[likely]
    return (f"up axis {up_axis} looks wrong: {areas[likely]:.0f} m^2 of its surface faces along {axis} against "
            f"{areas[claimed]:.0f} m^2 along {up_axis.lstrip('-')}, as floors and ceilings do; the mesh looks "
            f"{axis}-up (--up-axis {axis}, or --up-axis=-{axis} if it is upside down)")


def load_mesh_file(path: str | Path, up_axis: str = "z", scale: float = 1.0) -> trimesh.Trimesh:
    mesh = read_mesh(path)
    doubt = up_axis_doubt(mesh, up_axis)
    if doubt:
        warnings.warn(f"{path}: {doubt}", SceneWarning, stacklevel=2)
    return normalize_mesh(mesh, up_axis, scale)


def is_replica_folder(path: Path) -> bool:
    return path.is_dir() and (path / "mesh.ply").is_file()


def is_gleam_root(path: Path) -> bool:
    return path.is_dir() and all((path / name).is_dir() for name in GLEAM_FOLDERS)


def gleam_scene_files(root: Path) -> list[Path]:
    files = sorted(p for p in (root / "obj").iterdir() if p.suffix.lower() in MESH_SUFFIXES)
    if not files:
        raise SceneError(f"{root / 'obj'}: GLEAM-Bench folder holds no meshes")
    return files


def gleam_gt_points(obj_path: Path) -> np.ndarray | None:
    """GT surface points of a GLEAM-Bench scene (gt/<name>.{ply,npy,npz,txt}) in metres, if present."""
    gt_folder = obj_path.parent.parent / "gt"
    for suffix in (".ply", ".npy", ".npz", ".txt", ".xyz"):
        candidate = gt_folder / (obj_path.stem + suffix)
        if candidate.is_file():
            try:
                if suffix == ".ply":
                    points = np.asarray(trimesh.load(candidate, process=False).vertices)
                elif suffix == ".npy":
                    points = np.load(candidate, allow_pickle=False)
                elif suffix == ".npz":
                    with np.load(candidate, allow_pickle=False) as data:
                        points = data[data.files[0]]
                else:
                    points = np.loadtxt(candidate)
            except Exception as error:
                raise SceneError(f"{candidate}: cannot read GT points ({type(error).__name__}: {error})") from None
            points = np.asarray(points, dtype=np.float64)
            if points.ndim != 2 or points.shape[1] < 3 or len(points) == 0:
                raise SceneError(f"{candidate}: GT points must be an (N, 3) array, got shape {points.shape}")
            return points[:, :3] * GLEAM_SCALE
    return None
