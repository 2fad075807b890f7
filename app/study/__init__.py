"""``knotfield study NAME``: reproduce the paper's experiments (noise, stopping, alphabeta).

Each study writes into ``--out DIR`` (default ``./study-NAME``): a CSV, a JSON
with the same rows plus the exact settings and seed, a Markdown summary and PNG
figures. The noise study is split into independent chunks that run in this
process (default), on a local process pool (``--scheduler processes``) or on a
Dask cluster (``--scheduler tcp://HOST:PORT``), with identical numbers.

Module level imports only the standard library and :mod:`app.options` (see :mod:`app.cli`).
"""

from __future__ import annotations

import argparse
import math
import sys

from app.options import bounded_float, bounded_int

STUDIES = {
    "noise": "the 42,000-attempt deformation study: quality, delay, failures and a claim-by-claim verdict",
    "stopping": "static planar, folded and double loops with the paper's stopping rule (Fig. 2)",
    "alphabeta": "path families for alpha/beta ratios on the planar loop (Fig. 3)",
}


# ---------------------------------------------------------------- arg types
def _number(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what} must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{what} must be finite, got {text!r}")
    return value


# Upper limits of what a study may be asked for (the paper's study is 1 m, 1000 x 42 attempts, 200 moves).
MAX_LENGTH = 1000.0  # [m] lengths and coordinates
MAX_TRAJECTORIES = 100_000  # per setting
MAX_MOVES = 10_000  # per path
MAX_STARTS = 1000
MAX_WORKERS = 256
MAX_LEVELS = 100  # noise levels, pairs, ratios


POSITIVE_LENGTH = bounded_float(0.0, MAX_LENGTH)  # [m]
COUNT = bounded_int(1, MAX_TRAJECTORIES)
SEED = bounded_int(0, 2**64 - 1)


def _point(text: str) -> tuple[float, float, float]:
    parts = [p for p in text.replace(",", " ").split() if p]
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"start must be three numbers X,Y,Z [m], got {text!r}")
    values = tuple(_number(p, "start coordinate") for p in parts)
    if max(abs(v) for v in values) > MAX_LENGTH:
        raise argparse.ArgumentTypeError(f"start coordinates must lie within {MAX_LENGTH:g} m, got {text!r}")
    return values  # type: ignore[return-value]


def _sigmas(text: str) -> tuple[float, ...]:
    values = tuple(_number(p, "noise std") for p in text.split(",") if p.strip())
    if not 1 <= len(values) <= MAX_LEVELS:
        raise argparse.ArgumentTypeError(f"give 1 to {MAX_LEVELS} noise stds, e.g. 0,0.1,0.2")
    for v in values:
        if not 0 <= v <= MAX_LENGTH:
            raise argparse.ArgumentTypeError(f"noise std (sigma) must be in [0, {MAX_LENGTH:g}] m, got {v:g}")
    return values


def _pair(text: str) -> tuple[float, float]:
    parts = text.split(",")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"an alpha,beta pair must be two numbers like 2,1, got {text!r}")
    a, b = (_number(p, "alpha/beta") for p in parts)
    if not (0 <= a <= 1e6 and 0 <= b <= 1e6) or (a == 0 and b == 0):
        raise argparse.ArgumentTypeError(f"alpha and beta must be in [0, 1e6] and not both 0, got {text!r}")
    return a, b


def _common(sub: argparse.ArgumentParser, name: str) -> None:
    sub.add_argument("--out", default=f"./study-{name}", metavar="DIR", help=f"output folder (default ./study-{name})")
    sub.add_argument("--seed", type=SEED, default=0, help="seed of the counter-based noise (default 0)")
    sub.add_argument("--no-progress", action="store_true", help="no progress bar")


def _loop_options(sub: argparse.ArgumentParser, max_steps: int) -> None:
    sub.add_argument("--start", type=_point, default=(2.0, 0.0, 2.0), metavar="X,Y,Z",
                     help="start point [m] (default 2,0,2, the authors' scripts)")
    sub.add_argument("--gamma", type=POSITIVE_LENGTH, default=0.05, help="step length, at most 1000 m (default 0.05)")
    sub.add_argument("--max-steps", type=bounded_int(1, MAX_MOVES), default=max_steps,
                     help=f"most moves per path, 1..{MAX_MOVES} (default {max_steps})")
    sub.add_argument("--radius", type=POSITIVE_LENGTH, default=1.0, help="loop radius, at most 1000 m (default 1)")
    sub.add_argument("--vertex-spacing", type=bounded_float(0.0, 2.0944), default=0.1, metavar="RAD",
                     help="angle between loop vertices, in [6.3e-5, 2 pi/3] rad (at most 100000 vertices; "
                     "default 0.1: 63 vertices)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    studies = parser.add_subparsers(dest="study", metavar="STUDY")
    noise = studies.add_parser("noise", help=STUDIES["noise"], description=STUDIES["noise"])
    _common(noise, "noise")
    _loop_options(noise, 200)
    noise.add_argument("--trajectories", type=COUNT, default=1000,
                       help=f"attempts per setting, 1..{MAX_TRAJECTORIES} (default 1000)")
    noise.add_argument("--sigmas", type=_sigmas, default=(0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3), metavar="S,S,...",
                       help="noise std levels [m] (default 0,0.05,...,0.3)")
    noise.add_argument("--pairs", type=_pair, nargs="+", default=[(1.0, 1.0), (2.0, 1.0), (1.0, 2.0)],
                       metavar="A,B", help="alpha,beta pairs (default 1,1 2,1 1,2)")
    noise.add_argument("--noise", nargs="+", choices=("isotropic", "cylindrical"),
                       default=["isotropic", "cylindrical"], help="noise kinds (default both)")
    noise.add_argument("--plane", choices=("nominal", "fitted"), default="nominal",
                       help="plane of the alpha/beta split: the nominal XY plane (default, the authors' scripts) "
                            "or the noisy loop's best-fit plane at each step")
    noise.add_argument("--chunk-size", type=COUNT, default=250,
                       help="trajectories per independent chunk (default 250; no effect on the numbers)")
    noise.add_argument("--scheduler", default="processes", metavar="WHERE",
                       help="'processes' (default: a spawned local process pool, one worker per core), "
                            "'local' (this process, numba threads on all cores) or a Dask address tcp://HOST:PORT")
    noise.add_argument("--workers", type=bounded_int(1, MAX_WORKERS), default=None,
                       help=f"processes for --scheduler processes, 1..{MAX_WORKERS}")

    stopping = studies.add_parser("stopping", help=STUDIES["stopping"], description=STUDIES["stopping"])
    _common(stopping, "stopping")
    stopping.add_argument("--shapes", nargs="+", choices=("planar", "folded", "double"),
                          default=["planar", "folded", "double"], help="loops (default all three)")
    stopping.add_argument("--starts", type=bounded_int(1, MAX_STARTS), default=8,
                          help=f"start points per loop, 1..{MAX_STARTS} (default 8)")
    stopping.add_argument("--height", type=POSITIVE_LENGTH, default=1.0,
                          help="distance of the start ring from the loop, in mean radii (default 1)")
    stopping.add_argument("--ring-radius", type=POSITIVE_LENGTH, default=0.6,
                          help="radius of the start ring, in mean radii (default 0.6)")
    stopping.add_argument("--gamma", type=POSITIVE_LENGTH, default=0.02, help="step length [m] (default 0.02)")
    stopping.add_argument("--max-steps", type=bounded_int(1, MAX_MOVES), default=1000,
                          help=f"most moves per path, 1..{MAX_MOVES} (default 1000)")

    alphabeta = studies.add_parser("alphabeta", help=STUDIES["alphabeta"], description=STUDIES["alphabeta"])
    _common(alphabeta, "alphabeta")
    _loop_options(alphabeta, 400)
    alphabeta.add_argument("--ratios", type=bounded_float(0.0, 1e6), nargs="+", default=None, metavar="R",
                           help="alpha/beta ratios (default 1, sqrt2, 2, 10, 100 and their inverses)")
    parser.set_defaults(_study_parser=parser)


def _error(message: str) -> int:
    print(f"knotfield study: error: {message}", file=sys.stderr)
    return 2


def run(args: argparse.Namespace) -> int:
    if getattr(args, "study", None) is None:
        args._study_parser.print_help()
        return 2
    try:
        return _run(args)
    except ValueError as error:
        return _error(str(error))
    except OSError as error:
        return _error(f"cannot write the output: {error}")


def _run(args: argparse.Namespace) -> int:
    from field.study.deformation import DeformationSetup

    from .runner import SchedulerError, check_scheduler

    if args.study == "stopping":
        from . import stopping

        files = stopping.run(args)
    else:
        setup = DeformationSetup(radius=args.radius, spacing=args.vertex_spacing, start=args.start,
                                 gamma=args.gamma, max_steps=args.max_steps,
                                 plane=getattr(args, "plane", "nominal"))
        if args.study == "alphabeta":
            from field.study.alphabeta import RATIOS

            from . import alphabeta

            args.ratios = tuple(args.ratios) if args.ratios else RATIOS
            files = alphabeta.run(args, setup)
        else:
            from . import noise

            if len(args.pairs) > MAX_LEVELS:
                return _error(f"give at most {MAX_LEVELS} alpha,beta pairs, got {len(args.pairs)}")
            config = noise.NoiseConfig(sigmas=tuple(args.sigmas), pairs=tuple(args.pairs),
                                       kinds=tuple(dict.fromkeys(args.noise)), trajectories=args.trajectories,
                                       seed=args.seed, setup=setup, chunk_size=args.chunk_size)
            check_scheduler(args.scheduler)
            try:
                study = noise.run_study(config, args.scheduler, args.workers, progress=not args.no_progress)
            except SchedulerError as error:
                return _error(str(error))
            files = noise.write_outputs(study, args.out)
            claims = study.claims()
            attempts = sum(r["trajectories"] for r in study.rows)
            print(f"{attempts} attempts in {study.seconds:.2f} s ({args.scheduler})")
            width = max(len(c.claim) for c in claims)
            for c in claims:
                print(f"  {c.claim:<{width}}  {c.verdict:<12}  {c.evidence}")
    for path in files:
        print(path)
    return 0
