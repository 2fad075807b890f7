"""What the arm IK pursues, one task per module: the hand position first, then pointing or a rest posture."""

from robots.ik.tasks.pointing_task import PointingTask
from robots.ik.tasks.position_task import PositionTask
from robots.ik.tasks.posture_task import PostureTask

__all__ = ["PointingTask", "PositionTask", "PostureTask"]
