"""The CLI's contract for bad input: exit status 2 and exactly one line on stderr, no traceback."""

from __future__ import annotations

from app.cli import main


def one_line_error(argv, capsys) -> str:
    """Run ``knotfield ARGV`` in-process; it must exit 2 with exactly one line on stderr (returned)."""
    try:
        code = main(argv)
    except SystemExit as exit_:
        code = exit_.code
    err = capsys.readouterr().err.strip()
    assert code == 2, (code, err)
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err
