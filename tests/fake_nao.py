"""A stand-in NAO for the backend tests: a real libqi service directory in its own process.

``python -m tests.fake_nao PORT`` listens standalone on ``tcp://127.0.0.1:PORT``
and registers an ``ALMotion`` service (:class:`FakeMotion`) that records every
call with its arrival time (``time.monotonic()``, the same clock in every
process on Linux). It prints ``ready`` and then obeys one JSON command per
line on stdin, answering one JSON line on stdout (lines for the test start with :data:`MARK`):

- ``{"do": "calls"}``: every recorded call (not ``getAngles``); ``{"do": "polls"}``: how many
  ``getAngles`` were answered; ``{"do": "angles"}``: the angles now;
- ``{"do": "set", "angles": {...}}``: the robot moved by itself;
- ``{"do": "hang_get", "on": true}``: ``getAngles`` stops answering (a hung robot);
- ``{"do": "stall_set", "seconds": 2.0}``: every ``setAngles`` takes that long (a stalled call);
- ``{"do": "unregister"}`` / ``{"do": "register"}``: ALMotion leaves / comes back.

Its own process because libqi may abort when a session closes under load: a
robot that dies must not take the test run with it. Killing the process is
how a test kills the robot.
"""

from __future__ import annotations

import json
import sys
import threading
import time

import qi

MARK = "@fake-nao@ "  # starts every line meant for the test (libqi logs to stdout too)

ANGLES = {
    "LShoulderPitch": 1.4, "LShoulderRoll": 0.25, "LElbowYaw": -1.2, "LElbowRoll": -0.8, "LWristYaw": 0.0,
    "LHand": 0.3, "RShoulderPitch": 1.4, "RShoulderRoll": -0.25, "RElbowYaw": 1.2, "RElbowRoll": 0.8,
    "RWristYaw": 0.0, "RHand": 0.3,
}


class FakeMotion:
    """ALMotion as far as the backend uses it; a perfect robot (measured = last commanded)."""

    def __init__(self) -> None:
        self.angles = dict(ANGLES)
        self.calls: list[list] = []
        self.hang = threading.Event()
        self.stall = 0.0  # [s] each setAngles takes this long
        self.polls = 0  # getAngles calls answered
        self.lock = threading.Lock()

    def setAngles(self, names, angles, fraction):  # noqa: N802 - NAOqi's names
        with self.lock:
            self.calls.append(["setAngles", time.monotonic(), list(names), [float(a) for a in angles],
                               float(fraction)])
        if self.stall:
            time.sleep(self.stall)
        with self.lock:
            self.angles.update(zip(names, (float(a) for a in angles)))

    def getAngles(self, names, use_sensors):  # noqa: N802
        while self.hang.is_set():
            time.sleep(0.01)
        with self.lock:
            self.polls += 1
            return [float(self.angles[n]) for n in names]

    def openHand(self, name):  # noqa: N802
        with self.lock:
            self.calls.append(["openHand", time.monotonic(), name])

    def closeHand(self, name):  # noqa: N802
        with self.lock:
            self.calls.append(["closeHand", time.monotonic(), name])

    def setStiffnesses(self, names, stiffnesses):  # noqa: N802
        with self.lock:
            self.calls.append(["setStiffnesses", time.monotonic(), list(names), stiffnesses])


def main(port: int) -> None:
    session = qi.Session()
    session.listenStandalone(f"tcp://127.0.0.1:{port}")
    motion = FakeMotion()
    service = session.registerService("ALMotion", motion)
    print(f"{MARK}ready", flush=True)
    for line in sys.stdin:
        command = json.loads(line)
        answer = None
        if command["do"] == "calls":
            with motion.lock:
                answer = list(motion.calls)
        elif command["do"] == "polls":
            answer = motion.polls
        elif command["do"] == "angles":
            with motion.lock:
                answer = dict(motion.angles)
        elif command["do"] == "set":
            with motion.lock:
                motion.angles.update(command["angles"])
        elif command["do"] == "hang_get":
            (motion.hang.set if command["on"] else motion.hang.clear)()
        elif command["do"] == "stall_set":
            motion.stall = float(command["seconds"])
        elif command["do"] == "unregister":
            session.unregisterService(service)
        elif command["do"] == "register":
            service = session.registerService("ALMotion", motion)
        print(MARK + json.dumps(answer), flush=True)


if __name__ == "__main__":
    main(int(sys.argv[1]))
