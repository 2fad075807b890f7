"""The NAO robot model: configurations, forward kinematics, arm IK, hand tracking and the walking base."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from robots.base import BasePose
from robots.description import Description
from robots.exceptions import RobotModelError
from robots.ik import POSITION_TOLERANCE, ArmModel, ArmModelError, ArmSolver, IKResult
from robots.ik.checks import finite_vector, unit_direction
from robots.nao import NAO_URDF
from robots.trajectory import JointTrajectory, velocity_limited_times

SIDES = ("left", "right")

# A natural standing pose: legs straight, arms hanging slightly forward with
# the elbows bent, hands a little open. Joints of other descriptions not named
# here start at 0, moved inside their limits.
NEUTRAL_POSE: dict[str, float] = {
    "LShoulderPitch": 1.4, "LShoulderRoll": 0.25, "LElbowYaw": -1.2, "LElbowRoll": -0.8, "LWristYaw": 0.0,
    "RShoulderPitch": 1.4, "RShoulderRoll": -0.25, "RElbowYaw": 1.2, "RElbowRoll": 0.8, "RWristYaw": 0.0,
    "LHand": 0.3, "RHand": 0.3,
}


class Robot:
    """NAO with a planar walking base, loaded from a URDF description.

    Configurations ``q`` hold one angle per joint of :attr:`joint_names` [rad]
    (yourdfpy's actuated joints, in file order; mimic joints follow their
    drivers). Positions are in the world frame [m]: z up, the soles on z = 0 in
    the neutral pose, the torso at :attr:`base_pose` in the plane and at
    :attr:`standing_height` above the ground.

    Args:
        description: The parsed URDF.
    """

    def __init__(self, description: Description) -> None:
        self._description = description
        self.joint_names: tuple[str, ...] = description.joint_names
        self.limits: np.ndarray = np.column_stack([description.lower, description.upper])
        self.limits.setflags(write=False)
        self.velocity_limits: np.ndarray = description.velocity.copy()
        self.velocity_limits.setflags(write=False)
        self._lower, self._upper = description.lower, description.upper
        self._index = {name: i for i, name in enumerate(self.joint_names)}
        self._neutral = np.clip(
            [NEUTRAL_POSE.get(name, 0.0) for name in self.joint_names], description.lower, description.upper
        )
        self._arms: dict[str, tuple[np.ndarray, ArmSolver]] = {}
        for side in SIDES:
            s = side[0]
            arm_joints = [j.name for j in description.chain("torso", f"{s}_wrist") if j.type != "fixed"]
            missing = [name for name in arm_joints if name not in self._index]
            if missing:
                raise RobotModelError(f"{description.urdf_path}: arm joint(s) {missing} are not actuated")
            try:
                arm = ArmModel(description.model, arm_joints, f"{s}_gripper",
                               description.pinocchio_configuration(self._neutral))
            except ArmModelError as error:
                raise RobotModelError(f"{description.urdf_path}: {side} arm: {error}") from error
            index = np.array([self._index[name] for name in arm.joint_names])
            if not (np.allclose(arm.lower, self._lower[index]) and np.allclose(arm.upper, self._upper[index])):
                raise RobotModelError(f"{description.urdf_path}: Pinocchio and yourdfpy read different limits "
                                      f"for the {side} arm")
            self._arms[side] = (index, ArmSolver(arm, self._neutral[index]))
        root_from_torso, *soles = description.frame_placements(self._neutral, ["torso", "l_sole", "r_sole"])
        torso_from_root = np.linalg.inv(root_from_torso)
        self._torso_from_root = torso_from_root
        sole_heights = [(torso_from_root @ sole)[2, 3] for sole in soles]
        self.standing_height: float = -float(np.mean(sole_heights))
        """Height of the torso above the ground in the neutral pose [m]."""
        self.base_pose = BasePose()

    @property
    def urdf_path(self) -> Path:
        """The URDF file (a :class:`pathlib.Path`, as viser's ``ViserUrdf`` wants)."""
        return self._description.urdf_path

    @property
    def package_dirs(self) -> tuple[Path, ...]:
        """Folders searched for ``package://`` mesh URIs."""
        return self._description.package_dirs

    def visual_urdf(self):
        """A ``yourdfpy.URDF`` with the visual meshes loaded, ``package://`` URIs resolved.

        Pass it to viser's ``ViserUrdf`` for descriptions whose meshes are not
        next to the URDF. Raises :class:`RobotModelError` if a mesh cannot be read.
        """
        return self._description.visual_urdf()

    # Configurations

    def neutral(self) -> np.ndarray:
        """A natural standing configuration inside all limits [rad]."""
        return self._neutral.copy()

    def to_cfg(self, q: np.ndarray) -> dict[str, float]:
        """``{joint name: angle [rad]}`` for ``q``, as viser's ``ViserUrdf.update_cfg`` accepts."""
        q = self._configuration(q, "q")
        return {name: float(angle) for name, angle in zip(self.joint_names, q)}

    def arm_joint_names(self, side: str) -> tuple[str, ...]:
        """The joints the IK moves for ``side``, from the shoulder out."""
        return self._arms[self._side(side)][1].arm.joint_names

    def arm_joint_indices(self, side: str) -> np.ndarray:
        """Where :meth:`arm_joint_names` of ``side`` sit in a configuration ``q`` (same order)."""
        return self._arms[self._side(side)][0].copy()

    def arm_solver(self, side: str) -> ArmSolver:
        """The IK of ``side``'s arm on its own Pinocchio model (arm angles in :meth:`arm_joint_names` order,
        points in the :meth:`to_root` frame)."""
        return self._arms[self._side(side)][1]

    def within_limits(self, q: np.ndarray) -> bool:
        """Whether every angle of ``q`` is inside its limits."""
        q = np.asarray(q, dtype=float)
        return bool(np.all(q >= self.limits[:, 0]) and np.all(q <= self.limits[:, 1]))

    def _configuration(self, q, name: str) -> np.ndarray:
        return finite_vector(q, name, len(self.joint_names))

    @staticmethod
    def _side(side: str) -> str:
        if side not in SIDES:
            raise ValueError(f"side must be 'left' or 'right', got {side!r}")
        return side

    # The base and the world frame

    @property
    def base_pose(self) -> BasePose:
        """Where the walking base stands (x, y [m], yaw [rad]); assign a new :class:`BasePose` to move it."""
        return self._base_pose

    @base_pose.setter
    def base_pose(self, pose: BasePose) -> None:
        if not isinstance(pose, BasePose):
            raise TypeError(f"base_pose must be a BasePose, got {type(pose).__name__}")
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        torso = np.eye(4)
        torso[:2, :2] = [[c, -s], [s, c]]
        torso[:3, 3] = (pose.x, pose.y, self.standing_height)
        self._base_pose = pose
        self._torso_pose = torso
        self._torso_rotation = torso[:3, :3].copy()
        self._torso_position = torso[:3, 3].copy()
        # The arms' Pinocchio models work in the URDF root frame.
        root = torso @ self._torso_from_root
        self._root_rotation = root[:3, :3].copy()
        self._root_position = root[:3, 3].copy()

    def torso_pose(self) -> np.ndarray:
        """World transform (4, 4) of the torso frame [m]."""
        return self._torso_pose.copy()

    def root_placement(self) -> tuple[np.ndarray, np.ndarray]:
        """Position [m] and orientation quaternion (w, x, y, z) of the URDF's root link in the world.

        Give these to the scene node holding the robot.
        """
        # Only a rotation about z (descriptions place the torso upright).
        yaw = math.atan2(self._root_rotation[1, 0], self._root_rotation[0, 0])
        return self._root_position.copy(), np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])

    def to_torso(self, points: np.ndarray) -> np.ndarray:
        """World points (..., 3) [m] in the torso frame."""
        return (np.asarray(points, dtype=float) - self._torso_position) @ self._torso_rotation

    def to_world(self, points: np.ndarray) -> np.ndarray:
        """Torso-frame points (..., 3) [m] in the world frame."""
        return np.asarray(points, dtype=float) @ self._torso_rotation.T + self._torso_position

    def to_root(self, points: np.ndarray) -> np.ndarray:
        """World points (..., 3) [m] in the URDF root frame, the frame of each :meth:`arm_solver`."""
        return (np.asarray(points, dtype=float) - self._root_position) @ self._root_rotation

    def root_to_world(self, points: np.ndarray) -> np.ndarray:
        """URDF-root-frame points (..., 3) [m] in the world frame."""
        return np.asarray(points, dtype=float) @ self._root_rotation.T + self._root_position

    # Forward kinematics

    def hand_position(self, side: str, q: np.ndarray) -> np.ndarray:
        """Position of the ``l_gripper`` / ``r_gripper`` frame at ``q``, world frame [m] (the arm's Pinocchio model)."""
        index, solver = self._arms[self._side(side)]
        q = self._configuration(q, "q")
        return self.root_to_world(solver.hand_pose(q[index])[0])

    def frame_position(self, frame: str, q: np.ndarray) -> np.ndarray:
        """Position of any frame of the description at ``q``, world frame [m] (Pinocchio)."""
        q = self._configuration(q, "q")
        if not self._description.model.existFrame(frame):
            raise ValueError(f"no frame {frame!r} in {self.urdf_path.name}")
        return self.root_to_world(self._description.frame_placements(q, [frame])[0][:3, 3])

    # Inverse kinematics

    def solve_ik(self, side: str, target, q0: np.ndarray | None = None, pointing=None) -> IKResult:
        """Configuration putting the ``side`` hand at ``target`` (world frame [m]).

        Only that arm's joints move; the others keep their values from ``q0``
        (default: :meth:`neutral`), moved inside their limits. ``pointing`` is an
        optional world direction for the hand (along its fingers), pursued in
        the null space of the position task. An unreachable target gives the
        closest configuration found, with ``reached`` False.

        Raises:
            ValueError: A target, start or direction that is not finite, or a zero direction.
        """
        index, solver = self._arms[self._side(side)]
        target_root = self.to_root(finite_vector(target, "target", 3))
        direction = None if pointing is None else self._root_direction(pointing)
        q = self._start(q0)
        result = solver.solve(target_root, q[index], direction)
        q[index] = result.q
        return IKResult(q, result.reached, result.error, result.iterations, result.pointing_error)

    def follow_ik(self, side: str, target, q: np.ndarray, dt: float) -> IKResult:
        """One control tick of ``dt`` [s]: the ``side`` arm moves from ``q`` towards ``target`` (world [m]).

        Unlike :meth:`solve_ik`: a short descent, no joint faster than its
        velocity limit, no restarts (which could jump to another branch), so
        consecutive ticks give a trajectory a real arm can follow. A target
        too far or out of reach leaves the hand as close as that gets
        (``reached`` False). The other joints keep their values from ``q``.

        Raises:
            ValueError: A target or configuration that is not finite or of the wrong shape; ``dt`` not positive.
        """
        index, solver = self._arms[self._side(side)]
        q = self._start(q)
        result = solver.follow(self.to_root(finite_vector(target, "target", 3)), q[index], dt)
        q[index] = result.q
        return IKResult(q, result.reached, result.error, result.iterations, None)

    def track(self, side: str, path, q0: np.ndarray | None = None, pointing=None,
              speed_fraction: float = 1.0) -> JointTrajectory:
        """Follow ``path`` (T, 3) world points [m] with the ``side`` hand, each solve warm-started from the last.

        ``pointing`` is None, one world direction (3,) or one per point (T, 3).
        Through unreachable stretches the hand gets as close as it can,
        continuing from the previous point (``reached`` False there). Points are timed from ``q0`` (default
        :meth:`neutral`) at t = 0 so that no joint exceeds ``speed_fraction`` of
        its velocity limit.
        """
        index, solver = self._arms[self._side(side)]
        path = np.asarray(path, dtype=float)
        if path.ndim != 2 or path.shape[1] != 3 or len(path) == 0:
            raise ValueError(f"path must have shape (T, 3) with T >= 1, got {path.shape}")
        if not np.all(np.isfinite(path)):
            raise ValueError("path must be finite")
        directions = None
        if pointing is not None:
            pointing = np.broadcast_to(np.asarray(pointing, dtype=float), path.shape)
            directions = np.array([self._root_direction(d) for d in pointing])
        start = self._start(q0)
        angles, errors, hands = solver.track(self.to_root(path), start[index], directions)
        positions = np.repeat(start[None, :], len(path), axis=0)
        positions[:, index] = angles
        times = velocity_limited_times(start, positions, self.velocity_limits, speed_fraction)
        return JointTrajectory(side, self.joint_names, times, positions, self.root_to_world(hands), path.copy(),
                               errors <= POSITION_TOLERANCE)

    def _start(self, q0) -> np.ndarray:
        if q0 is None:
            return self.neutral()
        return np.minimum(np.maximum(self._configuration(q0, "q0"), self._lower), self._upper)

    def _root_direction(self, direction) -> np.ndarray:
        return unit_direction(direction) @ self._root_rotation


def load_nao(urdf: str | Path | None = None, package_dirs: Sequence[str | Path] = ()) -> Robot:
    """Load NAO from ``urdf`` (default: the project's own model, :data:`robots.NAO_URDF`).

    ``package_dirs`` are searched for ``package://`` mesh URIs, e.g. the folder
    holding an installed ``nao_meshes``.

    Raises:
        RobotModelError: The file is missing or malformed, its meshes cannot be
            found, or it is not a NAO description.
    """
    return Robot(Description(NAO_URDF if urdf is None else urdf, package_dirs))
