"""``knotfield bench app``: the browser app's speed and memory, server side and with many clients.

- change -> flush: a control point moves, the worker recomputes field lines
  (32 x 400 steps), the insertion and IK along it for the default scene
  (64-segment loop), assigns the nodes and flushes. Target: median < 15 ms,
  p95 < 30 ms.
- robot pose: ``InsertionScene.set_robot`` (``ViserUrdf.update_cfg`` inside
  ``server.atomic()``) with one arm moving, as in every play/live/teleop tick.
- live mode: ticks per second with every disturbance on (target >= 30), and
  the compute time of one tick.
- N clients (N = 1, 4, 8 raw websocket clients of a ``knotfield serve``
  process, :mod:`app.bench.clients`): from one client's input until every
  client shows the server's new state (the control's value and the insertion
  readout). Two inputs: a dropdown (Current: applied at once) and a typed
  number (α: committed after the typing pause, ``app.controls.COMMIT_DELAY``).
  Target: every client within 1 s of the edit (p95).
- soak: 8 clients editing at once (typed α and γ, Current and Preset
  dropdowns) for 60 s: the server's resident memory over time (target: flat,
  growth < 50 MB) and whether every client shows the same state after it.
- startup: ``knotfield serve`` process start until the page answers with the
  GUI ready (target < 5 s, compile caches warm).
"""

from __future__ import annotations

import itertools
import random
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np

from .common import median_p95

ROOT = Path(__file__).resolve().parents[2]
READOUT = "| hand | through"  # the insertion readout's first characters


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


def set_robot_times(app, repeats: int) -> np.ndarray:
    """Seconds per ``set_robot`` with the right arm's joints moving a little each call."""
    robot = app.robot
    arm = robot.arm_joint_indices("right")
    q0 = app.state.snapshot().q
    times = []
    for i in range(repeats):
        q = q0.copy()
        q[arm] += 0.002 * (i % 40)
        began = time.perf_counter()
        app.scene.set_robot(q)
        times.append(time.perf_counter() - began)
    app.scene.set_robot(q0)
    return np.array(times)


def live_rate(app, seconds: float) -> tuple[float, np.ndarray]:
    app.set(noise=True, cylindrical=True, wave=True, motion=True, max_steps=1000)
    app.toggle_live()
    time.sleep(seconds)
    rate, tick_ms = app.motion.ticks_per_second(), np.array(app.motion.tick_ms)
    app.motion.stop()
    return rate, tick_ms


class Served:
    """``python -m app.cli serve --port 0`` with its output drained; ``port`` once ready."""

    def __init__(self) -> None:
        self.process = subprocess.Popen([sys.executable, "-m", "app.cli", "serve", "--port", "0"], cwd=ROOT,
                                        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self._ready = threading.Event()
        self.url = ""
        threading.Thread(target=self._drain, daemon=True).start()
        if not self._ready.wait(180):
            self.stop()
            raise RuntimeError("knotfield serve was not ready within 180 s")
        self.port = int(self.url.rsplit(":", 1)[1])

    def _drain(self) -> None:
        for line in self.process.stdout:
            if "ready" in line and not self._ready.is_set():
                self.url = line.split(" at ")[1].split()[0]
                self._ready.set()

    def rss_mb(self) -> float:
        """Resident memory of the server process [MB] (Linux /proc)."""
        for line in Path(f"/proc/{self.process.pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
        raise RuntimeError("no VmRSS")

    def stop(self) -> None:
        self.process.terminate()
        self.process.wait(timeout=10)


def connect(port: int, count: int):
    from .clients import RawClient

    clients = [RawClient(port) for _ in range(count)]
    for client in clients:
        if not client.replayed.wait(60):
            raise RuntimeError("a client did not get the scene within 60 s")
    return clients


def everyone_updated(clients, control: str, expected, began: float, readout_before: str,
                     timeout: float = 10.0) -> float | None:
    """Seconds from ``began`` until every client shows ``expected`` in ``control`` and the new insertion readout
    (changed from ``readout_before``, the same on every client); None if that did not happen within ``timeout``."""
    uuid, readout = clients[0].uuid(control), clients[0].markdown_uuid(READOUT)
    deadline = time.perf_counter() + timeout
    for client in clients:
        left = max(0.0, deadline - time.perf_counter())
        if not client.wait(lambda c: c.values[uuid] == expected and c.markdown[readout] != readout_before, left):
            return None
    if not quiet(clients, [uuid, readout], deadline):
        return None
    return max(max(c.arrived.get(uuid, began), c.arrived.get(readout, began)) for c in clients) - began


def quiet(clients, uuids, deadline: float, pause: float = 1.0) -> bool:
    """Until every client shows the same in each of ``uuids`` and nothing changed for ``pause`` [s]."""
    while time.perf_counter() < deadline:
        same = all(len({repr(c.values.get(u, c.markdown.get(u))) for c in clients}) == 1 for u in uuids)
        last = max(c.arrived.get(u, 0.0) for c in clients for u in uuids)
        if same and time.perf_counter() - last > pause:
            return True
        time.sleep(0.02)
    return False


def client_latencies(port: int, count: int, trials: int) -> dict[str, np.ndarray]:
    """Input -> every client updated [s] for ``count`` clients: a dropdown and a typed number."""
    clients = connect(port, count)
    out = {"dropdown (Current)": [], "typed number (α)": []}
    try:
        time.sleep(1.0)
        readout = clients[0].markdown_uuid(READOUT)
        for _ in range(trials):
            for name, control, values in (("dropdown (Current)", "Current (side)", ("reversed", "forward")),
                                          ("typed number (α)", "α (in-plane)", ("1.3", "1.0"))):
                uuid = clients[0].uuid(control)
                # the value the server does not hold now (the previous N's run may have ended on either)
                value = values[1] if clients[0].values[uuid] == values[0] else values[0]
                before = clients[0].markdown[readout]
                began = clients[0].edit(uuid, value)
                out[name].append(everyone_updated(clients, control, value, began, before))
    finally:
        for client in clients:
            client.close()
    return {name: np.array([np.nan if t is None else t for t in values]) for name, values in out.items()}


def soak(served: Served, count: int, seconds: float) -> tuple[list[tuple[float, float]], bool, float | None]:
    """``count`` clients edit at once for ``seconds``: (time [s], RSS [MB]) samples, whether every client shows
    the same state afterwards, and how long after the last edit they all did [s]."""
    clients = connect(served.port, count)
    rng = random.Random(0)
    labels = ("α (in-plane)", "γ step [m]", "Current (side)", "Preset")
    choices = {"α (in-plane)": [f"{a:.2f}" for a in np.linspace(0.5, 3.0, 11)],
               "γ step [m]": [f"{g:.4f}" for g in np.linspace(0.003, 0.008, 6)],
               "Current (side)": ["forward", "reversed"],
               "Preset": ["circle", "ellipse", "trefoil", "double", "saddle", "folded"]}
    samples = [(0.0, served.rss_mb())]
    began = time.perf_counter()
    try:
        for i in itertools.count():
            now = time.perf_counter() - began
            if now >= seconds:
                break
            client = clients[i % count]
            label = rng.choice(labels)
            client.edit(client.uuid(label), rng.choice(choices[label]))
            time.sleep(0.02)
            if now - samples[-1][0] >= 5.0:
                samples.append((now, served.rss_mb()))
        last_edit = time.perf_counter()
        uuids = [clients[0].uuid(label) for label in labels] + [clients[0].markdown_uuid(READOUT)]
        settled = quiet(clients, uuids, last_edit + 30.0, pause=2.0)
        took = max(c.arrived.get(u, last_edit) for c in clients for u in uuids) - last_edit
        truth = connect(served.port, 1)[0]  # a new client gets the server's state
        try:
            converged = settled and all(repr(c.values.get(u, c.markdown.get(u)))
                                        == repr(truth.values.get(u, truth.markdown.get(u)))
                                        for c in clients for u in uuids)
        finally:
            truth.close()
        time.sleep(3.0)
        samples.append((time.perf_counter() - began, served.rss_mb()))
        return samples, converged, took if converged else None
    finally:
        for client in clients:
            client.close()


def startup_seconds() -> float:
    """Process start of ``python -m app.cli serve --port 0`` until the page is served with the GUI ready."""
    began = time.perf_counter()
    served = Served()
    try:
        urllib.request.urlopen(served.url, timeout=10).read()
        return time.perf_counter() - began
    finally:
        served.stop()


def main(quick: bool = False) -> int:
    import viser

    import robots
    from app.viewer import App

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    app = App(server, robots.load_nao())
    app.worker.wait(timeout=120)
    try:
        flush_ms = 1e3 * change_to_flush(app, 40 if quick else 300)
        pose_ms = 1e3 * set_robot_times(app, 50 if quick else 400)
        rate, tick_ms = live_rate(app, 1.5 if quick else 4.0)
    finally:
        app.close()
        server.stop()

    served = Served()
    try:
        latencies = {n: client_latencies(served.port, n, 3 if quick else 15) for n in (1, 4, 8)}
        rss, converged, took = soak(served, 8, 10.0 if quick else 60.0)
    finally:
        served.stop()
    startups = [startup_seconds() for _ in range(1 if quick else 3)]

    median, p95 = median_p95(flush_ms)
    print(f"change -> flush (default scene, {len(flush_ms)} changes): median {median:.1f} ms, "
          f"p95 {p95:.1f} ms  [target < 15 / < 30 ms]")
    pose_median, pose_p95 = median_p95(pose_ms)
    print(f"robot pose (set_robot = update_cfg in atomic, one arm moving): median {pose_median:.2f} ms, "
          f"p95 {pose_p95:.2f} ms")
    print(f"live mode, all disturbances on: {rate:.1f} ticks/s, tick compute median {np.median(tick_ms):.1f} ms, "
          f"p95 {np.percentile(tick_ms, 95):.1f} ms  [target >= 30 ticks/s]")
    worst = 0.0
    print("input -> every client shows the new state (value and readout)  [target p95 < 1 s]")
    for n, by_input in latencies.items():
        for name, seconds in by_input.items():
            missed = int(np.isnan(seconds).sum())
            ok = seconds[~np.isnan(seconds)]
            m, p = median_p95(ok) if len(ok) else (float("nan"), float("nan"))
            worst = max(worst, p if not missed else float("inf"))
            print(f"  N = {n}: {name}: median {1e3 * m:.0f} ms, p95 {1e3 * p:.0f} ms over {len(seconds)}"
                  + (f", {missed} not updated within 10 s" if missed else ""))
    growth = rss[-1][1] - rss[0][1]
    print(f"soak, 8 clients editing at once for {rss[-1][0]:.0f} s: server RSS {rss[0][1]:.0f} MB -> peak "
          f"{max(r for _, r in rss):.0f} MB -> {rss[-1][1]:.0f} MB at the end (growth {growth:+.0f} MB)  "
          f"[target: flat, < 50 MB]; every client shows the same state afterwards: {'yes' if converged else 'NO'}"
          + (f", {took:.2f} s after the last edit" if took is not None else ""))
    print(f"startup (process start -> GUI served): median {np.median(startups):.2f} s of {len(startups)}  "
          f"[target < 5 s]")
    ok = (median < 15 and p95 < 30 and rate >= 30 and np.median(startups) < 5 and worst < 1.0 and growth < 50
          and converged)
    print("all targets met" if ok else "TARGET MISSED")
    return 0 if ok or quick else 1


if __name__ == "__main__":
    sys.exit(main(quick="--quick" in sys.argv))
