"""Feedback for the user who caused it: one notification helper, and callbacks that cannot crash the server."""

from __future__ import annotations

import traceback
from collections.abc import Callable, MutableSequence

ERROR_SECONDS = 10.0  # how long an error stays on screen [s]
INFO_SECONDS = 5.0  # ... and any other message [s]


def notify(client, title: str, body: str, error: bool = False,
           log: MutableSequence[tuple[str, str]] | None = None) -> None:
    """Show ``title: body`` to ``client`` (None: nobody) and append it to ``log`` if given.

    Errors are red and stay longer than other messages.
    """
    if log is not None:
        log.append((title, body))
    if client is not None:
        client.add_notification(title, body, color="red" if error else "blue",
                                auto_close_seconds=ERROR_SECONDS if error else INFO_SECONDS)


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
