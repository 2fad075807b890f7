"""``knotfield robot`` and the ``--robot`` option helpers (app/robot_cli.py)."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np
import pytest

import robots
from app.cli import build_parser, main
from app.robot_cli import add_robot_option, robot_option_error


@pytest.fixture(scope="module")
def trajectory_file(tmp_path_factory):
    robot = robots.load_nao()
    path = robot.hand_position("left", robot.neutral()) + np.linspace(0, 1, 10)[:, None] * [0.02, 0.0, 0.03]
    file = tmp_path_factory.mktemp("traj") / "t.json"
    file.write_text(json.dumps(robot.track("left", path).to_dict()))
    return file


def test_robot_is_a_subcommand():
    assert "robot" in build_parser().format_help()


def test_dry_run_prints_what_would_be_sent(trajectory_file, capsys):
    assert main(["robot", str(trajectory_file), "--dry-run", "--show", "1"]) == 0
    out = capsys.readouterr().out
    assert "dry run: would send" in out and "LShoulderPitch" in out and "completed" in out


def test_simulated_playback(trajectory_file, capsys):
    assert main(["robot", str(trajectory_file), "--speed", "2"]) == 0
    assert "sent" in capsys.readouterr().out


def test_a_real_robot_is_not_moved_without_arm(trajectory_file, capsys):
    pytest.importorskip("qi")
    from tests.loopback_nao import LoopbackNao

    nao = LoopbackNao()
    try:
        assert main(["robot", str(trajectory_file), "--robot", nao.url]) == 2
        assert "--arm" in capsys.readouterr().err and nao.moves() == []
        assert main(["robot", str(trajectory_file), "--robot", nao.url, "--dry-run"]) == 0
        assert nao.moves() == []
        assert main(["robot", str(trajectory_file), "--robot", nao.url, "--arm", "--speed-fraction", "0.5"]) == 0
        assert nao.commands()
    finally:
        nao.stop()


def test_bad_options_are_explained(trajectory_file, capsys, monkeypatch):
    assert main(["robot", str(trajectory_file), "--robot", "http://nao"]) == 2
    assert "tcp://HOST:9559" in capsys.readouterr().err
    assert main(["robot", str(trajectory_file) + ".missing"]) == 2
    parser = argparse.ArgumentParser()
    add_robot_option(parser)
    assert robot_option_error(parser.parse_args([])) is None
    assert "tcp://HOST:9559" in robot_option_error(parser.parse_args(["--robot", "ftp://x"]))
    with pytest.raises(SystemExit):  # out of range: refused by the option's own type
        parser.parse_args(["--robot", "sim", "--speed-fraction", "2"])
    assert "speed-fraction: must be in (0, 1], got 2" in capsys.readouterr().err
    monkeypatch.setitem(sys.modules, "qi", None)
    assert "pip install 'knotfield[nao]'" in robot_option_error(parser.parse_args(["--robot", "nao.local"]))
