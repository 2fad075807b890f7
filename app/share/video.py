"""Videos of a replay: frames rendered by a browser (viser's ``get_render``), encoded by ffmpeg.

The frames come from a real viser client: headless Debian chromium (driven by
playwright, software WebGL) for ``knotfield share --video``, or the user's own
browser for the timeline panel's *Export video*. Each frame is drawn first and
then requested with ``client.get_render`` from a fixed camera; the step caption
is the replay's scene label, so it is in every frame. The headless path draws on
the client's own scene (``client.scene``): the draw and the render request then
travel in one ordered message stream, so a frame never shows the previous state.

Encoding uses the ffmpeg binary that the ``imageio-ffmpeg`` wheel ships: H.264
(libx264, yuv420p, CRF 20, ``+faststart`` for the web) for MP4; GIF with one
palette computed for the whole clip, at most :data:`GIF_MAX_WIDTH` px wide and
:data:`GIF_MAX_FPS` frames per second (GIFs get large fast).
"""

from __future__ import annotations

import contextlib
import os
import re
import tempfile
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

VIDEO_SIZE = (1280, 720)  # default width, height [px]
MIN_SIZE = (64, 64)
MAX_SIZE = (1920, 1080)
GIF_MAX_WIDTH = 640  # [px]
GIF_MAX_FPS = 15.0
RENDER_TIMEOUT = 60.0  # one frame from the browser, at most [s] (software WebGL is slow)
SETTLE_TIMEOUT = 90.0  # the browser has loaded the scene (meshes, label glyphs), at most [s]
CRF = 20  # H.264 constant rate factor: visually lossless for this kind of scene


class BrowserUnavailable(RuntimeError):
    """No browser to render with (Debian chromium or playwright missing)."""


def parse_size(text: str) -> tuple[int, int]:
    """``"1280x720"`` -> (1280, 720); even sizes (H.264 4:2:0) within :data:`MIN_SIZE`..:data:`MAX_SIZE`."""
    match = re.fullmatch(r"\s*(\d+)\s*[xX×]\s*(\d+)\s*", str(text))
    if not match:
        raise ValueError(f"size must look like 1280x720 (width x height in pixels), got {text!r}")
    width, height = int(match.group(1)), int(match.group(2))
    if not (MIN_SIZE[0] <= width <= MAX_SIZE[0] and MIN_SIZE[1] <= height <= MAX_SIZE[1]):
        raise ValueError(f"size {width}x{height} is out of range: {MIN_SIZE[0]}x{MIN_SIZE[1]} to "
                         f"{MAX_SIZE[0]}x{MAX_SIZE[1]}")
    if width % 2 or height % 2:
        raise ValueError(f"size {width}x{height}: width and height must be even (H.264, 4:2:0)")
    return width, height


def chromium_problem() -> str | None:
    """Why the headless renderer cannot run here (None: it can)."""
    from app.screenshot import CHROMIUM

    if not Path(CHROMIUM).exists():
        return f"Debian chromium is not installed at {CHROMIUM} (apt-get install chromium); cannot render video"
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "playwright is not installed (pip install '.[browser]'); cannot render video"
    return None


# ---------------------------------------------------------------- encoding
class _Encoder:
    """One ffmpeg process fed RGB frames, writing to a temporary file renamed into place on success."""

    def __init__(self, path: Path, size: tuple[int, int], fps: float, kind: str) -> None:
        import imageio_ffmpeg

        self.path = Path(path)
        fd, self._partial = tempfile.mkstemp(dir=self.path.parent, prefix=f".{self.path.name}.")
        os.close(fd)
        if kind == "mp4":
            codec, pix_fmt = "libx264", "yuv420p"
            params = ["-crf", str(CRF), "-preset", "medium", "-movflags", "+faststart", "-f", "mp4"]
        else:
            codec, pix_fmt = "gif", None
            gif_fps = min(fps, GIF_MAX_FPS)
            params = ["-vf", f"fps={gif_fps:g},scale='min({GIF_MAX_WIDTH},iw)':-2:flags=lanczos,"
                             "split[a][b];[a]palettegen[p];[b][p]paletteuse", "-loop", "0", "-f", "gif"]
        self._writer = imageio_ffmpeg.write_frames(self._partial, size, fps=fps, codec=codec, pix_fmt_out=pix_fmt,
                                                   quality=None, macro_block_size=1, ffmpeg_log_level="error",
                                                   output_params=params)
        self._writer.send(None)

    def add(self, frame: np.ndarray) -> None:
        self._writer.send(np.ascontiguousarray(frame[..., :3], dtype=np.uint8))

    def finish(self, ok: bool) -> None:
        try:
            self._writer.close()
        finally:
            if ok:
                os.chmod(self._partial, 0o644)
                os.replace(self._partial, self.path)
            else:
                Path(self._partial).unlink(missing_ok=True)


class VideoFiles:
    """Frames (H, W, 3) uint8 to an MP4 and/or a GIF; use as a context manager (files appear on success)."""

    def __init__(self, size: tuple[int, int], fps: float, mp4: Path | None = None, gif: Path | None = None) -> None:
        self.size, self.fps, self.frames = size, fps, 0
        self._encoders = [_Encoder(p, size, fps, kind) for p, kind in ((mp4, "mp4"), (gif, "gif")) if p is not None]

    def add(self, frame: np.ndarray) -> None:
        if frame.shape[:2] != (self.size[1], self.size[0]):
            raise ValueError(f"frame of {frame.shape[1]}x{frame.shape[0]} px in a {self.size[0]}x{self.size[1]} video")
        for encoder in self._encoders:
            encoder.add(frame)
        self.frames += 1

    def __enter__(self) -> VideoFiles:
        return self

    def __exit__(self, kind, value, traceback) -> None:
        errors = []
        for encoder in self._encoders:
            try:
                encoder.finish(ok=kind is None)
            except Exception as error:  # finish the others; report the first
                errors.append(error)
        if errors and kind is None:
            raise errors[0]


# ---------------------------------------------------------------- rendering
def render(client, show: Callable[[float], bool], times: Iterable[float], camera, size: tuple[int, int],
           timeout: float = RENDER_TIMEOUT):
    """Yield one frame (H, W, 3) per time: ``show(t)`` draws it, the client renders it from ``camera``.

    When ``show`` returns True (a caption changed) the frame is rendered twice and the first
    discarded: the viser client lays out a new label text one frame after it arrives.
    """
    width, height = size
    wxyz, position = camera.wxyz, np.asarray(camera.position, float)

    def one() -> np.ndarray:
        return client.get_render(height, width, wxyz=wxyz, position=position, fov=camera.fov, timeout=timeout)

    for t in times:
        if show(float(t)):
            one()
        yield one()


def settle(client, camera, size: tuple[int, int], timeout: float = SETTLE_TIMEOUT) -> None:
    """Wait until the browser has loaded the scene: three equal renders spanning at least 1 s.

    Meshes (GLB) and label glyphs load asynchronously in the browser; ``get_render`` does
    not wait for them, so the first frames of a fresh page could miss the robot.
    """
    small = (max(MIN_SIZE[0], size[0] // 4 // 2 * 2), max(MIN_SIZE[1], size[1] // 4 // 2 * 2))
    deadline = time.monotonic() + timeout
    same, first_same, previous = 0, 0.0, None
    while time.monotonic() < deadline:
        (frame,) = render(client, lambda t: False, [0.0], camera, small)
        if previous is not None and np.array_equal(frame, previous):
            same += 1
            if same >= 2 and time.monotonic() - first_same >= 1.0:
                return
        else:
            same, first_same = 0, time.monotonic()
        previous = frame
        time.sleep(0.25)
    raise TimeoutError(f"the browser did not finish loading the scene within {timeout:.0f} s")


@contextlib.contextmanager
def headless_client(server, size: tuple[int, int], browser=None):
    """A viser client in headless Debian chromium (a page of ``browser``, or a fresh chromium)."""
    problem = chromium_problem()
    if problem:
        raise BrowserUnavailable(problem)
    from app.screenshot import CHROMIUM, CHROMIUM_ARGS

    with contextlib.ExitStack() as stack:
        if browser is None:
            from playwright.sync_api import sync_playwright

            playwright = stack.enter_context(sync_playwright())
            browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            stack.callback(browser.close)
        context = browser.new_context(viewport={"width": size[0], "height": size[1]})
        stack.callback(context.close)
        before = set(server.get_clients())
        page = context.new_page()
        page.goto(f"http://127.0.0.1:{server.get_port()}/?fixedDpr=1")  # full resolution, no adaptive DPR
        deadline = time.monotonic() + SETTLE_TIMEOUT
        while not (set(server.get_clients()) - before):
            if time.monotonic() > deadline:
                raise TimeoutError("chromium did not connect to the replay server")
            time.sleep(0.05)
        (client_id,) = set(server.get_clients()) - before
        yield server.get_clients()[client_id]


@dataclass(frozen=True)
class VideoInfo:
    """What was written: frames, size (width, height) [px], frame rate [1/s], replay length [s]."""

    frames: int
    size: tuple[int, int]
    fps: float
    duration: float


def knot_video(recording, robot, size: tuple[int, int] = VIDEO_SIZE, fps: float | None = None,
               mp4: Path | None = None, gif: Path | None = None,
               on_progress: Callable[[int, int], None] | None = None, browser=None) -> VideoInfo:
    """Render the replay of a knotting run (as ``knotfield share`` records it) to an MP4 and/or GIF.

    Args:
        recording: The run (:class:`~app.timeline.recording.Recording`).
        robot: The ``robots.Robot`` it was made with.
        size: Width, height [px] (see :func:`parse_size`).
        fps: Frames per second of replay time (default :data:`~.replay.FPS`).
        mp4, gif: Output files (at least one).
        on_progress: ``(frames done, frames in all)`` after each frame.
        browser: A playwright chromium ``Browser`` to open the page in (default: launch one).

    Raises BrowserUnavailable without chromium, ValueError for bad arguments.
    """
    from .replay import FPS, KnotReplay, caption_scale, frame_times, quiet_server

    if mp4 is None and gif is None:
        raise ValueError("no output: give an MP4 or a GIF path")
    fps = FPS if fps is None else float(fps)
    size = parse_size(f"{size[0]}x{size[1]}")
    with quiet_server() as server, headless_client(server, size, browser) as client:
        # on the client's own scene: draws and render requests stay in order
        replay = KnotReplay(client, robot, recording, caption=caption_scale(size[1]))
        times = frame_times(replay.duration, fps)
        replay.show(0.0)
        settle(client, replay.camera, size)
        with VideoFiles(size, fps, mp4=mp4, gif=gif) as out:
            for frame in render(client, replay.show, times, replay.camera, size):
                out.add(frame)
                if on_progress is not None:
                    on_progress(out.frames, len(times))
        return VideoInfo(out.frames, size, fps, float(times[-1]))

