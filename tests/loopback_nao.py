"""Test robots on loopback: :class:`LoopbackNao` (a fake NAO in its own process) and :class:`SlowLink`.

Both speak the real protocol: the backend under test connects with libqi over
TCP exactly as it would to a NAO on the lab network.
"""

from __future__ import annotations

import asyncio
import json
import socket
import subprocess
import sys
import threading
from pathlib import Path

from tests.fake_nao import MARK

ROOT = Path(__file__).resolve().parents[1]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class LoopbackNao:
    """``tests.fake_nao`` in a subprocess on a free loopback port (see that module for what it records)."""

    def __init__(self, port: int | None = None) -> None:
        self.port = port or free_port()
        self.url = f"tcp://127.0.0.1:{self.port}"
        self.process: subprocess.Popen | None = None
        self._lock = threading.Lock()
        self.start()

    def start(self) -> None:
        """Start (or restart after :meth:`kill`) the robot; returns once it listens."""
        if self.process is not None and self.process.poll() is None:
            return
        self.process = subprocess.Popen([sys.executable, "-m", "tests.fake_nao", str(self.port)], cwd=ROOT,
                                        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        if self._answer() != "ready":
            raise RuntimeError("the fake NAO did not start")

    def _answer(self) -> str:
        """The next line the robot process meant for us (libqi's own log lines skipped)."""
        for line in self.process.stdout:
            if line.startswith(MARK):
                return line[len(MARK):].strip()
        raise RuntimeError(f"the fake NAO exited ({self.process.poll()})")

    def ask(self, do: str, **arguments):
        """Send one command to the robot process and return its answer."""
        with self._lock:
            assert self.process is not None and self.process.poll() is None, "the fake NAO is not running"
            self.process.stdin.write(json.dumps({"do": do, **arguments}) + "\n")
            self.process.stdin.flush()
            return json.loads(self._answer())

    def calls(self) -> list[list]:
        return self.ask("calls")

    def commands(self) -> list[list]:
        """Every ``setAngles`` call: ``[name, arrival time, names, angles, fraction]``."""
        return [c for c in self.calls() if c[0] == "setAngles"]

    def moves(self) -> list[list]:
        return [c for c in self.calls() if c[0] != "getAngles"]

    def angles(self) -> dict[str, float]:
        return self.ask("angles")

    def kill(self, how: str = "close") -> None:
        """The robot dies ("close": its process is killed) or only ALMotion goes ("unregister")."""
        if how == "unregister":
            self.ask("unregister")
            return
        self.process.kill()
        self.process.wait(timeout=10)

    def restore(self, how: str = "close") -> None:
        """Undo :meth:`kill`."""
        if how == "unregister":
            self.ask("register")
        else:
            self.start()

    def stop(self) -> None:
        if self.process is not None and self.process.poll() is None:
            self.process.kill()
            self.process.wait(timeout=10)


class SlowLink:
    """A TCP relay on loopback that delays every chunk by ``delay`` seconds each way (a slow network).

    Connect to :attr:`url` instead of the robot's; bytes keep their order.
    """

    def __init__(self, target_port: int, delay: float) -> None:
        self.delay = delay
        self.target_port = target_port
        self.port = free_port()
        self.url = f"tcp://127.0.0.1:{self.port}"
        self._loop = asyncio.new_event_loop()
        self._ready = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()
        self._ready.wait(5.0)

    def _run(self) -> None:
        asyncio.set_event_loop(self._loop)
        self._server = self._loop.run_until_complete(asyncio.start_server(self._relay, "127.0.0.1", self.port))
        self._ready.set()
        self._loop.run_forever()

    async def _relay(self, client_reader, client_writer) -> None:
        try:
            robot_reader, robot_writer = await asyncio.open_connection("127.0.0.1", self.target_port)
        except OSError:
            client_writer.close()
            return
        await asyncio.gather(self._pipe(client_reader, robot_writer), self._pipe(robot_reader, client_writer),
                             return_exceptions=True)

    async def _pipe(self, reader, writer) -> None:
        queue: asyncio.Queue = asyncio.Queue()

        async def deliver() -> None:
            while True:
                due, data = await queue.get()
                await asyncio.sleep(max(0.0, due - self._loop.time()))
                if data is None:
                    writer.close()
                    return
                writer.write(data)
                await writer.drain()

        sender = asyncio.ensure_future(deliver())
        try:
            while data := await reader.read(65536):
                queue.put_nowait((self._loop.time() + self.delay, data))
            queue.put_nowait((self._loop.time() + self.delay, None))
            await sender
        finally:
            sender.cancel()

    def close(self) -> None:
        """Drop every relayed connection and stop relaying."""
        asyncio.run_coroutine_threadsafe(self._shutdown(), self._loop).result(timeout=10.0)
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(timeout=5.0)
        self._loop.close()

    async def _shutdown(self) -> None:
        self._server.close()
        tasks = [t for t in asyncio.all_tasks() if t is not asyncio.current_task()]
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
