"""Raw websocket clients of a viser server, for the benchmarks: they read everything a browser would.

Each :class:`RawClient` decodes viser 1.1.1's wire format (the browser
client's, read from the installed ``viser/infra/_infra.py``: per window an
8-byte size, an 8-byte compressed size, a zstd-compressed msgpack
``{"messages": [...]}`` and binary buffers) and keeps its own copy of every
GUI value and markdown, the way a browser tab in the background applies them.
It reports a camera first (viser counts a connection as a client, and runs
GUI callbacks for its edits, only after its first ``ViewerCameraMessage``), then
edits the way the browser does: ``GuiUpdateMessage(uuid, {"value": ...})``.
This is no public API of viser (there is none for a client); the benchmark
fails loudly (KeyError on a label) if the format changes.
"""

from __future__ import annotations

import threading
import time

import msgspec
import zstandard

_GUI_WITH_VALUE = ("GuiTextMessage", "GuiDropdownMessage", "GuiCheckboxMessage", "GuiNumberMessage",
                   "GuiSliderMessage")


def decode_window(frame: bytes) -> list[dict]:
    """The messages of one server -> client websocket frame."""
    size = int.from_bytes(frame[:8], "little")
    compressed = int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(frame[16:16 + compressed], max_output_size=size)
    return msgspec.msgpack.decode(inner)["messages"]


class RawClient:
    """One connection reading every message on its own thread; GUI state by label.

    Attributes:
        values: uuid -> the GUI value this client shows.
        markdown: uuid -> the markdown this client shows.
        arrived: uuid -> perf_counter time [s] the value or markdown last changed to what it is now.
    """

    def __init__(self, port: int) -> None:
        import viser
        from websockets.sync.client import connect

        self._ws = connect(f"ws://127.0.0.1:{port}", subprotocols=[f"viser-v{viser.__version__}"], max_size=None,
                           compression=None, open_timeout=30)
        self.values: dict[str, object] = {}
        self.markdown: dict[str, str] = {}
        self.arrived: dict[str, float] = {}
        self._uuid_by_label: dict[str, str] = {}
        self._markdown_order: list[str] = []
        self._cond = threading.Condition()
        self._closed = False
        self.replayed = threading.Event()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()
        self._send({"type": "ViewerCameraMessage", "wxyz": (1.0, 0.0, 0.0, 0.0), "position": (0.62, -0.52, 0.58),
                    "fov": 1.0, "near": 0.01, "far": 100.0, "image_height": 480, "image_width": 640,
                    "look_at": (0.12, 0.06, 0.33), "up_direction": (0.0, 0.0, 1.0)})

    def _send(self, message: dict) -> None:
        self._ws.send(msgspec.msgpack.encode(message))

    def _read(self) -> None:
        while not self._closed:
            try:
                frame = self._ws.recv(timeout=0.2)
            except TimeoutError:
                continue
            except Exception:  # connection closed
                return
            now = time.perf_counter()
            with self._cond:
                for message in decode_window(frame):
                    kind = message["type"]
                    if kind in _GUI_WITH_VALUE:
                        self._uuid_by_label[message["props"]["label"]] = message["uuid"]
                        self.values[message["uuid"]] = message["value"]
                    elif kind == "GuiMarkdownMessage":
                        self.markdown[message["uuid"]] = message["props"]["_markdown"]
                        self._markdown_order.append(message["uuid"])
                    elif kind == "GuiUpdateMessage":
                        updates = message["updates"]
                        uuid = message["uuid"]
                        if "value" in updates and self.values.get(uuid) != updates["value"]:
                            self.values[uuid] = updates["value"]
                            self.arrived[uuid] = now
                        if "_markdown" in updates and self.markdown.get(uuid) != updates["_markdown"]:
                            self.markdown[uuid] = updates["_markdown"]
                            self.arrived[uuid] = now
                    elif kind == "ReplayDoneMessage":
                        self.replayed.set()
                self._cond.notify_all()

    def uuid(self, label: str) -> str:
        """The uuid of the GUI input labelled ``label``."""
        with self._cond:
            return self._uuid_by_label[label]

    def markdown_uuid(self, starts_with: str) -> str:
        """The uuid of the first markdown whose text starts with ``starts_with``."""
        with self._cond:
            return next(u for u in self._markdown_order if self.markdown[u].startswith(starts_with))

    def edit(self, uuid: str, value) -> float:
        """Send an edit as a browser does, show it locally as the browser would; the send time [s]."""
        with self._cond:
            self.values[uuid] = value
            now = self.arrived[uuid] = time.perf_counter()
        self._send({"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": value}})
        return now

    def wait(self, predicate, timeout: float) -> bool:
        """Until ``predicate(self)`` holds (checked on every message); False on timeout."""
        with self._cond:
            return self._cond.wait_for(lambda: predicate(self), timeout)

    def close(self) -> None:
        self._closed = True
        try:
            self._ws.close()
        finally:
            self._thread.join(timeout=5)
