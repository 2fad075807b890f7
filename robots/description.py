"""Loading a NAO description (URDF) into yourdfpy and Pinocchio, joints mapped by name.

yourdfpy lists actuated joints in file order and leaves out mimic joints;
Pinocchio visits sibling joints in name order and (parsed without mimic
support) keeps mimic joints as joints of their own. A configuration here is
one angle per actuated joint, in yourdfpy's order (the order viser's
``ViserUrdf.update_cfg`` expects); :meth:`Description.pinocchio_configuration`
turns it into Pinocchio's, filling every mimic joint from its driver.
"""

from __future__ import annotations

import logging
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import yourdfpy

from robots.exceptions import RobotModelError

# Frames the robot model relies on.
REQUIRED_FRAMES = ("torso", "l_wrist", "l_gripper", "r_wrist", "r_gripper", "l_sole", "r_sole")


def resolve_mesh_uri(uri: str, urdf_dir: Path, package_dirs: Sequence[Path]) -> Path:
    """File a mesh URI of a URDF refers to.

    ``package://PKG/REST`` is looked up as ``DIR/PKG/REST`` then ``DIR/REST``
    for each ``DIR`` in ``package_dirs``, and must stay inside that folder
    (``DIR/PKG``, or ``DIR`` when it is the package itself): ``..`` cannot climb
    out of a package. ``file://`` and absolute paths are taken as they are;
    other paths are relative to the URDF's folder. The returned path may not exist.

    Raises:
        RobotModelError: A ``package://`` URI that names no package or leaves its folder.
    """
    if uri.startswith("package://"):
        package, _, rest = uri[len("package://"):].partition("/")
        if package in ("", ".", "..") or "\\" in package:
            raise RobotModelError(f"mesh URI {uri!r} names no package")
        for folder in package_dirs or [urdf_dir]:
            for root in (Path(folder) / package, Path(folder)):
                candidate = _inside(root, rest, uri)
                if candidate.is_file():
                    return candidate
        return _inside(Path(package_dirs[0] if package_dirs else urdf_dir) / package, rest, uri)
    if uri.startswith("file://"):
        return Path(uri[len("file://"):])
    path = Path(uri)
    return path if path.is_absolute() else urdf_dir / path


def _inside(root: Path, rest: str, uri: str) -> Path:
    """``root / rest``, or RobotModelError if it resolves outside ``root``."""
    root = root.resolve()
    candidate = (root / rest).resolve()
    if not candidate.is_relative_to(root):
        raise RobotModelError(f"mesh URI {uri!r} leaves its package folder {root}")
    return candidate


@dataclass(frozen=True)
class _JointMap:
    """Where Pinocchio's configuration entries come from.

    Joint ``k`` of Pinocchio takes the angle ``gain[k] * q[source[k]] + offset[k]``
    (an actuated joint copies itself, a mimic joint its driver), stored at
    ``q_pin[index[k]]``, or as (cos, sin) at ``q_pin[index[k]:index[k] + 2]`` where
    ``unbounded[k]`` (a continuous joint).
    """

    index: np.ndarray
    source: np.ndarray
    gain: np.ndarray
    offset: np.ndarray
    unbounded: np.ndarray


class Description:
    """A URDF parsed by yourdfpy and Pinocchio, with the joint maps between them.

    Args:
        urdf_path: The URDF file.
        package_dirs: Folders searched for ``package://`` mesh URIs.

    Raises:
        RobotModelError: The file is missing or malformed, a mesh it names
            cannot be found, or it lacks a frame in :data:`REQUIRED_FRAMES`.
    """

    def __init__(self, urdf_path: str | Path, package_dirs: Sequence[str | Path] = ()) -> None:
        self.urdf_path = Path(urdf_path).expanduser().resolve()
        self.package_dirs = tuple(Path(p).expanduser().resolve() for p in package_dirs)
        if self.urdf_path.is_dir():
            raise RobotModelError(f"{self.urdf_path}: is a directory, not a URDF file")
        if not self.urdf_path.is_file():
            raise RobotModelError(f"{self.urdf_path}: no such URDF file")
        self._check_xml()
        self.urdf = self._load_yourdfpy(load_meshes=False)
        self._check_meshes()
        self.model = self._load_pinocchio()
        self.data = self.model.createData()
        self._check_frames()

        joints = self.urdf.actuated_joints
        self.joint_names: tuple[str, ...] = tuple(j.name for j in joints)
        for joint in joints:
            if joint.limit is None or joint.limit.lower is None or joint.limit.upper is None:
                raise RobotModelError(f"{self.urdf_path}: joint {joint.name!r} has no position limits")
            if not joint.limit.velocity or joint.limit.velocity <= 0:
                raise RobotModelError(f"{self.urdf_path}: joint {joint.name!r} has no positive velocity limit")
        self.lower = np.array([j.limit.lower for j in joints], dtype=float)
        self.upper = np.array([j.limit.upper for j in joints], dtype=float)
        self.velocity = np.array([j.limit.velocity for j in joints], dtype=float)
        self._joint_map = self._map_joints()

    def _check_xml(self) -> None:
        # yourdfpy recovers from broken XML and Pinocchio's own message is vague:
        # parse strictly first to say where the file is broken.
        try:
            root = ET.parse(self.urdf_path).getroot()
        except ET.ParseError as error:
            raise RobotModelError(f"{self.urdf_path}: not valid XML ({error})") from error
        if root.tag != "robot":
            raise RobotModelError(f"{self.urdf_path}: not a URDF (root element <{root.tag}>, expected <robot>)")

    def _load_yourdfpy(self, load_meshes: bool) -> yourdfpy.URDF:
        def handler(fname: str) -> str:
            return str(resolve_mesh_uri(fname, self.urdf_path.parent, self.package_dirs))

        try:
            return yourdfpy.URDF.load(
                str(self.urdf_path),
                build_scene_graph=load_meshes,
                load_meshes=load_meshes,
                build_collision_scene_graph=False,
                load_collision_meshes=False,
                filename_handler=handler,
            )
        except RobotModelError as error:  # from the filename handler: say which file
            raise RobotModelError(f"{self.urdf_path}: {error}") from error
        except Exception as error:  # lxml, yourdfpy and trimesh raise many kinds
            raise RobotModelError(f"{self.urdf_path}: not a valid URDF ({type(error).__name__}: {error})") from error

    def _mesh_uris(self) -> list[tuple[str, str]]:
        """(link, uri) of every visual mesh."""
        return [
            (link.name, visual.geometry.mesh.filename)
            for link in self.urdf.robot.links
            for visual in link.visuals
            if visual.geometry is not None and visual.geometry.mesh is not None
        ]

    def _check_meshes(self) -> None:
        missing = [
            f"{uri} (link {link})"
            for link, uri in self._mesh_uris()
            if not resolve_mesh_uri(uri, self.urdf_path.parent, self.package_dirs).is_file()
        ]
        if missing:
            packaged = any("package://" in m for m in missing)
            hint = " ; pass the folder holding the package as a package dir" if packaged else ""
            raise RobotModelError(
                f"{self.urdf_path}: {len(missing)} visual mesh(es) not found, e.g. {missing[0]}{hint}"
            )

    def _load_pinocchio(self) -> pin.Model:
        try:
            return pin.buildModelFromUrdf(str(self.urdf_path))
        except Exception as error:
            raise RobotModelError(f"{self.urdf_path}: Pinocchio cannot load it ({error})") from error

    def _check_frames(self) -> None:
        missing = [name for name in REQUIRED_FRAMES if not self.model.existFrame(name)]
        if missing:
            raise RobotModelError(f"{self.urdf_path}: not a NAO description, missing frame(s) {', '.join(missing)}")

    def _map_joints(self) -> _JointMap:
        index = {name: i for i, name in enumerate(self.joint_names)}
        mimics = {j.name: j.mimic for j in self.urdf.robot.joints if j.mimic is not None}
        rows = []
        for joint_id in range(1, self.model.njoints):
            name = self.model.names[joint_id]
            joint = self.model.joints[joint_id]
            if joint.nq not in (1, 2) or joint.nv != 1:
                raise RobotModelError(f"{self.urdf_path}: joint {name!r} has more than one degree of freedom")
            if name in index:
                source, gain, offset = index[name], 1.0, 0.0
            elif name in mimics and mimics[name].joint in index:
                mimic = mimics[name]
                source = index[mimic.joint]
                gain = 1.0 if mimic.multiplier is None else mimic.multiplier
                offset = 0.0 if mimic.offset is None else mimic.offset
            else:
                raise RobotModelError(f"{self.urdf_path}: joint {name!r} is neither actuated nor a mimic of one")
            rows.append((joint.idx_q, source, gain, offset, joint.nq == 2))
        index_q, source, gain, offset, unbounded = (np.array(column) for column in zip(*rows))
        return _JointMap(index_q, source, gain, offset, unbounded.astype(bool))

    def pinocchio_configuration(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio's configuration vector for ``q`` (one angle per actuated joint [rad])."""
        m = self._joint_map
        angles = m.gain * q[m.source] + m.offset
        q_pin = np.empty(self.model.nq)
        bounded = ~m.unbounded
        q_pin[m.index[bounded]] = angles[bounded]
        q_pin[m.index[m.unbounded]] = np.cos(angles[m.unbounded])
        q_pin[m.index[m.unbounded] + 1] = np.sin(angles[m.unbounded])
        return q_pin

    def frame_placements(self, q: np.ndarray, frames: Sequence[str]) -> list[np.ndarray]:
        """Homogeneous transforms (4, 4) of ``frames`` in the URDF root frame at ``q``."""
        pin.framesForwardKinematics(self.model, self.data, self.pinocchio_configuration(q))
        return [self.data.oMf[self.model.getFrameId(name)].homogeneous.copy() for name in frames]

    def chain(self, root: str, tip: str) -> list[yourdfpy.Joint]:
        """Joints from link ``root`` down to link ``tip``, in order."""
        parent_joint = {j.child: j for j in self.urdf.robot.joints}
        joints = []
        link = tip
        while link != root:
            if link not in parent_joint:
                raise RobotModelError(f"{self.urdf_path}: link {tip!r} does not descend from {root!r}")
            joint = parent_joint[link]
            joints.append(joint)
            link = joint.parent
        return joints[::-1]

    def visual_urdf(self) -> yourdfpy.URDF:
        """The URDF with its visual meshes loaded (for viser's ``ViserUrdf``).

        Raises:
            RobotModelError: A mesh file exists but could not be read.
        """
        # yourdfpy only logs meshes it cannot read; a robot drawn without them
        # would be silently incomplete, so collect the log and fail instead.
        records: list[logging.LogRecord] = []
        handler = logging.Handler(level=logging.WARNING)
        handler.emit = records.append
        logger = logging.getLogger("yourdfpy")
        logger.addHandler(handler)
        try:
            urdf = self._load_yourdfpy(load_meshes=True)
        finally:
            logger.removeHandler(handler)
        if records:
            raise RobotModelError(f"{self.urdf_path}: meshes could not be loaded: {records[0].getMessage()}")
        return urdf
