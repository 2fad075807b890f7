"""``knotfield bench app``: the browser app's server-side speed (no browser).

- change -> flush: a control point moves, the worker recomputes field lines
  (32 x 400 steps), the insertion and IK along it for the default scene
  (64-segment loop), assigns the nodes and flushes. Target: median < 15 ms,
  p95 < 30 ms.
- live mode: ticks per second with every disturbance on (target >= 30), and
  the compute time of one tick.
- startup: ``knotfield serve`` process start until the page answers with the
  GUI ready (target < 5 s, compile caches warm).
"""

from __future__ import annotations

import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def change_to_flush(app, repeats: int) -> np.ndarray:
    """Seconds from a control-point change to the updated nodes flushed, per repeat."""
    start = app.state.snapshot().control_points[0].copy()
    times = []
    for i in range(repeats + 5):
        began = time.perf_counter()
        app.on_point_moved(0, start + [0.0, 0.0, 0.001 * (i % 7)], None)
        app.worker.wait()
        if i >= 5:  # the first few include one-time costs
            times.append(time.perf_counter() - began)
    return np.array(times)


def live_rate(app, seconds: float) -> tuple[float, np.ndarray]:
    p = app.panels
    for switch in (p.noise, p.cylindrical, p.wave, p.motion):
        switch.value = True
    app.set(max_steps=1000)
    app.toggle_live(None)
    time.sleep(seconds)
    rate, tick_ms = app.motion.ticks_per_second(), np.array(app.motion.tick_ms)
    app.motion.stop()
    return rate, tick_ms


def startup_seconds() -> float:
    """Process start of ``python -m app.cli serve --port 0`` until the page is served with the GUI ready."""
    began = time.perf_counter()
    process = subprocess.Popen([sys.executable, "-m", "app.cli", "serve", "--port", "0"], cwd=ROOT,
                               stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        for line in process.stdout:
            if "ready" in line:
                url = line.split(" at ")[1].split()[0]
                urllib.request.urlopen(url, timeout=10).read()
                return time.perf_counter() - began
        raise RuntimeError("knotfield serve exited before it was ready")
    finally:
        process.terminate()
        process.wait(timeout=10)


def main(quick: bool = False) -> int:
    import viser

    import robots
    from app.viewer import App

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    app = App(server, robots.load_nao())
    app.worker.wait(timeout=60)
    try:
        flush_ms = 1e3 * change_to_flush(app, 40 if quick else 300)
        rate, tick_ms = live_rate(app, 1.5 if quick else 4.0)
    finally:
        app.close()
        server.stop()
    startups = [startup_seconds() for _ in range(1 if quick else 3)]

    median, p95 = np.median(flush_ms), np.percentile(flush_ms, 95)
    print(f"change -> flush (default scene, {len(flush_ms)} changes): median {median:.1f} ms, "
          f"p95 {p95:.1f} ms  [target < 15 / < 30 ms]")
    print(f"live mode, all disturbances on: {rate:.1f} ticks/s, tick compute median {np.median(tick_ms):.1f} ms, "
          f"p95 {np.percentile(tick_ms, 95):.1f} ms  [target >= 30 ticks/s]")
    print(f"startup (process start -> GUI served): median {np.median(startups):.2f} s of {len(startups)}  "
          f"[target < 5 s]")
    ok = median < 15 and p95 < 30 and rate >= 30 and np.median(startups) < 5
    print("all targets met" if ok else "TARGET MISSED")
    return 0 if ok or quick else 1


if __name__ == "__main__":
    sys.exit(main(quick="--quick" in sys.argv))
