"""One arm as a reduced Pinocchio model: the hand frame's placement and Jacobian at a configuration.

Every joint of the full model but the arm's is locked at a reference
configuration (``pin.buildReducedModel``), so the arm's configuration vector is
just its joint angles, shoulder first. Positions are in the full model's root
frame (the URDF's root link), which the locked joints leave where it is.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robots.ik.exceptions import ArmModelError


@dataclass(slots=True)  # not frozen: made every iteration, and a frozen __init__ costs twice as much
class HandState:
    """The hand frame at one arm configuration, in the model's root frame.

    Attributes:
        position: Origin of the hand frame (3,) [m].
        rotation: Orientation of the hand frame (3, 3); its x axis points along the fingers.
        jacobian: Frame Jacobian (6, n) in world-aligned axes: rows 0-2 the hand's linear velocity
            per joint velocity [m/rad], rows 3-5 its angular velocity [rad/rad].
    """

    position: np.ndarray
    rotation: np.ndarray
    jacobian: np.ndarray

    @property
    def direction(self) -> np.ndarray:
        """Unit direction of the fingers (the hand frame's x axis) (3,) [-]."""
        return self.rotation[:, 0]


class ArmModel:
    """The joints from the shoulder to the hand as their own Pinocchio model.

    Args:
        model: The full robot model.
        joint_names: The arm's joints; each must be a bounded revolute joint (one angle).
        hand_frame: The frame the IK places (e.g. ``l_gripper``).
        reference: Full configuration (Pinocchio's layout, ``model.nq``) the other joints are locked at.

    Raises:
        ArmModelError: A joint or the frame is missing, or a joint is not a bounded revolute one.
    """

    def __init__(self, model: pin.Model, joint_names: Sequence[str], hand_frame: str, reference: np.ndarray) -> None:
        missing = [name for name in joint_names if not model.existJointName(name)]
        if missing:
            raise ArmModelError(f"arm joint(s) {missing} are not in the model")
        if not model.existFrame(hand_frame):
            raise ArmModelError(f"no frame {hand_frame!r} in the model")
        keep = {model.getJointId(name) for name in joint_names}
        locked = [joint_id for joint_id in range(1, model.njoints) if joint_id not in keep]
        self.model: pin.Model = pin.buildReducedModel(model, locked, np.asarray(reference, dtype=float))
        for name in joint_names:
            joint = self.model.joints[self.model.getJointId(name)]
            if joint.nq != 1 or joint.nv != 1:
                raise ArmModelError(f"arm joint {name!r} is not a revolute joint with one angle")
        # The reduced model orders its joints along the chain; callers map by these names.
        self.joint_names: tuple[str, ...] = tuple(self.model.names[1:])
        self.lower: np.ndarray = self.model.lowerPositionLimit.copy()
        self.upper: np.ndarray = self.model.upperPositionLimit.copy()
        if not (np.all(np.isfinite(self.lower) & np.isfinite(self.upper)) and np.all(self.lower < self.upper)):
            raise ArmModelError(f"arm joints {self.joint_names} need finite position limits, lower < upper")
        self.velocity: np.ndarray = self.model.velocityLimit.copy()  # [rad/s]
        if not (np.all(np.isfinite(self.velocity)) and np.all(self.velocity > 0.0)):
            raise ArmModelError(f"arm joints {self.joint_names} need positive velocity limits")
        self.hand_frame = hand_frame
        self._frame_id = self.model.getFrameId(hand_frame)

    def new_data(self) -> pin.Data:
        """Scratch space for the computations below (one per thread)."""
        return self.model.createData()

    def hand_state(self, q: np.ndarray, data: pin.Data) -> HandState:
        """Placement and Jacobian of the hand at arm angles ``q`` (n,) [rad]."""
        jacobian = pin.computeFrameJacobian(self.model, data, q, self._frame_id, pin.LOCAL_WORLD_ALIGNED)
        # computeFrameJacobian placed the frame on the way; ``homogeneous`` is a copy
        # (``translation`` and ``rotation`` would be views into ``data``).
        placement = data.oMf[self._frame_id].homogeneous
        return HandState(placement[:3, 3], placement[:3, :3], jacobian)

    def hand_pose(self, q: np.ndarray, data: pin.Data) -> tuple[np.ndarray, np.ndarray]:
        """Position (3,) [m] and finger direction (3,) [-] of the hand at arm angles ``q`` [rad]."""
        pin.forwardKinematics(self.model, data, q)
        placement = pin.updateFramePlacement(self.model, data, self._frame_id).homogeneous
        return placement[:3, 3], placement[:3, 0]
