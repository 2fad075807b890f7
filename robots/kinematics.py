"""Forward kinematics of one arm: a serial chain of revolute joints, compiled with numba.

Pinocchio computes the whole body; an arm alone is small enough that calling
Pinocchio from Python costs more than the arithmetic, so the IK uses this
chain. Tests check it against Pinocchio.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from robots.exceptions import RobotModelError


@dataclass(frozen=True)
class ArmChain:
    """Revolute chain from the torso to a hand, read from a URDF.

    Attributes:
        joint_names: The chain's joints, torso first.
        origin_rotations: (n, 3, 3) joint frame orientation in the previous joint frame at zero angle.
        origin_positions: (n, 3) joint frame origin in the previous joint frame [m] (the first in the torso frame).
        axes: (n, 3) unit rotation axis of each joint in its own frame.
        tip_rotation: (3, 3) hand frame orientation in the last joint frame.
        tip_position: (3,) hand frame origin in the last joint frame [m].
    """

    joint_names: tuple[str, ...]
    origin_rotations: np.ndarray
    origin_positions: np.ndarray
    axes: np.ndarray
    tip_rotation: np.ndarray
    tip_position: np.ndarray

    @classmethod
    def from_joints(cls, path: str, joints, tip_joints) -> ArmChain:
        """Chain of the yourdfpy ``joints`` (torso to wrist); ``tip_joints`` lead from the wrist to the hand frame.

        Fixed joints fold into the next joint's origin; the tip joints are taken
        at zero angle (NAO's hand joint turns the hand frame about its own
        origin, so the hand position does not depend on it).
        """
        names, rotations, positions, axes = [], [], [], []
        pending = np.eye(4)
        for joint in joints:
            origin = pending @ (np.eye(4) if joint.origin is None else joint.origin)
            if joint.type == "fixed":
                pending = origin
                continue
            if joint.type not in ("revolute", "continuous") or joint.mimic is not None:
                raise RobotModelError(f"{path}: arm joint {joint.name!r} is not an actuated revolute joint")
            axis = np.asarray(joint.axis if joint.axis is not None else (1.0, 0.0, 0.0), dtype=float)
            names.append(joint.name)
            rotations.append(origin[:3, :3])
            positions.append(origin[:3, 3])
            axes.append(axis / np.linalg.norm(axis))
            pending = np.eye(4)
        tip = pending
        for joint in tip_joints:
            tip = tip @ (np.eye(4) if joint.origin is None else joint.origin)
        return cls(
            tuple(names),
            np.ascontiguousarray(rotations, dtype=float),
            np.ascontiguousarray(positions, dtype=float),
            np.ascontiguousarray(axes, dtype=float),
            np.ascontiguousarray(tip[:3, :3]),
            np.ascontiguousarray(tip[:3, 3]),
        )

    def forward(self, q_arm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Hand position [m] and pointing direction (the hand frame's x axis) in the torso frame."""
        n = len(self.joint_names)
        joint_positions, joint_axes, hand = np.empty((n, 3)), np.empty((n, 3)), np.empty((2, 3))
        chain_forward(
            self.origin_rotations, self.origin_positions, self.axes, self.tip_rotation, self.tip_position,
            np.ascontiguousarray(q_arm, dtype=float), joint_positions, joint_axes, hand, np.empty((2, 3, 3)),
        )
        return hand[0].copy(), hand[1].copy()


@njit(cache=True, nogil=True)
def chain_forward(origin_rotations, origin_positions, axes, tip_rotation, tip_position, q,
                  joint_positions, joint_axes, hand, work):
    """Forward kinematics of an :class:`ArmChain` at ``q`` (torso frame).

    Writes each joint's origin [m] and world axis into ``joint_positions`` and
    ``joint_axes`` (n, 3), and the hand position [m] and x axis into ``hand``
    (2, 3). ``work`` is scratch space (2, 3, 3).
    """
    rotation = work[0]
    scratch = work[1]
    position = hand[0]
    for r in range(3):
        position[r] = 0.0
        for c in range(3):
            rotation[r, c] = 1.0 if r == c else 0.0
    for i in range(q.shape[0]):
        for r in range(3):
            position[r] += (rotation[r, 0] * origin_positions[i, 0] + rotation[r, 1] * origin_positions[i, 1]
                            + rotation[r, 2] * origin_positions[i, 2])
        for r in range(3):
            for c in range(3):
                scratch[r, c] = (rotation[r, 0] * origin_rotations[i, 0, c] + rotation[r, 1] * origin_rotations[i, 1, c]
                                 + rotation[r, 2] * origin_rotations[i, 2, c])
        x, y, z = axes[i, 0], axes[i, 1], axes[i, 2]
        s, c_ = np.sin(q[i]), np.cos(q[i])
        v = 1.0 - c_
        # Rodrigues: rotation about the joint's own axis, applied on the right.
        j00, j01, j02 = c_ + x * x * v, x * y * v - z * s, x * z * v + y * s
        j10, j11, j12 = y * x * v + z * s, c_ + y * y * v, y * z * v - x * s
        j20, j21, j22 = z * x * v - y * s, z * y * v + x * s, c_ + z * z * v
        for r in range(3):
            joint_positions[i, r] = position[r]
            joint_axes[i, r] = scratch[r, 0] * x + scratch[r, 1] * y + scratch[r, 2] * z
            a, b, d = scratch[r, 0], scratch[r, 1], scratch[r, 2]
            rotation[r, 0] = a * j00 + b * j10 + d * j20
            rotation[r, 1] = a * j01 + b * j11 + d * j21
            rotation[r, 2] = a * j02 + b * j12 + d * j22
    for r in range(3):
        hand[1, r] = (rotation[r, 0] * tip_rotation[0, 0] + rotation[r, 1] * tip_rotation[1, 0]
                      + rotation[r, 2] * tip_rotation[2, 0])
    for r in range(3):
        position[r] += (rotation[r, 0] * tip_position[0] + rotation[r, 1] * tip_position[1]
                        + rotation[r, 2] * tip_position[2])
