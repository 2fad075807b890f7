"""GUI controls bound to the app state, and keeping every client showing that state.

The server's state is the truth. Three things make every browser show it:

- :class:`NumberBox`: numbers are typed into text boxes. The browser sends every
  keystroke, and viser's own number inputs silently drop characters ("1e9"
  arrives as 19, "-0.01" as 0.01), so the app reads the text itself and
  commits it once typing pauses (:data:`COMMIT_DELAY`): a value out of range or
  not a number is refused with a message naming the control and its range,
  and the box shows the previous value again.
- :class:`Control`: checkboxes and dropdowns apply at once; a refused value is
  put back.
- :class:`Settler`: viser does not echo a client's own edit back to it, so after
  concurrent edits a client can keep showing its own value while the server
  holds another one. Once every edit has paused for :data:`COMMIT_DELAY`, the
  app sends every control's value to every client again (:func:`show` with
  ``force``).
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable

from .guard import guarded
from .state import NumberSetting

COMMIT_DELAY = 0.5  # [s] of no typing before a typed number is committed, and of no edits before all is re-sent

_local = threading.local()


@contextlib.contextmanager
def _assigning():
    _local.depth = getattr(_local, "depth", 0) + 1
    try:
        yield
    finally:
        _local.depth -= 1


def ours() -> bool:
    """Whether the running callback was fired by the app's own assignment (:func:`show`), not by a user."""
    return getattr(_local, "depth", 0) > 0


def _other(value):
    if isinstance(value, bool):
        return not value
    if isinstance(value, str):
        return value + " "
    return value + 1


def show(server, handle, value, force: bool = False) -> None:
    """Put ``value`` into the shared GUI ``handle`` for every client.

    viser skips an assignment equal to the value it already holds. With
    ``force`` the value is sent to every client anyway: inside one
    ``server.atomic()`` the handle is set to another value and back, and viser
    keeps only the latest message per handle and property, so clients receive
    ``value`` alone. Callbacks fired by these assignments see :func:`ours`.
    """
    with _assigning():
        if force and handle.value == value:
            with server.atomic():
                handle.value = _other(value)
                handle.value = value
        elif handle.value != value:
            handle.value = value


class Settler:
    """Commits typed numbers when typing pauses; re-sends the whole state to every client when all edits pause.

    Args:
        on_settle: Called (on the settler's thread) once no edit has come for
            :data:`COMMIT_DELAY` after the last one; it should re-send every value.
        delay: The pause [s].
    """

    def __init__(self, on_settle: Callable[[], None], delay: float = COMMIT_DELAY) -> None:
        self._on_settle = on_settle
        self._delay = delay
        self._cond = threading.Condition()
        self._typed: dict[NumberBox, tuple[str, object, float]] = {}  # box -> (text, client, when)
        self._last_edit: float | None = None  # when the last edit of any kind came, while unsettled
        self._busy = False
        self._stopping = False
        self._thread = threading.Thread(target=self._run, name="knotfield-settler", daemon=True)
        self._thread.start()

    def typed(self, box: NumberBox, text: str, client) -> None:
        with self._cond:
            now = time.monotonic()
            self._typed[box] = (text, client, now)
            self._last_edit = now
            self._cond.notify_all()

    def touched(self) -> None:
        """Some edit other than typing happened (the state is re-sent after the pause)."""
        with self._cond:
            self._last_edit = time.monotonic()
            self._cond.notify_all()

    def commit_typed(self) -> None:
        """Commit every typed value now, without waiting for the pause (a Play or an export clicked right after
        typing must use what was typed)."""
        with self._cond:
            commits = [(box, text, client) for box, (text, client, _) in self._typed.items()]
            self._typed.clear()
            self._cond.notify_all()
        for box, text, client in commits:
            box.commit(text, client)

    def pending(self, box: NumberBox) -> bool:
        """Whether ``box`` holds typed text not committed yet."""
        with self._cond:
            return box in self._typed

    def wait_idle(self, timeout: float = 10.0) -> bool:
        """Block until every typed value is committed and the state re-sent; False on timeout."""
        with self._cond:
            return self._cond.wait_for(lambda: not self._typed and self._last_edit is None and not self._busy,
                                       timeout)

    def stop(self) -> None:
        with self._cond:
            self._stopping = True
            self._cond.notify_all()
        self._thread.join(timeout=5.0)

    def _run(self) -> None:
        while True:
            with self._cond:
                while True:
                    if self._stopping:
                        return
                    now = time.monotonic()
                    due = [box for box, (_, _, when) in self._typed.items() if now - when >= self._delay]
                    settle = not due and not self._typed and self._last_edit is not None \
                        and now - self._last_edit >= self._delay
                    if due or settle:
                        break
                    times = [when for _, _, when in self._typed.values()]
                    if self._last_edit is not None:
                        times.append(self._last_edit)
                    self._cond.wait(timeout=min(times) + self._delay - now if times else None)
                commits = [(box, *self._typed.pop(box)[:2]) for box in due]
                if settle:
                    self._last_edit = None
                self._busy = True
            try:
                for box, text, client in commits:
                    box.commit(text, client)
                if settle:
                    self._on_settle()
            finally:
                with self._cond:
                    self._busy = False
                    self._cond.notify_all()


class Control:
    """A checkbox or dropdown whose edits go straight to ``apply(value)``.

    Args:
        server: The viser server (for :func:`show`).
        handle: The GUI handle (shared by every client).
        apply: Changes the state; raises ValueError to refuse (its message is shown).
        settler: Told of every edit.
        notify: ``notify(client, title, body, error=...)``.
        changed: Asks for a redraw (the refused value is put back by the next one).
    """

    def __init__(self, server, handle, apply: Callable, settler: Settler, notify: Callable,
                 changed: Callable[[], object]) -> None:
        self.server, self.handle, self._apply, self._settler, self._changed = server, handle, apply, settler, changed
        self._force_next = False
        handle.on_update(guarded(self._edited, notify))

    def _edited(self, event) -> None:
        if ours():
            return
        self._settler.touched()
        self._set(event.target.value)

    def _set(self, value) -> None:
        try:
            self._apply(value)
        except ValueError:
            self._force_next = True  # the client that sent it shows it: send the state's value back
            self._changed()
            raise

    def show(self, value, force: bool = False) -> None:
        """Show the state's ``value`` (``force``: to every client even if the server holds it already)."""
        force, self._force_next = force or self._force_next, False
        show(self.server, self.handle, value, force)


class NumberBox(Control):
    """A text box for one :class:`~app.state.NumberSetting`, committed when typing pauses.

    Its hint says the range. Text that is not a number or out of range is
    refused: the client who typed it gets a message naming the control and
    the range, and every client shows the previous value.
    """

    def __init__(self, server, gui, setting: NumberSetting, value, apply: Callable, settler: Settler,
                 notify: Callable, changed: Callable[[], object], hint: str = "") -> None:
        self.setting = setting
        self._notify = notify
        handle = gui.add_text(setting.label, setting.format(value),
                              hint=f"{hint} ({setting.describe()}; applied when you stop typing)".strip())
        super().__init__(server, handle, apply, settler, notify, changed)

    def _edited(self, event) -> None:
        if ours():
            return
        self._settler.typed(self, event.target.value, event.client)

    def commit(self, text: str, client) -> None:
        """Apply the typed ``text`` (called by the :class:`Settler`); refusals go to ``client``."""
        self._force_next = True  # whatever happens, every client shows the outcome
        try:
            self._apply(self.setting.parse(text))
        except ValueError as error:
            self._notify(client, f"{self.setting.label}: not applied", str(error), error=True)
        self._changed()

    def show(self, value, force: bool = False) -> None:
        if self._settler.pending(self):
            return  # never overwrite what someone is typing
        super().show(self.setting.format(value), force)
