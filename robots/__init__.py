"""Robots for knotfield: NAO H25 with a walking base, arm IK and hand trajectories.

Built on Pinocchio and yourdfpy; it may use :mod:`field` but never the app.
Names are imported on first use, so that subpackages which need none of them
(``robots.backends``, ``robots.nao.figures``) do not pay for Pinocchio and yourdfpy.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

# exported name -> defining module
_EXPORTS: dict[str, str] = {
    "NAO_URDF": "robots.nao",
    "POSITION_TOLERANCE": "robots.ik",
    "SIDES": "robots.robot",
    "BasePose": "robots.base",
    "IKResult": "robots.ik",
    "JointTrajectory": "robots.trajectory",
    "Robot": "robots.robot",
    "RobotModelError": "robots.exceptions",
    "assign_sides": "robots.reachability",
    "front_loop": "robots.reachability",
    "load_nao": "robots.robot",
    "reach_mask": "robots.reachability",
    "reaching_sides": "robots.reachability",
}

__all__ = [
    "NAO_URDF",
    "POSITION_TOLERANCE",
    "SIDES",
    "BasePose",
    "IKResult",
    "JointTrajectory",
    "Robot",
    "RobotModelError",
    "assign_sides",
    "front_loop",
    "load_nao",
    "reach_mask",
    "reaching_sides",
]

if TYPE_CHECKING:
    from robots.base import BasePose
    from robots.exceptions import RobotModelError
    from robots.ik import POSITION_TOLERANCE, IKResult
    from robots.nao import NAO_URDF
    from robots.reachability import assign_sides, front_loop, reach_mask, reaching_sides
    from robots.robot import SIDES, Robot, load_nao
    from robots.trajectory import JointTrajectory


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'robots' has no attribute {name!r}")
    value = getattr(importlib.import_module(_EXPORTS[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
