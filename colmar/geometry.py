"""Poses and pinhole cameras in the conventions of DESIGN.md.

World frame: z up, metres. A pose is (x, y, z, yaw, pitch) with yaw about +z
(0 faces +x) and pitch positive looking up; there is no roll. The camera's
optical frame is OpenCV's (x right, y down, z forward), and an extrinsic is the
4x4 world->camera matrix Open3D expects.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

MAX_PITCH_RAD = np.deg2rad(45.0)


@dataclass(frozen=True)
class Pose:
    """Position in metres, yaw and pitch in radians."""

    x: float
    y: float
    z: float
    yaw: float
    pitch: float = 0.0

    @property
    def position(self) -> np.ndarray:
        return np.array([self.x, self.y, self.z], dtype=np.float64)

    def as_array(self) -> np.ndarray:
        return np.array([self.x, self.y, self.z, self.yaw, self.pitch], dtype=np.float64)

    @staticmethod
    def from_array(values) -> "Pose":
        x, y, z, yaw, pitch = (float(v) for v in values)
        return Pose(x, y, z, yaw, pitch)


def camera_axes(yaw: float, pitch: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World-frame (right, down, forward) unit vectors of a camera at (yaw, pitch)."""
    cy, sy = np.cos(yaw), np.sin(yaw)
    cp, sp = np.cos(pitch), np.sin(pitch)
    right = np.array([sy, -cy, 0.0])
    forward = np.array([cp * cy, cp * sy, sp])
    down = np.cross(forward, right)
    return right, down, forward


def extrinsic_matrix(pose: Pose) -> np.ndarray:
    """4x4 float64 world->camera matrix: rotation rows [right; down; forward], t = -R p."""
    right, down, forward = camera_axes(pose.yaw, pose.pitch)
    rotation = np.stack([right, down, forward])
    extrinsic = np.eye(4)
    extrinsic[:3, :3] = rotation
    extrinsic[:3, 3] = -rotation @ pose.position
    return extrinsic


def extrinsic_matrices(poses: np.ndarray) -> np.ndarray:
    """Vectorised `extrinsic_matrix` for an (N, 5) array of poses -> (N, 4, 4)."""
    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 5)
    yaw, pitch = poses[:, 3], poses[:, 4]
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    right = np.stack([sy, -cy, np.zeros_like(yaw)], axis=1)
    forward = np.stack([cp * cy, cp * sy, sp], axis=1)
    down = np.cross(forward, right)
    rotation = np.stack([right, down, forward], axis=1)
    extrinsic = np.tile(np.eye(4), (len(poses), 1, 1))
    extrinsic[:, :3, :3] = rotation
    extrinsic[:, :3, 3] = -np.einsum("nij,nj->ni", rotation, poses[:, :3])
    return extrinsic


@dataclass(frozen=True)
class PinholeCamera:
    """Square-pixel pinhole camera with a horizontal field of view and a max range."""

    width: int = 64
    height: int = 64
    hfov_deg: float = 90.0
    max_range: float = 8.0

    def __post_init__(self):
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"camera size must be positive, got {self.width}x{self.height}")
        if not 0.0 < self.hfov_deg < 180.0:
            raise ValueError(f"camera hfov_deg must be in (0, 180), got {self.hfov_deg}")
        if self.max_range <= 0.0:
            raise ValueError(f"camera max_range must be positive, got {self.max_range}")

    @property
    def focal(self) -> float:
        return 0.5 * self.width / np.tan(0.5 * np.deg2rad(self.hfov_deg))

    @property
    def intrinsic(self) -> np.ndarray:
        """3x3 float64 K with the principal point at the image centre."""
        f = self.focal
        return np.array([[f, 0.0, 0.5 * self.width], [0.0, f, 0.5 * self.height], [0.0, 0.0, 1.0]])

    @property
    def vfov_rad(self) -> float:
        return 2.0 * np.arctan(0.5 * self.height / self.focal)

    def pixel_rays(self) -> np.ndarray:
        """(H, W, 3) camera-frame rays K^-1 [u+0.5, v+0.5, 1]; scaling by z-depth gives points. Read-only:
        one array per camera shape, shared, because every rendered frame asks for it."""
        return _pixel_rays(self.width, self.height, self.focal)


@lru_cache(maxsize=16)
def _pixel_rays(width: int, height: int, focal: float) -> np.ndarray:
    uu, vv = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    rays = np.stack([(uu - 0.5 * width) / focal, (vv - 0.5 * height) / focal, np.ones_like(uu)], axis=-1)
    rays.setflags(write=False)
    return rays


def backproject(depth: np.ndarray, camera: PinholeCamera, extrinsic: np.ndarray) -> np.ndarray:
    """World points (M, 3) of the valid (> 0) pixels of a z-depth image, in row-major pixel order."""
    valid = depth > 0
    points_cam = camera.pixel_rays()[valid] * depth[valid][:, None]
    rotation, translation = extrinsic[:3, :3], extrinsic[:3, 3]
    return (points_cam - translation) @ rotation


def camera_center(extrinsic: np.ndarray) -> np.ndarray:
    rotation, translation = extrinsic[:3, :3], extrinsic[:3, 3]
    return -rotation.T @ translation
