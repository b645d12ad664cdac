"""Grasp-pose compensation by coordinate transformation, as the paper adds it to CFIL.

Notation: ``aTb`` is the pose of frame b in frame a, a 4x4 homogeneous matrix; b = robot base,
g = gripper (at the insertion position), m = tactile sensor origin, o = plug.

    bTo = bTg^CF · gTm · mTo^EX                (eq:calc_bTo)
    bTg = bTo · (mTo)^-1 · (gTm)^-1            (eq:coordinate_transformation)

CFIL's bTg^CF is the insertion pose for the expert's grasp; the plug pose bTo it implies is kept,
and the gripper goal is moved so the *current* grasp mTo puts the plug there.
"""

from __future__ import annotations

import numpy as np


def pose(x: float = 0.0, y: float = 0.0, z: float = 0.0, yaw: float = 0.0) -> np.ndarray:
    """A homogeneous transform: translation (m) and a rotation about z (rad)."""
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:3, 3] = (x, y, z)
    return T


def invert(T: np.ndarray) -> np.ndarray:
    """The inverse of a rigid transform, exactly (R^T, -R^T t)."""
    T = np.asarray(T, float)
    if T.shape != (4, 4):
        raise ValueError(f"a transform is 4x4; got shape {T.shape}.")
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


def plug_in_base(bTg_cf: np.ndarray, gTm: np.ndarray, mTo_expert: np.ndarray) -> np.ndarray:
    """bTo = bTg^CF · gTm · mTo^EX (eq:calc_bTo): where the expert's plug is at CFIL's goal."""
    return bTg_cf @ gTm @ mTo_expert


def compensated_goal(bTg_cf: np.ndarray, gTm: np.ndarray, mTo_expert: np.ndarray,
                     mTo_current: np.ndarray) -> np.ndarray:
    """bTg = bTo · (mTo)^-1 · (gTm)^-1 (eq:coordinate_transformation), with bTo from eq:calc_bTo."""
    return plug_in_base(bTg_cf, gTm, mTo_expert) @ invert(mTo_current) @ invert(gTm)
