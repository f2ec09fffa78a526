"""Rigid transforms as pure functions: a :class:`Pose` is a position and a rotation matrix.

Quaternions are MuJoCo's (w, x, y, z). Nothing here holds state or draws random numbers.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = ["Pose", "quat_to_mat", "mat_to_quat", "rot_z", "rotation_angle"]


def quat_to_mat(q: Iterable[float]) -> np.ndarray:
    """(4,) unit quaternion (w, x, y, z) -> (3, 3) rotation matrix."""
    w, x, y, z = (float(v) for v in q)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def mat_to_quat(r: np.ndarray) -> np.ndarray:
    """(3, 3) rotation matrix -> (4,) quaternion (w, x, y, z) with w >= 0."""
    r = np.asarray(r, float)
    assert r.shape == (3, 3), r.shape
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    if tr > 0:
        s = 2 * math.sqrt(tr + 1)
        q = [s / 4, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = 2 * math.sqrt(1 + r[0, 0] - r[1, 1] - r[2, 2])
        q = [(r[2, 1] - r[1, 2]) / s, s / 4, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s]
    elif r[1, 1] > r[2, 2]:
        s = 2 * math.sqrt(1 + r[1, 1] - r[0, 0] - r[2, 2])
        q = [(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, s / 4, (r[1, 2] + r[2, 1]) / s]
    else:
        s = 2 * math.sqrt(1 + r[2, 2] - r[0, 0] - r[1, 1])
        q = [(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, s / 4]
    qa = np.array(q)
    qa /= np.linalg.norm(qa)
    return qa if qa[0] >= 0 else -qa


def rot_z(angle: float) -> np.ndarray:
    """The 3x3 rotation about z by ``angle`` radians."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation_angle(a: np.ndarray, b: np.ndarray) -> float:
    """The angle in radians of the rotation that takes ``a`` to ``b``."""
    c = (np.trace(np.asarray(a).T @ np.asarray(b)) - 1) / 2
    return math.acos(max(-1.0, min(1.0, float(c))))


@dataclass(frozen=True, slots=True)
class Pose:
    """A frame in the world (or in another frame): position (3,) and rotation matrix (3, 3)."""

    pos: np.ndarray
    rot: np.ndarray

    def __post_init__(self) -> None:
        pos = np.asarray(self.pos, float).reshape(3)
        rot = np.asarray(self.rot, float)
        if rot.shape != (3, 3):
            raise ValueError(f"Pose.rot must be a 3x3 matrix, got shape {rot.shape}")
        object.__setattr__(self, "pos", pos)
        object.__setattr__(self, "rot", rot)

    @classmethod
    def from_pos_quat(cls, pos: npt.ArrayLike, quat: Iterable[float]) -> Pose:
        """The pose at ``pos`` with the orientation of the quaternion ``quat`` (w, x, y, z)."""
        return cls(np.asarray(pos, float), quat_to_mat(quat))

    @property
    def quat(self) -> np.ndarray:
        """The orientation as a quaternion (w, x, y, z)."""
        return mat_to_quat(self.rot)

    def __matmul__(self, other: Pose) -> Pose:
        return Pose(self.pos + self.rot @ other.pos, self.rot @ other.rot)

    def inverse(self) -> Pose:
        """The inverse transform."""
        return Pose(-self.rot.T @ self.pos, self.rot.T)

    def translated(self, offset: npt.ArrayLike) -> Pose:
        """The same orientation, moved by ``offset`` in world coordinates."""
        return Pose(self.pos + np.asarray(offset, float), self.rot)

    def to_dict(self) -> dict:
        """The pose as JSON data: position and quaternion, rounded to 6 decimals."""
        return {
            "pos": [round(float(v), 6) for v in self.pos],
            "quat": [round(float(v), 6) for v in self.quat],
        }
