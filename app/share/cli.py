"""``knotfield share RUN.json --out DIR``: a static replay folder of a knotting run; ``--video`` / ``--gif``.

RUN.json is a knotting export (``knotfield tie --export FILE`` or the timeline's
*Export run (JSON)*). The folder holds the viser client, the recording and an
index page; ``python -m http.server -d DIR`` shows it in any browser, with no
knotfield running. ``--video out.mp4`` / ``--gif out.gif`` render the same
replay in headless Debian chromium (software WebGL: about 1 s a frame at
1280x720 on 2 cores).

Bad input (a file that is not a knotting export, truncated JSON, an unwritable
or occupied ``--out``, chromium missing for a video) gets one line on stderr and
exit status 2. Nothing existing is replaced without ``--force``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

MAX_RUN_BYTES = 64 * 1024 * 1024  # as the timeline panel's upload limit


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run", metavar="RUN.json",
                        help="knotting export: from `knotfield tie --export FILE` or the timeline's Export run (JSON)")
    parser.add_argument("--out", metavar="DIR", type=Path,
                        help="write the static replay folder here (view: python -m http.server -d DIR)")
    parser.add_argument("--force", action="store_true",
                        help="replace the replay in an existing non-empty --out, and existing video files")
    parser.add_argument("--video", metavar="FILE.mp4", type=Path, help="also render the replay to an H.264 MP4")
    parser.add_argument("--gif", metavar="FILE.gif", type=Path,
                        help="also render the replay to a GIF (at most 640 px wide and 15 frames/s)")
    parser.add_argument("--fps", type=float, default=30.0,
                        help="frames per second of replay time, for the replay and the video (default 30; 1..60)")
    parser.add_argument("--size", default="1280x720",
                        help="video width x height [px] (default 1280x720; even, 64x64 to 1920x1080)")


def _load(path: str):
    from app.timeline.recording import Recording

    file = Path(path)
    if not file.is_file():
        raise ValueError(f"{path}: no such file")
    if file.stat().st_size > MAX_RUN_BYTES:
        raise ValueError(f"{path}: too large ({file.stat().st_size / 1e6:.0f} MB; at most "
                         f"{MAX_RUN_BYTES // 2**20} MB)")
    try:
        return Recording.from_json(file.read_bytes())
    except ValueError as error:
        text = str(error)
        raise ValueError(f"{path}: {text}" if text.startswith("not valid JSON")
                         else f"{path}: not a knotting export ({text})") from None


def _check_video_path(path: Path | None, suffix: str, force: bool) -> None:
    if path is None:
        return
    if path.suffix.lower() != suffix:
        raise ValueError(f"{path}: expected a {suffix} file name")
    if not path.parent.resolve().is_dir():
        raise ValueError(f"cannot write {path}: no folder {path.parent}")
    if path.exists() and not force:
        raise ValueError(f"{path} exists; pass --force to replace it")


def run(args: argparse.Namespace) -> int:
    def fail(message: str) -> int:
        print(f"knotfield share: error: {message}", file=sys.stderr)
        return 2

    from .replay import MAX_FPS
    from .video import BrowserUnavailable, chromium_problem, parse_size

    if args.out is None and args.video is None and args.gif is None:
        return fail("nothing to write: give --out DIR, --video FILE.mp4 and/or --gif FILE.gif")
    try:
        if not (1.0 <= args.fps <= MAX_FPS):
            raise ValueError(f"--fps must be between 1 and {MAX_FPS:g}, got {args.fps:g}")
        size = parse_size(args.size)
        _check_video_path(args.video, ".mp4", args.force)
        _check_video_path(args.gif, ".gif", args.force)
        recording = _load(args.run)
    except ValueError as error:
        return fail(str(error))
    if (args.video or args.gif) and (problem := chromium_problem()):
        return fail(problem)
    created = False
    if args.out is not None:
        from .folder import prepare_folder

        try:
            created = prepare_folder(args.out, args.force)
        except FileExistsError as error:
            return fail(str(error))
        except OSError as error:
            return fail(f"cannot write the replay to {args.out}: {error.strerror or error}")

    import robots

    robot = robots.load_nao()
    try:
        if args.out is not None:
            _write_folder(args.out, recording, robot, args.fps)
        if args.video or args.gif:
            _write_video(args, recording, robot, size)
    except (ValueError, OSError, BrowserUnavailable) as error:
        if created and not any(args.out.iterdir()):
            args.out.rmdir()  # leave nothing behind that was not there
        return fail(str(error))
    return 0


def _write_folder(out: Path, recording, robot, fps: float) -> None:
    from .folder import RECORDING, replay_files, write_folder
    from .replay import END_HOLD, describe_run, frame_times, record_run

    data, camera = record_run(recording, robot, fps)
    title, subtitle = describe_run(recording)
    total = write_folder(out, replay_files(data, camera, title, subtitle, folder=str(out)))
    frames = len(frame_times(recording.duration + END_HOLD, fps))
    print(f"wrote {out}/ ({total / 1e6:.2f} MB; {RECORDING} {len(data) / 1e6:.2f} MB: {frames} frames at "
          f"{fps:g} fps, {recording.duration + END_HOLD:.1f} s)")
    print(f"view it: python -m http.server -d {out}  (then open http://localhost:8000/)")


def _write_video(args, recording, robot, size: tuple[int, int]) -> None:
    from .video import knot_video

    reported = [-1]

    def progress(done: int, total: int) -> None:
        tenth = 10 * done // total
        if tenth > reported[0]:
            reported[0] = tenth
            print(f"rendering: {done}/{total} frames", flush=True)

    info = knot_video(recording, robot, size, args.fps, mp4=args.video, gif=args.gif, on_progress=progress)
    for path in (args.video, args.gif):
        if path is not None:
            print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB; {info.frames} frames of {info.size[0]}x"
                  f"{info.size[1]} at {info.fps:g} fps, {info.duration:.1f} s"
                  + (", GIF at most 640 px wide and 15 fps" if path == args.gif else "") + ")")
