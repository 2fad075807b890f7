"""``knotfield study``: files, their agreement, and clear errors on bad input."""

from __future__ import annotations

import csv
import json

import pytest

from app.cli import main
from app.study.noise import ROW_KEYS


def _csv_rows(path):
    with path.open() as handle:
        return list(csv.DictReader(handle))


def _same(csv_row, json_row):
    for key, value in json_row.items():
        text = csv_row[key]
        if value is None:
            assert text == ""
        elif isinstance(value, bool):
            assert text == str(value)
        elif isinstance(value, (int, float)):
            assert float(text) == value
        else:
            assert text == value


def test_noise_cli_writes_consistent_files(tmp_path, capsys):
    out = tmp_path / "noise"
    code = main(["study", "noise", "--out", str(out), "--trajectories", "12", "--sigmas", "0,0.3",
                 "--seed", "5", "--no-progress"])
    assert code == 0
    data = json.loads((out / "noise.json").read_text())
    assert set(data) == {"settings", "rows"}
    assert data["settings"]["seed"] == 5 and data["settings"]["trajectories"] == 12
    assert data["settings"]["start"] == [2.0, 0.0, 2.0] and data["settings"]["gamma"] == 0.05
    assert len(data["rows"]) == 2 * 3 * 2
    assert all(list(r) == list(ROW_KEYS) for r in data["rows"])
    rows = _csv_rows(out / "noise.csv")
    assert len(rows) == len(data["rows"])
    for c, j in zip(rows, data["rows"]):
        _same(c, j)
    for name in ("noise.md", "noise_quality.png", "noise_delay.png", "verdict.json"):
        assert (out / name).stat().st_size > 0
    text = (out / "noise.md").read_text()
    assert "held" in text and "| isotropic | 0.30 |" in text
    claims = json.loads((out / "verdict.json").read_text())["claims"]
    assert {c["verdict"] for c in claims} <= {"held", "did not hold", "no failures to locate"} and len(claims) == 9
    assert "attempts in" in capsys.readouterr().out


def test_stopping_and_alphabeta_cli(tmp_path):
    out = tmp_path / "stop"
    assert main(["study", "stopping", "--out", str(out), "--shapes", "planar", "--starts", "4"]) == 0
    data = json.loads((out / "stopping.json").read_text())
    assert [r["passed_through"] for r in data["rows"]] == [True] * 4
    assert all(r["stop_ratio"] < 1 for r in data["rows"])
    for c, j in zip(_csv_rows(out / "stopping.csv"), data["rows"]):
        _same(c, j)
    assert (out / "stopping.png").stat().st_size > 0

    out = tmp_path / "ab"
    assert main(["study", "alphabeta", "--out", str(out), "--ratios", "0.5", "1", "2"]) == 0
    data = json.loads((out / "alphabeta.json").read_text())
    distance = [r["crossing_distance"] for r in data["rows"]]
    assert distance == sorted(distance, reverse=True)
    for c, j in zip(_csv_rows(out / "alphabeta.csv"), data["rows"]):
        _same(c, j)


@pytest.mark.parametrize("argv, words", [
    (["--sigmas", "0,-0.1"], "sigma"),
    (["--trajectories", "0"], "1..100000"),
    (["--trajectories", "1e9"], "whole number"),
    (["--radius", "1e308"], "(0, 1000]"),
    (["--vertex-spacing", "nan"], "(0, 2.0944]"),
    (["--max-steps", "10000000"], "1..10000"),
    (["--start", "1,2"], "start"),
    (["--start", "1,a,2"], "start"),
    (["--pairs", "0,0"], "alpha"),
    (["--seed", "-3"], "seed"),
    (["--gamma", "0"], "(0, 1000]"),
])
def test_bad_arguments_exit_with_a_clear_message(argv, words, capsys, tmp_path):
    with pytest.raises(SystemExit) as error:
        main(["study", "noise", "--out", str(tmp_path), "--no-progress", *argv])
    assert error.value.code == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("argv, words", [
    (["--start", "1,0,0"], "plane"),
    (["--scheduler", "ftp"], "scheduler"),
    (["--vertex-spacing", "1e-7"], "vertex spacing"),
])
def test_bad_settings_return_nonzero_without_traceback(argv, words, capsys, tmp_path):
    code = main(["study", "noise", "--out", str(tmp_path / "x"), "--no-progress", "--trajectories", "2", *argv])
    assert code != 0
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err


def test_out_must_be_a_directory(tmp_path, capsys):
    target = tmp_path / "file"
    target.write_text("")
    assert main(["study", "alphabeta", "--out", str(target), "--ratios", "1"]) != 0
    assert "not a directory" in capsys.readouterr().err
