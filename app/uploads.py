"""Upload buttons with a size limit that holds before the file arrives, and that keep nothing.

viser 1.1.1 buffers a whole upload in memory before ``on_upload`` runs, with
no limit of its own, and keeps the last file in the button's value. Browsers
announce the size first (``FileTransferStartUpload.size_bytes``), so
:func:`add_limited_upload` refuses a file as soon as its declared size is
over the limit: the transfer is dropped at once and the parts that follow
are discarded on arrival (viser ignores parts of unknown transfers). After
the callback the button's value is emptied.

This reaches inside viser twice, for want of a public hook (both pinned to
viser 1.1.1 with :mod:`app.access`, and tested with real uploads):

- ``ViserServer._websock_server.register_handler`` to see the announcement
  (``viser._messages.FileTransferStartUpload``; handlers run in registration
  order on the event loop, so ours runs right after viser's, before any part
  is read), matched to the button by its ``_impl.uuid``;
- ``ViserServer.gui._current_file_upload_states`` to drop the transfer, then
  ``_websock_server.queue_message(FileTransferPartAck(...))`` so the browser
  re-enables its button (its own "uploading" note then closes; ours says the
  file was refused), and ``UploadButtonHandle._impl.value`` to forget the
  file (the public setter would fire the upload callbacks again).
"""

from __future__ import annotations

import threading
import traceback
from collections.abc import Callable

from viser import UploadedFile, _messages

_EMPTY = UploadedFile("", b"")
_installed: dict[int, dict[str, LimitedUpload]] = {}  # id(server) -> upload button uuid -> its upload
_lock = threading.Lock()


def _megabytes(size: int) -> str:
    return f"{size / 1e6:.1f} MB" if size >= 100_000 else f"{size} bytes"


class LimitedUpload:
    """An upload button (``handle``) whose files over ``max_bytes`` are refused; see :func:`add_limited_upload`."""

    def __init__(self, handle, label: str, max_bytes: int, on_content: Callable[[object, bytes], None],
                 on_refused: Callable[[object, str], None]) -> None:
        self.handle, self.label, self.max_bytes = handle, label, int(max_bytes)
        self._on_content, self._on_refused = on_content, on_refused

    def receive(self, client, content: bytes) -> None:
        """Handle a file that arrived: ``on_content``, or ``on_refused`` with the reason."""
        if len(content) > self.max_bytes:  # a client that announced less than it sent
            self.refuse(client, f"the file is {_megabytes(len(content))}, over the limit of "
                                f"{_megabytes(self.max_bytes)}")
            return
        try:
            self._on_content(client, content)
        except Exception as error:
            if not isinstance(error, ValueError):
                traceback.print_exc()
            self.refuse(client, str(error))

    def refuse(self, client, reason: str) -> None:
        self._on_refused(client, f"{self.label}: {reason}")


def add_limited_upload(server, gui, label: str, max_bytes: int,
                       on_content: Callable[[object, bytes], None],
                       on_refused: Callable[[object, str], None], **button_options) -> LimitedUpload:
    """``gui.add_upload_button(label, ...)`` whose files over ``max_bytes`` are refused on announcement.

    ``on_content(client, content)`` runs for an accepted file (in viser's thread
    pool); ``on_refused(client, message)`` for a refused one: over the limit, or
    one whose content ``on_content`` rejected with a ``ValueError`` (its message
    says why; any other error is a bug and its traceback is printed too).
    """
    upload = LimitedUpload(gui.add_upload_button(label, **button_options), label, max_bytes, on_content, on_refused)
    with _lock:
        limits = _installed.get(id(server))
        if limits is None:
            limits = _installed[id(server)] = {}
            _watch_announcements(server, limits)
        limits[upload.handle._impl.uuid] = upload

    @upload.handle.on_upload
    def _(event) -> None:
        content = event.target.value.content
        upload.handle._impl.value = _EMPTY  # keep nothing once handled (see the module docstring)
        upload.receive(event.client, content)

    return upload


def _watch_announcements(server, limits: dict[str, LimitedUpload]) -> None:
    def on_start(client_id, message: _messages.FileTransferStartUpload) -> None:
        upload = limits.get(message.source_component_uuid)
        if upload is None or message.size_bytes <= upload.max_bytes:
            return
        server.gui._current_file_upload_states.pop(message.transfer_uuid, None)
        # The browser keeps its upload button disabled until the transfer is acknowledged as complete:
        # acknowledge it (as viser itself does, to every client) so the user can pick another file.
        server._websock_server.queue_message(_messages.FileTransferPartAck(
            source_component_uuid=message.source_component_uuid, transfer_uuid=message.transfer_uuid,
            transferred_bytes=message.size_bytes, total_bytes=message.size_bytes))
        client = server.get_clients().get(client_id)
        reason = (f"the file is {_megabytes(message.size_bytes)}, over the limit of "
                  f"{_megabytes(upload.max_bytes)}; nothing was read")
        server.get_event_loop().run_in_executor(None, upload.refuse, client, reason)

    server._websock_server.register_handler(_messages.FileTransferStartUpload, on_start)
