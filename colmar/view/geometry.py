"""Poses and Gaussians in viser's terms. viser places a camera by its camera->world rotation (wxyz)
and position, in OpenCV's optical frame as COLMAR's extrinsics are (x right, y down, z forward)."""

from __future__ import annotations

import numpy as np


def quaternion_from_matrix(rotation: np.ndarray) -> np.ndarray:
    """(4,) unit wxyz of a 3x3 rotation (Shepperd's method: stable for every angle)."""
    m = rotation
    trace = np.trace(m)
    if trace > 0:
        s = 2.0 * np.sqrt(1.0 + trace)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    q = np.asarray(q)
    return q / np.linalg.norm(q)


def camera_pose(extrinsic: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(wxyz (4,), position (3,)) of the camera of a 4x4 world->camera extrinsic."""
    rotation, translation = extrinsic[:3, :3], extrinsic[:3, 3]
    return quaternion_from_matrix(rotation.T), -rotation.T @ translation


def rotation_matrices(quats: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations of (N, 4) unit wxyz quaternions."""
    w, x, y, z = quats.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=1)


def gaussian_covariances(scales: np.ndarray, quats: np.ndarray) -> np.ndarray:
    """(N, 3, 3) world covariances R diag(s^2) R^T of Gaussians with (N, 3) standard deviations and
    (N, 4) unit wxyz orientations: what viser's splat renderer takes."""
    rotations = rotation_matrices(quats)
    return (rotations * scales[:, None, :] ** 2) @ rotations.transpose(0, 2, 1)


def without_ceiling(mesh):
    """The mesh less its ceiling, so that a view from above looks into the rooms (a doll's house): the
    faces wholly at or above the lowest downward-facing surface of the mesh's top 40 % (the ceiling's
    underside). A mesh with no such surface is returned as it is."""
    heights = mesh.triangles_center[:, 2]
    low, high = mesh.bounds[:, 2]
    undersides = (mesh.face_normals[:, 2] < -0.9) & (heights > low + 0.6 * (high - low))
    if not undersides.any():
        return mesh
    cut = heights[undersides].min() - 0.01  # metres: the underside itself goes too
    keep = ~(mesh.vertices[mesh.faces][:, :, 2] >= cut).all(axis=1)
    opened = mesh.copy()
    opened.update_faces(keep)
    opened.remove_unreferenced_vertices()
    return opened
