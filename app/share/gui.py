"""Share buttons in the app: the timeline panel's *Export replay (.zip)* and *Export video (MP4)*,
and the main panel's *Export insertion replay (.zip)*.

The panels only call :func:`add_timeline_share` / :func:`add_insertion_share`; the work is
here. An export runs in the clicking browser's callback (viser runs sync callbacks on a
thread pool) and ends in a download for that browser only; one export runs at a time, a
second click is refused with a notification.

*Export video* is rendered by the user's own browser (``client.get_render``) from the
camera view they have when they click, at most 1280x720: the timeline seeks to each
frame, the browser renders it, ffmpeg encodes it. While it renders, the replay is paused
and a caption label (the paper's step) is shown in the scene for everyone.
"""

from __future__ import annotations

import tempfile
import threading
from pathlib import Path

import viser

from ..guard import guarded

PROGRESS_EVERY = 15  # frames between progress updates in the notification


def fit_size(width: int, height: int, limit: tuple[int, int] = (1280, 720)) -> tuple[int, int]:
    """The largest even size within ``limit`` and within ``width`` x ``height``, with its aspect [px]."""
    if width <= 0 or height <= 0:
        raise ValueError("the browser has not reported its view size yet; try again in a moment")
    scale = min(1.0, limit[0] / width, limit[1] / height)
    return max(64, int(width * scale) // 2 * 2), max(64, int(height * scale) // 2 * 2)


class _Exports:
    """One export at a time, with a progress notification for the clicking client."""

    def __init__(self) -> None:
        self._busy = threading.Lock()

    def run(self, client, title: str, work):
        if not self._busy.acquire(blocking=False):
            raise ValueError("an export is already running; wait for it to finish")
        note = client.add_notification(title, "starting…", loading=True, with_close_button=False) if client else None

        def progress(text: str) -> None:
            if note is not None:
                note.body = text

        try:
            return work(progress)
        finally:
            if note is not None:
                note.remove()
            self._busy.release()


class TimelineShare:
    """The timeline panel's share buttons (see :func:`add_timeline_share`)."""

    def __init__(self, panel) -> None:
        self.panel = panel
        self._exports = _Exports()

    def _recording(self):
        if self.panel.recording is None:
            raise ValueError("no run to export yet: press Run first (or load a run)")
        return self.panel.recording

    def replay_zip(self, client) -> bytes:
        """The static replay folder of the shown run, zipped, sent to ``client``; returns the zip."""
        from .folder import replay_files, zip_bytes
        from .replay import describe_run, record_run

        rec = self._recording()

        def work(progress) -> bytes:
            progress(f"recording {rec.duration:.1f} s of replay…")
            data, camera = record_run(rec, self.panel.robot)
            title, subtitle = describe_run(rec)
            folder = f"knotfield_replay_{rec.knot}"
            return zip_bytes(replay_files(data, camera, title, subtitle, folder=folder), folder)

        archive = self._exports.run(client, "Preparing the replay", work)
        if client is not None:
            client.send_file_download(f"knotfield_replay_{rec.knot}.zip", archive, save_immediately=True)
            self.panel.notify(client, "Replay exported",
                              f"{len(archive) / 1e6:.1f} MB: unzip, then `python -m http.server -d "
                              f"knotfield_replay_{rec.knot}` and open http://localhost:8000/")
        return archive

    def video(self, client, fps: float | None = None) -> bytes:
        """An MP4 of the shown run rendered by ``client``'s browser from its current view, at ``fps``
        (default :data:`~.replay.FPS`); sent to it."""
        from .replay import END_HOLD, FPS, Camera, Caption, frame_times, knot_caption
        from .video import VideoFiles, render

        rec = self._recording()
        panel = self.panel
        cam = client.camera
        size = fit_size(cam.image_width, cam.image_height)
        camera = Camera(tuple(map(float, cam.position)), tuple(map(float, cam.look_at)), float(cam.fov))
        fps = FPS if fps is None else float(fps)
        times = frame_times(rec.duration + END_HOLD, fps)

        def work(progress) -> bytes:
            panel.player.pause()
            caption = Caption(panel.server, camera, name="/share/caption")  # sized for the user's view

            def show(t: float) -> bool:
                if not panel.player.wait(panel.seek(min(t, rec.duration)), timeout=10.0):
                    raise TimeoutError("the timeline did not draw the frame within 10 s")
                changed = caption.show(knot_caption(rec, t))
                panel.server.flush()
                return changed

            try:
                with tempfile.TemporaryDirectory(prefix="knotfield-video-") as folder:
                    path = Path(folder) / "replay.mp4"
                    with VideoFiles(size, fps, mp4=path) as out:
                        for frame in render(client, show, times, camera, size):
                            out.add(frame)
                            if out.frames % PROGRESS_EVERY == 0:
                                progress(f"frame {out.frames} of {len(times)} ({size[0]}x{size[1]}, {fps:g} fps)")
                    return path.read_bytes()
            finally:
                caption.remove()

        mp4 = self._exports.run(client, "Rendering the video in your browser", work)
        client.send_file_download(f"knotfield_{rec.knot}.mp4", mp4, save_immediately=True)
        panel.notify(client, "Video exported", f"{len(times)} frames, {size[0]}x{size[1]} at {fps:g} fps, "
                                               f"{len(mp4) / 1e6:.1f} MB")
        return mp4


def add_timeline_share(panel) -> TimelineShare:
    """Add *Export replay (.zip)* and *Export video (MP4)* to the timeline panel's current GUI folder."""
    gui = panel.server.gui
    share = TimelineShare(panel)
    replay = gui.add_button("Export replay (.zip)", icon=viser.Icon.DOWNLOAD,
                            hint="A folder anyone can open in a browser: python -m http.server -d FOLDER")
    video = gui.add_button("Export video (MP4)", icon=viser.Icon.MOVIE,
                           hint="Rendered by your browser from your current view (at most 1280x720, 30 fps)")
    replay.on_click(guarded(lambda e: share.replay_zip(e.client), panel.notify))
    video.on_click(guarded(lambda e: share.video(e.client), panel.notify))
    return share


class InsertionShare:
    """The main panel's *Export insertion replay (.zip)* (see :func:`add_insertion_share`)."""

    def __init__(self, app) -> None:
        self.app = app
        self._exports = _Exports()

    def replay_zip(self, client) -> bytes:
        """The live scene's current insertion as a static replay folder, zipped, sent to ``client``."""
        from .folder import replay_files, zip_bytes
        from .replay import record_insertion

        def work(progress) -> bytes:
            snapshot, solution = self.app.latest()
            data, camera = record_insertion(self.app.robot, snapshot, solution)
            sides = " and ".join(p.side for p in solution.plans)
            title = "knotfield: insertion by the virtual magnetic field"
            subtitle = (f"NAO's {sides} hand follows the Biot-Savart field of a virtual current in the loop "
                        f"(alpha {snapshot.alpha:g}, beta {snapshot.beta:g}, gamma {1e3 * snapshot.gamma:g} mm).")
            return zip_bytes(replay_files(data, camera, title, subtitle, folder="knotfield_insertion"),
                             "knotfield_insertion")

        archive = self._exports.run(client, "Preparing the replay", work)
        if client is not None:
            client.send_file_download("knotfield_insertion_replay.zip", archive, save_immediately=True)
        return archive


def add_insertion_share(server: viser.ViserServer, app) -> InsertionShare:
    """Add a *Share* folder to the main panel with *Export insertion replay (.zip)*."""
    share = InsertionShare(app)
    with server.gui.add_folder("Share", expand_by_default=False):
        button = server.gui.add_button("Export insertion replay (.zip)", icon=viser.Icon.DOWNLOAD,
                                       hint="The arm playing the current insertion, with the loop and field "
                                            "lines, as a folder anyone can open in a browser")
    button.on_click(guarded(lambda e: share.replay_zip(e.client), app.notify))
    return share
