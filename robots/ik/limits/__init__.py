"""What the arm IK must respect: the joints' position limits."""

from robots.ik.limits.joint_limits import JointLimits

__all__ = ["JointLimits"]
