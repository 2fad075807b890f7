"""``knotfield bench startup``: how long a new user waits, a fresh install beside a warm start, in one run.

"Fresh" is a new process with a new, empty ``NUMBA_CACHE_DIR``: nothing
compiled, as right after ``pip install``. "Warm" is a new process with a cache
that ``python -m field.precompile`` (what the Dockerfile runs) filled. Times are
from process start:

- ``knotfield serve``: the page answers (HTTP 200) and the websocket delivers
  its first scene messages ("GUI served"), then the first complete scene (the
  field lines and the insertion path drawn, the results of the first
  recompute). On a fresh install the NumPy references serve until the
  compiled kernels take over; when that happens is measured in a process of
  its own (``field.compile_in_background`` then ``field.wait_for_compiled_kernels``).
- ``knotfield study noise``: the progress bar's first move (the first chunk done).
- ``robots.knotting.tie``: the first simulated control tick (``knotfield tie``
  itself prints its log only at the end).

Target (issue 12): on a fresh install, the GUI served with the scene drawn in
< 5 s, and no more than 5 s before the study's and the tie's work starts.
"""

from __future__ import annotations

import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import textwrap
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
TARGET_S = 5.0
TIMEOUT_S = 180.0

_TIE_PROBE = textwrap.dedent("""
    import os, sys, time
    from robots.knotting import tie
    def on_tick(scene, status):
        print("first tick", flush=True)
        os._exit(0)
    tie("0_1", max_time=5.0, on_tick=on_tick)
    sys.exit("tie ended without a tick")
""")

_TAKEOVER_PROBE = textwrap.dedent("""
    import time
    started = time.perf_counter()
    import field
    field.compile_in_background()
    assert field.wait_for_compiled_kernels(timeout=600)
    print(f"took over after {time.perf_counter() - started:.3f}", flush=True)
""")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env(cache: Path) -> dict[str, str]:
    return dict(os.environ, NUMBA_CACHE_DIR=str(cache),
                PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])))


def _decode(raw: bytes) -> tuple[list[dict], list[int]]:
    """viser's wire format: two little-endian sizes, zstd-compressed msgpack, then the binary buffers."""
    import msgspec
    import zstandard

    size, compressed = int.from_bytes(raw[:8], "little"), int.from_bytes(raw[8:16], "little")
    payload = msgspec.msgpack.decode(zstandard.ZstdDecompressor().decompress(raw[16:16 + compressed],
                                                                               max_output_size=size))
    return payload["messages"], list(payload["binaryBufferLengths"])


def serve_times(cache: Path) -> tuple[float, float, float]:
    """Seconds from process start to HTTP 200, to the first scene message, to the first complete scene."""
    import viser
    from websockets.sync.client import connect

    port = _free_port()
    began = time.perf_counter()
    process = subprocess.Popen([sys.executable, "-m", "app.cli", "serve", "--port", str(port)], cwd=ROOT,
                               env=_env(cache), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        while True:
            if process.poll() is not None:
                raise RuntimeError("knotfield serve exited while starting")
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}", timeout=2) as response:
                    if response.status == 200:
                        break
            except OSError:
                time.sleep(0.02)
        http = time.perf_counter() - began
        first_scene = None
        drawn: dict[str, bool] = {}
        with connect(f"ws://127.0.0.1:{port}", subprotocols=[f"viser-v{viser.__version__}"], max_size=None,
                     compression=None) as ws:
            while time.perf_counter() - began < TIMEOUT_S:
                messages, buffers = _decode(ws.recv(timeout=TIMEOUT_S))
                for message in messages:
                    name = message.get("name")
                    if first_scene is None and isinstance(name, str):
                        first_scene = time.perf_counter() - began
                    if name in ("/field_lines", "/insertion/path"):
                        points = (message.get("props") or message.get("updates") or {}).get("points")
                        if isinstance(points, dict) and "__binary_index" in points:
                            # The nodes start as one zero segment (2 points x 3 float32 = 24 bytes).
                            drawn[name] = buffers[points["__binary_index"]] > 24
                if len(drawn) == 2 and all(drawn.values()):
                    return http, first_scene, time.perf_counter() - began
        raise RuntimeError(f"no complete scene within {TIMEOUT_S:.0f} s")
    finally:
        process.terminate()
        process.wait(timeout=30)


def _time_until(command: list[str], cache: Path, pattern: bytes, stream: str) -> float:
    """Seconds from starting ``command`` until ``pattern`` appears on its ``stream`` ("stdout" or "stderr")."""
    began = time.perf_counter()
    pipes = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, stream: subprocess.PIPE}
    process = subprocess.Popen(command, cwd=ROOT, env=_env(cache), **pipes)
    seen = b""
    try:
        reader = getattr(process, stream)
        while chunk := reader.read1(4096):
            seen += chunk
            if re.search(pattern, seen):
                return time.perf_counter() - began
        raise RuntimeError(f"{' '.join(command[1:4])} ended without printing {pattern!r}: {seen[-300:]!r}")
    finally:
        process.terminate()
        process.wait(timeout=60)


def study_time(cache: Path, out: Path, quick: bool) -> float:
    command = [sys.executable, "-m", "app.cli", "study", "noise", "--out", str(out)]
    if quick:
        command += ["--trajectories", "250", "--sigmas", "0,0.3"]
    return _time_until(command, cache, rb"\s[1-9]\d*/\d+", "stderr")  # tqdm's count leaves 0


def tie_time(cache: Path) -> float:
    return _time_until([sys.executable, "-c", _TIE_PROBE], cache, rb"first tick", "stdout")


def main(quick: bool = False) -> int:
    work = Path(tempfile.mkdtemp(prefix="knotfield-bench-startup-"))
    try:
        def fresh() -> Path:
            return Path(tempfile.mkdtemp(dir=work, prefix="numba-cache-"))

        rows = []
        http, gui, scene = serve_times(fresh())
        rows.append(("serve, fresh", http, gui, scene))
        takeover = float(_time_until([sys.executable, "-c", _TAKEOVER_PROBE], fresh(), rb"took over", "stdout"))
        warm = fresh()
        began = time.perf_counter()
        subprocess.run([sys.executable, "-m", "field.precompile"], cwd=ROOT, env=_env(warm), check=True)
        full_compile = time.perf_counter() - began
        http, gui, scene = serve_times(warm)
        rows.append(("serve, warm", http, gui, scene))
        study = {"fresh": study_time(fresh(), work / "study-fresh", quick),
                 "warm": study_time(warm, work / "study-warm", quick)}
        tie = {"fresh": tie_time(fresh()), "warm": tie_time(warm)}
    finally:
        shutil.rmtree(work, ignore_errors=True)

    print("\nknotfield start-up, from process start [s] (fresh: an empty NUMBA_CACHE_DIR; warm: a filled one)")
    print(f"{'':<14} {'HTTP 200':>9} {'GUI served':>11} {'scene drawn':>12}")
    for name, http, gui, scene in rows:
        print(f"{name:<14} {http:9.2f} {gui:11.2f} {scene:12.2f}")
    print(f"fresh serve: the compiled kernels took over after {takeover:.2f} s (NumPy references until then)")
    print(f"knotfield study noise, progress bar's first move: fresh {study['fresh']:.2f} s, warm {study['warm']:.2f} s")
    print(f"robots.knotting.tie, first simulated tick: fresh {tie['fresh']:.2f} s, warm {tie['warm']:.2f} s")
    print(f"python -m field.precompile (every kernel, what the Dockerfile runs): {full_compile:.2f} s")
    misses = [label for label, value in (("serve scene drawn, fresh", rows[0][3]), ("study, fresh", study["fresh"]),
                                         ("tie, fresh", tie["fresh"])) if value >= TARGET_S]
    print(f"TARGET MISSED (< {TARGET_S:.0f} s): {', '.join(misses)}" if misses else
          f"all fresh-install targets met (< {TARGET_S:.0f} s)")
    return 1 if misses and not quick else 0
