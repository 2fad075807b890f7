"""Errors raised by :mod:`robots.ik`. An unreachable target is not an error: it is reported in the result."""


class IKError(ValueError):
    """Base of the IK's errors; the message names the problem."""


class ArmModelError(IKError):
    """The Pinocchio model lacks what an arm needs: a joint or frame, or a joint that is not a bounded revolute one."""


class InvalidTarget(IKError):
    """A target, start or direction that has the wrong shape, is not finite, or is a zero direction."""
