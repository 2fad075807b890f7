"""The ``knotfield`` command: one entry point, one subcommand per job.

Each subcommand lives in its own module exposing ``add_arguments(parser)`` and
``run(args) -> int``. Those modules import only the standard library at module
level and do their heavy imports inside ``run``, so ``knotfield --help`` stays
fast and a missing optional extra only affects the subcommand that needs it.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# name -> (module, one-line help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "bench": ("app.bench.cli", "run a benchmark and print its figures (medians)"),
    "robot": ("app.robot_cli", "play an exported trajectory on a (real or simulated) NAO, or dry-run it"),
    "tie": ("app.tie", "tie a knot in simulation and verify its type"),
    "serve": ("app.serve", "start the browser app (viser) on 127.0.0.1"),
    "share": ("app.share.cli", "a static replay folder (and MP4/GIF) of a knotting run, viewable without knotfield"),
    "study": ("app.study", "reproduce the paper's experiments: noise, stopping, alphabeta"),
}


class OneLineErrors(argparse.ArgumentParser):
    """An argument parser whose errors are one line (``knotfield serve: error: ...``) and exit 2.

    ``--help`` still shows the full usage.
    """

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineErrors(
        prog="knotfield",
        description="Rope-through-loop insertion by a virtual magnetic field, "
        "NAO teleoperation and knot tying.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineErrors)
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        sub = subparsers.add_parser(name, help=help_text, description=help_text)
        sub.set_defaults(_module=module_name)
        module = importlib.import_module(module_name)
        module.add_arguments(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    module = importlib.import_module(args._module)
    return int(module.run(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
