"""Errors raised by :mod:`robots.backends`."""

from __future__ import annotations

INSTALL_HINT = "pip install 'knotfield[nao]'"


class BackendError(RuntimeError):
    """A robot backend cannot do what was asked (not connected, closed, bad trajectory, ...)."""


class NaoqiUnavailable(BackendError, ImportError):
    """The NAOqi Python bindings (the ``qi`` package) are not installed.

    The message says how to install them: ``pip install 'knotfield[nao]'``.
    """

    def __init__(self, detail: str = "") -> None:
        message = f"driving a real NAO needs the NAOqi Python bindings (qi): {INSTALL_HINT}"
        if detail:
            message += f" ({detail})"
        super().__init__(message)
