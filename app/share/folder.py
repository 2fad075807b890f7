"""The static replay folder: the viser client, the recording, an index page; as files or as a zip.

::

    DIR/index.html     opens viewer.html?playbackPath=replay.viser (and the replay's camera)
    DIR/viewer.html    the viser client, copied from the installed viser wheel (one file)
    DIR/replay.viser   the recording (zstd-compressed viser messages)
    DIR/README.txt     how to open it

Browsers do not let a page opened from disk (``file://``) fetch the recording, so
the folder is served over HTTP: ``python -m http.server -d DIR``. No Python
server of ours is needed, and the folder can go on any static web host.
"""

from __future__ import annotations

import html
import io
import json
import os
import tempfile
import zipfile
from pathlib import Path

RECORDING = "replay.viser"
VIEWER = "viewer.html"
FILES = ("index.html", VIEWER, RECORDING, "README.txt")

_INDEX = """<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title}</title>
<script>
  // The viser client plays the recording named by ?playbackPath (fetched over HTTP).
  if (location.protocol !== "file:") location.replace({target_js});
</script>
<noscript><meta http-equiv="refresh" content="0; url={target}"></noscript>
</head>
<body style="font-family: system-ui, sans-serif; margin: 2em; max-width: 42em">
<h1>{title}</h1>
<p>{subtitle}</p>
<p>This replay must be served over HTTP (browsers do not let a page opened from disk read the
recording). In this folder's parent, run</p>
<pre>python -m http.server -d {folder}</pre>
<p>and open <a href="http://localhost:8000/">http://localhost:8000/</a>, or
<a href="{target}">open the replay</a> if this page is already served.</p>
</body>
</html>
"""

_README = """{title}
{underline}

{subtitle}

A static replay made by knotfield (`knotfield share`) with the viser {viser} web client.
View it with any static HTTP server, for example

    python -m http.server -d {folder}

then open http://localhost:8000/ in a browser (index.html opens {viewer}?playbackPath={recording}).
Play/pause, the time bar and the speed are at the bottom; drag to orbit, scroll to zoom.
No knotfield or Python process is needed to watch it; the folder can go on any web host.
"""


def viser_client() -> bytes:
    """The built viser client shipped in the installed viser wheel (``viser/client/build/index.html``)."""
    import viser

    path = Path(viser.__file__).parent / "client" / "build" / "index.html"
    if not path.is_file():
        raise FileNotFoundError(f"the installed viser has no built client at {path}")
    return path.read_bytes()


def replay_files(recording: bytes, camera, title: str, subtitle: str = "", folder: str = "DIR") -> dict[str, bytes]:
    """The folder's files (name -> content) for a ``.viser`` ``recording`` starting at ``camera``."""
    import viser

    target = f"{VIEWER}?playbackPath={RECORDING}&{camera.query()}"
    index = _INDEX.format(title=html.escape(title), subtitle=html.escape(subtitle), target=html.escape(target),
                          target_js=json.dumps(target), folder=html.escape(folder))
    readme = _README.format(title=title, underline="=" * len(title), subtitle=subtitle, viser=viser.__version__,
                            folder=folder, viewer=VIEWER, recording=RECORDING)
    return {"index.html": index.encode(), VIEWER: viser_client(), RECORDING: recording, "README.txt": readme.encode()}


def prepare_folder(out: Path, force: bool) -> bool:
    """Make ``out`` ready for a replay: created if missing; an existing folder with files in it is
    only reused with ``force`` (then the replay's own files are replaced, nothing else is touched).

    Returns whether the folder was created. Raises FileExistsError (without ``force``) and
    OSError (not a folder, not writable).
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"{out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise FileExistsError(f"{out} exists and is not empty; pass --force to replace the replay in it")
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile(dir=out, prefix=".knotfield-", delete=True):
        pass  # writable
    return created


def write_folder(out: Path, files: dict[str, bytes]) -> int:
    """Write ``files`` into the folder ``out`` (each file whole or not at all); returns the bytes written."""
    out = Path(out)
    for name, content in files.items():
        fd, temporary = tempfile.mkstemp(dir=out, prefix=f".{name}.")
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(content)
            os.chmod(temporary, 0o644)
            os.replace(temporary, out / name)
        except BaseException:
            Path(temporary).unlink(missing_ok=True)
            raise
    return sum(len(c) for c in files.values())


def zip_bytes(files: dict[str, bytes], folder: str) -> bytes:
    """The files as a zip archive holding one folder, ``folder``."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name, content in files.items():
            # the recording is already zstd-compressed: store it as it is
            kind = zipfile.ZIP_STORED if name == RECORDING else zipfile.ZIP_DEFLATED
            archive.writestr(f"{folder}/{name}", content, compress_type=kind)
    return buffer.getvalue()
