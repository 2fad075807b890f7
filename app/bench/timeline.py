"""``knotfield bench timeline``: the knot timeline panel's replay speed, server side.

- scrub -> scene updated: from a time change (``panel.seek``) until the frame is
  drawn: recording state at that time, rope/ring/target/field lines/path/grasp
  nodes computed and assigned inside ``server.atomic()``, robot posed, step
  table and behaviour tree texts, ``server.flush()``. One browser-like websocket
  client is connected and reads everything. Target: p95 < 50 ms.
- replay at 1x: how far behind the wall clock each frame is when it has been
  drawn (lag), frames per second, and where the replay is (the last frame's time)
  compared with the wall clock shortly before the end (drift). Target: median lag < one
  frame (33 ms), |drift| < 50 ms.

The recording comes from one real run (3_1; 0_1 with --quick); nothing in the
timings reruns the physics.
"""

from __future__ import annotations

import sys
import threading
import time

import numpy as np


def _reader(port: int, stop: threading.Event, received: list[int]) -> threading.Thread:
    """A websocket client that reads (and drops) every message, as a browser would."""
    import viser
    from websockets.sync.client import connect

    def run() -> None:
        with connect(f"ws://127.0.0.1:{port}", subprotocols=[f"viser-v{viser.__version__}"], max_size=None,
                     compression=None) as ws:
            while not stop.is_set():
                try:
                    message = ws.recv(timeout=0.2)
                except TimeoutError:
                    continue
                received[0] += len(message)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


def start_bare(port: int = 0):
    """A loopback server with only the robot (ViserUrdf under ``/robot``) and the timeline panel."""
    import viser
    from viser.extras import ViserUrdf

    import robots
    from app.timeline import add_timeline_panel

    robot = robots.load_nao()
    server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    server.scene.set_up_direction("+z")
    position, wxyz = robot.root_placement()
    server.scene.add_frame("/robot", show_axes=False, position=position, wxyz=wxyz)
    urdf = ViserUrdf(server, urdf_or_path=robot.urdf_path, root_node_name="/robot")

    def set_q(q) -> None:
        with server.atomic():
            urdf.update_cfg(q)

    set_q(robot.neutral())
    return server, add_timeline_panel(server, robot, set_q)


def main(quick: bool = False) -> int:
    from app.timeline.recording import knot_label

    server, panel = start_bare(port=0)
    stop, received = threading.Event(), [0]
    reader = _reader(server.get_port(), stop, received)
    try:
        knot = "0_1" if quick else "3_1"
        panel.autoplay.value = False
        panel.knot.value = knot_label(knot)
        began = time.perf_counter()
        assert panel.request_run(None)
        panel.runner.wait(timeout=300)
        while panel.recording is None and time.perf_counter() - began < 30:
            time.sleep(0.05)
        rec = panel.recording
        if rec is None:
            raise RuntimeError(f"the run did not finish: {panel.run_status.content}")
        print(f"recording: {knot}, {len(rec)} ticks, {rec.duration:.2f} s simulated, run + capture "
              f"{time.perf_counter() - began:.1f} s wall")

        rng = np.random.default_rng(0)
        scrubs = 60 if quick else 300
        times = rng.uniform(0.0, rec.duration, scrubs + 5)
        ms = []
        for i, t in enumerate(times):
            t0 = time.perf_counter()
            generation = panel.seek(float(t))
            panel.player.wait(generation)
            if i >= 5:
                ms.append(1e3 * (time.perf_counter() - t0))
        ms = np.array(ms)

        seconds = min(rec.duration - 0.3, 3.0 if quick else rec.duration)  # read before the end
        panel.player.lag.clear()
        frames0 = panel.player.frames
        panel.player.speed = 1.0
        panel.seek(0.0)
        start_wall = time.perf_counter()
        panel.player.play()
        time.sleep(seconds)
        shown = panel.player.time
        wall = time.perf_counter() - start_wall
        panel.player.pause()
        lag = 1e3 * np.array(panel.player.lag)
        fps = (panel.player.frames - frames0) / wall
        drift = 1e3 * (shown - wall)  # replay time minus wall clock (speed 1)
    finally:
        stop.set()
        reader.join(timeout=2)
        panel.close()
        server.stop()

    med, p95 = np.median(ms), np.percentile(ms, 95)
    print(f"scrub -> scene updated + flushed ({len(ms)} random times, 1 client): median {med:.1f} ms, "
          f"p95 {p95:.1f} ms, max {ms.max():.1f} ms  [target p95 < 50 ms]")
    print(f"replay at 1x for {seconds:.1f} s: {fps:.1f} frames/s, lag behind the wall clock median "
          f"{np.median(lag):.1f} ms, p95 {np.percentile(lag, 95):.1f} ms, drift at the end {drift:+.1f} ms  "
          f"[target median lag < 33 ms, |drift| < 50 ms]")
    print(f"client received {received[0] / 1e6:.1f} MB")
    ok = p95 < 50 and np.median(lag) < 33 and abs(drift) < 50
    print("all targets met" if ok else "TARGET MISSED")
    return 0 if ok or quick else 1


if __name__ == "__main__":
    sys.exit(main(quick="--quick" in sys.argv))
