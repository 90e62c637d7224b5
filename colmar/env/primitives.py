"""The discrete motion primitives, in the agent's yaw-aligned frame (DESIGN.md, Actions)."""

from __future__ import annotations

import numpy as np

# (forward, left, up) translation in steps, (yaw, pitch) rotation in steps.
PRIMITIVES: tuple[tuple[str, tuple[int, int, int], tuple[int, int]], ...] = (
    ("forward", (1, 0, 0), (0, 0)),
    ("backward", (-1, 0, 0), (0, 0)),
    ("left", (0, 1, 0), (0, 0)),
    ("right", (0, -1, 0), (0, 0)),
    ("up", (0, 0, 1), (0, 0)),
    ("down", (0, 0, -1), (0, 0)),
    ("yaw_left", (0, 0, 0), (1, 0)),
    ("yaw_right", (0, 0, 0), (-1, 0)),
    ("pitch_up", (0, 0, 0), (0, 1)),
    ("pitch_down", (0, 0, 0), (0, -1)),
    ("stay", (0, 0, 0), (0, 0)),
)
TRANSLATIONS = np.array([p[1] for p in PRIMITIVES], dtype=np.float64)
ROTATIONS = np.array([p[2] for p in PRIMITIVES], dtype=np.float64)
IS_TRANSLATION = np.abs(TRANSLATIONS).sum(axis=1) > 0


def num_primitives(stay_action: bool) -> int:
    return len(PRIMITIVES) if stay_action else len(PRIMITIVES) - 1


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def apply_primitives(poses: np.ndarray, actions: np.ndarray, translation_step: float, rotation_step: float,
                     max_pitch: float) -> np.ndarray:
    """Proposed (N, 5) poses after each agent's primitive; translations stay horizontal in the yaw frame."""
    poses = np.asarray(poses, dtype=np.float64)
    actions = np.asarray(actions, dtype=np.int64)
    steps = TRANSLATIONS[actions] * translation_step
    yaw = poses[:, 3]
    forward = np.stack([np.cos(yaw), np.sin(yaw)], axis=1)
    left = np.stack([-np.sin(yaw), np.cos(yaw)], axis=1)
    proposed = poses.copy()
    proposed[:, :2] += steps[:, :1] * forward + steps[:, 1:2] * left
    proposed[:, 2] += steps[:, 2]
    proposed[:, 3] = wrap_angle(yaw + ROTATIONS[actions, 0] * rotation_step)
    proposed[:, 4] = np.clip(poses[:, 4] + ROTATIONS[actions, 1] * rotation_step, -max_pitch, max_pitch)
    return proposed
