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
_installed: dict[int, dict[str, tuple[int, str, Callable]]] = {}  # id(server) -> upload uuid -> (limit, label, refused)
_lock = threading.Lock()


def _megabytes(size: int) -> str:
    return f"{size / 1e6:.1f} MB" if size >= 100_000 else f"{size} bytes"


def add_limited_upload(server, gui, label: str, max_bytes: int,
                       on_content: Callable[[object, bytes], None],
                       on_refused: Callable[[object, str], None], **button_options):
    """``gui.add_upload_button(label, ...)`` whose files over ``max_bytes`` are refused on announcement.

    ``on_content(client, content)`` runs for an accepted file (in viser's thread
    pool); ``on_refused(client, message)`` for a refused one: over the limit, or
    one whose content ``on_content`` rejected with a ``ValueError`` (its message
    says why; any other error is a bug and its traceback is printed too).
    Returns the handle.
    """
    handle = gui.add_upload_button(label, **button_options)
    with _lock:
        limits = _installed.get(id(server))
        if limits is None:
            limits = _installed[id(server)] = {}
            _watch_announcements(server, limits)
        limits[handle._impl.uuid] = (int(max_bytes), label, on_refused)

    @handle.on_upload
    def _(event) -> None:
        content = event.target.value.content
        handle._impl.value = _EMPTY  # keep nothing once handled (see the module docstring)
        if len(content) > max_bytes:  # a client that announced less than it sent
            on_refused(event.client, f"{label}: the file is {_megabytes(len(content))}, "
                       f"over the limit of {_megabytes(max_bytes)}")
            return
        try:
            on_content(event.client, content)
        except Exception as error:
            if not isinstance(error, ValueError):
                traceback.print_exc()
            on_refused(event.client, f"{label}: {error}")

    return handle


def _watch_announcements(server, limits: dict[str, tuple[int, str, Callable]]) -> None:
    def on_start(client_id, message: _messages.FileTransferStartUpload) -> None:
        entry = limits.get(message.source_component_uuid)
        if entry is None or message.size_bytes <= entry[0]:
            return
        max_bytes, label, on_refused = entry
        server.gui._current_file_upload_states.pop(message.transfer_uuid, None)
        # The browser keeps its upload button disabled until the transfer is acknowledged as complete:
        # acknowledge it (as viser itself does, to every client) so the user can pick another file.
        server._websock_server.queue_message(_messages.FileTransferPartAck(
            source_component_uuid=message.source_component_uuid, transfer_uuid=message.transfer_uuid,
            transferred_bytes=message.size_bytes, total_bytes=message.size_bytes))
        client = server.get_clients().get(client_id)
        text = (f"{label}: the file is {_megabytes(message.size_bytes)}, over the limit of "
                f"{_megabytes(max_bytes)}; nothing was read")
        server.get_event_loop().run_in_executor(None, on_refused, client, text)

    server._websock_server.register_handler(_messages.FileTransferStartUpload, on_start)
