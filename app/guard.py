"""Callbacks that cannot crash the server: an error becomes a notification for the user who caused it."""

from __future__ import annotations

import traceback
from collections.abc import Callable


def guarded(callback: Callable, notify: Callable) -> Callable:
    """``callback(event)``; any exception goes to ``notify(client, title, body, error=True)``.

    A ``ValueError`` is the user's input being refused (its message says why);
    anything else is a bug, so its traceback is printed too.
    """

    def run(event) -> None:
        try:
            callback(event)
        except Exception as error:
            if not isinstance(error, ValueError):
                traceback.print_exc()
            notify(getattr(event, "client", None), "Not applied", str(error), error=True)

    return run
