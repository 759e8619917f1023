"""4×4 homogeneous poses ↔ PyBullet (position, quaternion xyzw) pairs, and their inverse."""
from __future__ import annotations

import numpy as np

from ..units import mat_to_quat, quat_to_mat

#: Orthonormality tolerance for rotation blocks given by callers (rounding of printed matrices).
ROTATION_TOL = 1e-6


def pose_matrix(position=(0.0, 0.0, 0.0), quat=(0.0, 0.0, 0.0, 1.0)) -> np.ndarray:
    """``(3,)`` position (m) and ``(4,)`` quaternion xyzw -> 4×4 pose."""
    p = np.asarray(position, dtype=float)
    q = np.asarray(quat, dtype=float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"position must be a finite 3-vector, got {np.asarray(position).tolist()}")
    if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) < 1e-9:
        raise ValueError(f"quaternion must be a finite non-zero xyzw 4-vector, got {np.asarray(quat).tolist()}")
    T = np.eye(4)
    T[:3, :3] = quat_to_mat(q)
    T[:3, 3] = p
    return T


def as_pose(pose) -> np.ndarray:
    """Accept a 4×4 pose, a ``(position, quat)`` pair or ``None`` (identity); return a validated 4×4."""
    if pose is None:
        return np.eye(4)
    if isinstance(pose, (tuple, list)) and len(pose) == 2:
        return pose_matrix(*pose)
    T = np.asarray(pose, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise ValueError(f"pose must be a finite 4x4 matrix or a (position, quat) pair, got shape {T.shape}")
    R = T[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=ROTATION_TOL) or np.linalg.det(R) < 0:
        raise ValueError(f"pose rotation must be orthonormal with det +1, got {np.round(R, 4).tolist()}")
    if not np.allclose(T[3], [0, 0, 0, 1]):
        raise ValueError(f"pose bottom row must be [0, 0, 0, 1], got {T[3].tolist()}")
    return T


def pose_to_pq(T) -> tuple[np.ndarray, np.ndarray]:
    """4×4 pose -> ``(position (3,), quat xyzw (4,))``."""
    T = np.asarray(T, dtype=float)
    return T[:3, 3].copy(), mat_to_quat(T[:3, :3])


def invert(T) -> np.ndarray:
    """Inverse of a rigid 4×4 pose."""
    T = np.asarray(T, dtype=float)
    out = np.eye(4)
    R = T[:3, :3]
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ T[:3, 3]
    return out


def rpy_from_matrix(R) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw (fixed axes x, y, z: ``R = Rz(yaw) Ry(pitch) Rx(roll)``) of a rotation."""
    R = np.asarray(R, dtype=float)
    sp = -R[2, 0]
    sp = min(1.0, max(-1.0, sp))
    pitch = float(np.arcsin(sp))
    if abs(sp) < 1.0 - 1e-12:
        roll = float(np.arctan2(R[2, 1], R[2, 2]))
        yaw = float(np.arctan2(R[1, 0], R[0, 0]))
    else:  # gimbal lock: put everything into yaw
        roll = 0.0
        yaw = float(np.arctan2(-R[0, 1], R[1, 1]))
    return roll, pitch, yaw
