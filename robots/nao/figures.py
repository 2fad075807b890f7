"""NAO H25 V5 published kinematic figures: joints, frames, masses.

The source is Aldebaran's published "H25 links" tables (NAO H25 V5: joint
origins, axes, limits and speeds, link masses), transcribed below.
Conventions: x forward, y left, z up; at the zero pose every joint frame has
the torso's orientation. Lengths [m], angles [rad], angular
velocities [rad/s], masses [kg].
"""

from __future__ import annotations

from dataclasses import dataclass

ROBOT_NAME = "NaoH25V50"


@dataclass(frozen=True)
class JointFigure:
    """One joint of the published table.

    Attributes:
        name: Joint name used by NAOqi.
        parent: Parent link.
        child: Child link.
        origin: Child frame origin in the parent frame at the zero pose [m].
        axis: Unit rotation axis in the joint frame.
        lower: Lower position limit [rad] (hands: open fraction, 0 closed).
        upper: Upper position limit [rad].
        velocity: Velocity limit [rad/s].
        mimic: Name of the joint this one copies, if any.
    """

    name: str
    parent: str
    child: str
    origin: tuple[float, float, float]
    axis: tuple[float, float, float]
    lower: float
    upper: float
    velocity: float
    mimic: str | None = None


_X = (1.0, 0.0, 0.0)
_Y = (0.0, 1.0, 0.0)
_Z = (0.0, 0.0, 1.0)
_HALF_SQRT2 = 0.7071067811865476

JOINTS: tuple[JointFigure, ...] = (
    JointFigure("HeadYaw", "torso", "Neck", (0, 0, 0.1265), _Z, -2.08567, 2.08567, 8.26797),
    JointFigure("HeadPitch", "Neck", "Head", (0, 0, 0), _Y, -0.671952, 0.514872, 7.19407),
    JointFigure("LShoulderPitch", "torso", "LShoulder", (0, 0.098, 0.1), _Y, -2.08567, 2.08567, 8.26797),
    JointFigure("LShoulderRoll", "LShoulder", "LBicep", (0, 0, 0), _Z, -0.314159, 1.32645, 7.19407),
    JointFigure("LElbowYaw", "LBicep", "LElbow", (0.105, 0.015, 0), _X, -2.08567, 2.08567, 8.26797),
    JointFigure("LElbowRoll", "LElbow", "LForeArm", (0, 0, 0), _Z, -1.54462, -0.0349066, 7.19407),
    JointFigure("LWristYaw", "LForeArm", "l_wrist", (0.05595, 0, 0), _X, -1.82387, 1.82387, 24.6229),
    JointFigure("LHand", "l_wrist", "l_gripper", (0.05775, 0, -0.01231), _X, 0.0, 1.0, 8.33),
    JointFigure("RShoulderPitch", "torso", "RShoulder", (0, -0.098, 0.1), _Y, -2.08567, 2.08567, 8.26797),
    JointFigure("RShoulderRoll", "RShoulder", "RBicep", (0, 0, 0), _Z, -1.32645, 0.314159, 7.19407),
    JointFigure("RElbowYaw", "RBicep", "RElbow", (0.105, -0.015, 0), _X, -2.08567, 2.08567, 8.26797),
    JointFigure("RElbowRoll", "RElbow", "RForeArm", (0, 0, 0), _Z, 0.0349066, 1.54462, 7.19407),
    JointFigure("RWristYaw", "RForeArm", "r_wrist", (0.05595, 0, 0), _X, -1.82387, 1.82387, 24.6229),
    JointFigure("RHand", "r_wrist", "r_gripper", (0.05775, 0, -0.01213), _X, 0.0, 1.0, 8.33),
    JointFigure("LHipYawPitch", "torso", "LPelvis", (0, 0.05, -0.085), (0, _HALF_SQRT2, -_HALF_SQRT2),
                -1.14529, 0.740718, 4.16174),
    JointFigure("LHipRoll", "LPelvis", "LHip", (0, 0, 0), _X, -0.379435, 0.79046, 4.16174),
    JointFigure("LHipPitch", "LHip", "LThigh", (0, 0, 0), _Y, -1.53589, 0.48398, 6.40239),
    JointFigure("LKneePitch", "LThigh", "LTibia", (0, 0, -0.1), _Y, -0.0923279, 2.11255, 6.40239),
    JointFigure("LAnklePitch", "LTibia", "LAnklePitch", (0, 0, -0.1029), _Y, -1.18944, 0.922581, 6.40239),
    JointFigure("LAnkleRoll", "LAnklePitch", "l_ankle", (0, 0, 0), _X, -0.397761, 0.768992, 4.16174),
    JointFigure("RHipYawPitch", "torso", "RPelvis", (0, -0.05, -0.085), (0, _HALF_SQRT2, _HALF_SQRT2),
                -1.14529, 0.740718, 4.16174, mimic="LHipYawPitch"),
    JointFigure("RHipRoll", "RPelvis", "RHip", (0, 0, 0), _X, -0.79046, 0.379435, 4.16174),
    JointFigure("RHipPitch", "RHip", "RThigh", (0, 0, 0), _Y, -1.53589, 0.48398, 6.40239),
    JointFigure("RKneePitch", "RThigh", "RTibia", (0, 0, -0.1), _Y, -0.0923279, 2.11255, 6.40239),
    JointFigure("RAnklePitch", "RTibia", "RAnklePitch", (0, 0, -0.1029), _Y, -1.1863, 0.932006, 6.40239),
    JointFigure("RAnkleRoll", "RAnklePitch", "r_ankle", (0, 0, 0), _X, -0.768992, 0.397761, 4.16174),
)

# Fixed frames: name -> (parent link, origin in the parent frame [m]).
FIXED_FRAMES: dict[str, tuple[str, tuple[float, float, float]]] = {
    "torso": ("base_link", (0.0, 0.0, 0.0)),
    "l_sole": ("l_ankle", (0.0, 0.0, -0.04511)),
    "r_sole": ("r_ankle", (0.0, 0.0, -0.04511)),
    "gaze": ("Head", (0.05871, 0.0, 0.06364)),
}

# Link masses [kg]; left and right the same.
MASSES: dict[str, float] = {
    "torso": 1.04956,
    "Neck": 0.07842,
    "Head": 0.60533,
    "Shoulder": 0.09304,
    "Bicep": 0.15777,
    "Elbow": 0.06483,
    "ForeArm": 0.07761,
    "wrist": 0.18533,
    "Pelvis": 0.06981,
    "Hip": 0.14053,
    "Thigh": 0.38968,
    "Tibia": 0.30142,
    "AnklePitch": 0.13416,
    "ankle": 0.17184,
}


def link_mass(link: str) -> float | None:
    """Published mass of ``link`` [kg], or None for massless frames."""
    if link in MASSES:
        return MASSES[link]
    for prefix in ("L", "R", "l_", "r_"):
        if link.startswith(prefix) and link[len(prefix):] in MASSES:
            return MASSES[link[len(prefix):]]
    return None
