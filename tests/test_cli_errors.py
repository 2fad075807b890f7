"""Bad options and files on the command line: one line on stderr, exit status 2, no traceback.

Options are checked before any work starts (argparse types, then the
commands' own checks); each case here once printed a traceback or a wrong
message.
"""

from __future__ import annotations

import json
import os
import queue
import re
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

from .oneline import one_line_error

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("argv, words", [
    (["serve", "--port", "-1"], "port must be in 0..65535, got -1"),
    (["serve", "--port", "65536"], "port must be in 0..65535, got 65536"),
    (["serve", "--port", "eighty"], "not a port number"),
    (["serve", "--host", "999.1.1.1", "--port", "8093"], "cannot bind host '999.1.1.1'"),
    (["serve", "--allow-origin", "evil.example", "--port", "8093"], "not an origin"),
    (["serve", "--token", "short", "--port", "8093"], "a token must be 8 to 128 characters"),
    (["serve", "--speed-fraction", "0", "--port", "8093"], "--speed-fraction: must be in (0, 1]"),
    (["serve", "--heartbeat-timeout", "nan", "--port", "8093"], "--heartbeat-timeout: must be in (0, 60]"),
    (["robot", "x.json", "--speed", "0"], "--speed: must be in [0.1, 10], got 0"),
    (["robot", "x.json", "--speed", "nan"], "got nan"),
    (["robot", "x.json", "--speed", "-1"], "got -1"),
    (["robot", "x.json", "--connect-timeout", "1e9"], "--connect-timeout: must be in (0, 120]"),
])
def test_bad_options(argv, words, capsys):
    assert words in one_line_error(argv, capsys)


@pytest.mark.parametrize("argv, words", [
    (["tie", "3_1", "--seed", "-5"], "--seed: must be in 0..4294967295, got -5"),
    (["tie", "3_1", "--max-time", "nan"], "--max-time: must be in (0, 600], got nan"),
    (["tie", "3_1", "--max-time", "0"], "--max-time: must be in (0, 600], got 0"),
    (["tie", "3_1", "--max-time", "soon"], "--max-time: not a number: 'soon'"),
    (["tie", "3_1", "--workers", "100000"], "--workers: must be in 1..256, got 100000"),
    (["tie", "9_9"], "9_9"),
    (["tie", "3_1", "--trials", "0"], "--trials: must be in 1..10000, got 0"),
    (["tie", "3_1", "--disturb", "wave-parallel:7"], "wave-parallel"),
])
def test_bad_tie_options(argv, words, capsys):
    assert words in one_line_error(argv, capsys)


def test_tie_refuses_an_export_it_could_not_write_before_simulating(tmp_path, capsys, monkeypatch):
    import robots.knotting

    def no_simulation(*args, **kwargs):
        raise AssertionError("simulated although the export could not be written")

    monkeypatch.setattr(robots.knotting, "tie", no_simulation)
    missing = tmp_path / "no_such_folder" / "run.json"
    assert "the folder" in one_line_error(["tie", "3_1", "--export", str(missing)], capsys)
    assert "is a directory, not a file" in one_line_error(["tie", "3_1", "--export", str(tmp_path)], capsys)
    assert not missing.parent.exists()


def test_a_directory_is_not_a_urdf(tmp_path, capsys):
    assert "is a directory, not a URDF file" in one_line_error(["serve", "--urdf", str(tmp_path), "--port", "0"],
                                                               capsys)


def test_a_privileged_port_says_so(capsys):
    """Port 80 without the right to bind it (a user, or root without CAP_NET_BIND_SERVICE)."""
    command = [sys.executable, "-m", "app.cli", "serve", "--port", "80"]
    if os.geteuid() == 0:
        command = ["setpriv", "--bounding-set=-net_bind_service", "--inh-caps=-net_bind_service", *command]
    out = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and out.stderr.strip().splitlines() == [out.stderr.strip()]
    assert "no permission to bind port 80" in out.stderr and "already in use" not in out.stderr


@pytest.mark.parametrize("document, words", [
    ({"joint_names": ["LShoulderPitch"], "times": [0, 1e9], "positions": [[1.0], [1.2]]}, "must lie in [0, 1800] s"),
    ({"joint_names": ["LShoulderPitch"], "times": [0, 1e308], "positions": [[1.0], [1.2]]}, "must lie in [0, 1800] s"),
    ({"joint_names": ["LShoulderPitch"], "times": [-1, 1], "positions": [[1.0], [1.2]]}, "must lie in [0, 1800] s"),
    ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
    ('{"joint_names": ["LShoulderPitch"], "times": [0, 1', "not JSON"),
])
def test_bad_trajectory_files_are_refused_before_any_work(document, words, tmp_path, capsys):
    path = tmp_path / "trajectory.json"
    path.write_text(document if isinstance(document, str) else json.dumps(document))
    started = time.perf_counter()
    assert words in one_line_error(["robot", str(path), "--dry-run"], capsys)
    print(f"refused in {time.perf_counter() - started:.3f} s")


def test_serving_beyond_loopback_prints_the_token_url_and_requires_it():
    process = subprocess.Popen([sys.executable, "-m", "app.cli", "serve", "--host", "0.0.0.0", "--port", "0"],
                               cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: queue.Queue[str] = queue.Queue()
    threading.Thread(target=lambda: [lines.put(line) for line in process.stdout], daemon=True).start()  # drained
    try:
        url = None
        deadline = time.monotonic() + 120
        while url is None and time.monotonic() < deadline:
            try:
                line = lines.get(timeout=1.0)
            except queue.Empty:
                continue
            if match := re.search(r"ready in .* at (http://127\.0\.0\.1:\d+/\?token=[\w.~-]{32,})", line):
                url = match[1]
        assert url, "knotfield serve printed no URL with a token"
        with pytest.raises(urllib.error.HTTPError) as refused:
            urllib.request.urlopen(url.split("?")[0], timeout=10)
        assert refused.value.code == 403
        assert urllib.request.urlopen(url, timeout=10).status == 200
    finally:
        process.terminate()
        process.wait(timeout=20)
