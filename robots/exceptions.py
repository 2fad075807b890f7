"""Errors raised by :mod:`robots`."""


class RobotModelError(ValueError):
    """A robot description is missing, malformed or lacks what the model needs.

    The message names the file and the problem.
    """
