"""``knotfield tie KNOT``: tie a knot in the MuJoCo simulation (gravity on) and type the rope.

One run (the default) prints the step log (step, action, arm, start and end
time [s], the switching condition that ended it), the fallbacks that fired,
where the fixture clamped, the clearances the rope kept, and the identified
knot with its certainty (the fraction of 200 random two-point closures giving
the dominant type). It exits 0 only when the dominant type is the requested
knot with certainty >= 0.8, else 1.

``--trials N`` runs N randomised trials instead (layouts drawn from ``--seed``;
see :mod:`robots.knotting.trials` for the distributions) on ``--scheduler``
(``processes``: a local process pool, the default; ``local``: this process;
``tcp://HOST:PORT``: a Dask cluster; the same rows on every one) and writes
``--out DIR`` (default ``./trials``): ``trials.json`` (settings and one row per
trial), ``trials.csv`` (the same rows) and ``trials.md`` (per knot and
disturbance: success rate with a Wilson 95 % interval, median simulated and
wall time, failures by step, fallbacks fired). KNOT may be a comma-separated
list or ``all``; ``--disturb`` a comma-separated list (``none`` for none).

``--disturb KIND:VALUE`` disturbs the anchoring ring (paper, in-context tests):
``wave-perpendicular:R`` / ``wave-parallel:R`` a cosine wave of amplitude/radius
ratio R (0..0.5) perpendicular to / in the ring's plane; ``motion:A`` a bounded
translation of amplitude A [m] (0..0.05) with a small rotation.

Export (``--export FILE``, format ``knotfield.knot`` version 2, units in its
``units`` block): the request and the identification (``identified``,
``certainty``, the closures' distribution), ``physics`` (gravity [m/s^2], the
cord's parameters with units, the table, tray, ring and stand geometry),
``layout``, the typed ``steps`` (condition code and text), ``fallbacks``,
``grasps`` (time, hand, vertex, grip-point distance [m]), ``releases``,
``fixture`` (when and where the fixture clamps and lets go), ``clearances``
(smallest rope self-distance [m] and in diameters, rope to ring, hands,
table and stand), joint, hand and base trajectories and rope states.
"""

from __future__ import annotations

import argparse
import os
import sys

from app.options import bounded_float, bounded_int

MAX_TRIALS = 10_000
MAX_WORKERS = 256
MAX_SEED = 2**32 - 1
MAX_SIM_SECONDS = 600.0  # a run's simulated time limit [s]


class _Parser(argparse.ArgumentParser):
    """Bad options: one line on stderr and exit 2 (argparse's usage block is left out)."""

    def error(self, message: str):  # noqa: D401 - argparse's hook
        self.exit(2, f"knotfield tie: error: {message}\n")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.error = _Parser.error.__get__(parser)  # one-line errors for this subcommand's options
    parser.add_argument("knot", help="knot to tie: 0_1 (unknot), 3_1, 4_1, 5_2, 7_3 (with --trials: a "
                                     "comma-separated list, or all)")
    parser.add_argument("--export", metavar="FILE", help="write the run as JSON (steps, physics, events, rope)")
    parser.add_argument("--seed", type=bounded_int(0, MAX_SEED), default=0,
                        help="seed of the identification's closures (one run) or of the trials' layouts (default 0)")
    parser.add_argument("--disturb", metavar="KIND:VALUE",
                        help="ring disturbance: wave-perpendicular:R, wave-parallel:R (R = amplitude/radius, "
                             "0..0.5) or motion:A (A translation amplitude [m], 0..0.05); with --trials a "
                             "comma-separated list, 'none' for undisturbed")
    step6 = parser.add_mutually_exclusive_group()
    step6.add_argument("--turn-base", dest="turn_base", action="store_true", default=True,
                       help="build the rope loop by turning the base (6.1; the default)")
    step6.add_argument("--twist", dest="turn_base", action="store_false",
                       help="build the rope loop by twisting the rope with the arms (6.2)")
    parser.add_argument("--max-time", type=bounded_float(0.0, MAX_SIM_SECONDS), default=150.0,
                        help=f"simulated time limit [s], in (0, {MAX_SIM_SECONDS:g}] (default 150)")
    parser.add_argument("--tree", action="store_true", help="print the behaviour tree at the end")
    parser.add_argument("--trials", type=bounded_int(1, MAX_TRIALS), default=None, metavar="N",
                        help=f"run N randomised trials (1..{MAX_TRIALS}) and write trials.json/csv/md")
    parser.add_argument("--scheduler", default="processes", metavar="WHERE",
                        help="for --trials: 'processes' (default, a local process pool), 'local' (this process) "
                             "or a Dask address tcp://HOST:PORT")
    parser.add_argument("--workers", type=bounded_int(1, MAX_WORKERS), default=None,
                        help=f"processes for --scheduler processes (1..{MAX_WORKERS})")
    parser.add_argument("--first-trial", type=bounded_int(0, MAX_SEED), default=0, metavar="K",
                        help="for --trials: index of the first trial (a batch split into chunks: K, K+1, ...)")
    parser.add_argument("--out", default="./trials", metavar="DIR", help="for --trials: output folder (./trials)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def check_export_path(path: str) -> None:
    """Refuse, before any simulation, an ``--export`` file that could not be written (ValueError says why)."""
    from pathlib import Path

    target = Path(path)
    if target.is_dir():
        raise ValueError(f"--export {path}: is a directory, not a file")
    folder = target.parent if str(target.parent) else Path(".")
    if not folder.is_dir():
        raise ValueError(f"--export {path}: the folder {folder} does not exist")
    if not os.access(folder, os.W_OK):
        raise ValueError(f"--export {path}: the folder {folder} is not writable")
    if target.exists() and not os.access(target, os.W_OK):
        raise ValueError(f"--export {path}: the file exists and is not writable")


def _error(message: str) -> int:
    print(f"knotfield tie: error: {message}", file=sys.stderr)
    return 2


def run(args: argparse.Namespace) -> int:
    from robots.knotting import RECIPES, Disturbance, recipe

    try:
        if args.trials is None:
            recipe(args.knot)
            disturb = Disturbance.parse(args.disturb) if args.disturb else None
            if args.export:
                check_export_path(args.export)
        else:
            names = sorted(RECIPES) if args.knot == "all" else [k.strip() for k in args.knot.split(",") if k.strip()]
            knots = list(dict.fromkeys(recipe(k).knot for k in names))
            if not knots:
                raise ValueError("no knot given")
            specs = [d.strip() for d in (args.disturb or "none").split(",") if d.strip()]
            disturbances = list(dict.fromkeys("none" if d == "none" else Disturbance.parse(d).text for d in specs))
            from app.study.runner import check_scheduler

            check_scheduler(args.scheduler)
            if args.export:
                raise ValueError("--export writes one run; with --trials use --out")
    except ValueError as error:
        return _error(str(error))
    if args.trials is not None:
        return _run_trials(args, knots, disturbances)
    return _run_one(args, disturb)


def _run_one(args: argparse.Namespace, disturb) -> int:
    from robots.knotting import CERTAIN, tie, write_export

    result = tie(args.knot, seed=args.seed, disturb=disturb, turn_base=args.turn_base, max_time=args.max_time)
    print(f"{'step':>6}  {'action':<16} {'arm':<8} {'start':>7} {'end':>7}  condition")
    for s in result.steps:
        mark = "" if s.status == "SUCCESS" else f" [{s.status}]"
        print(f"{s.step:>6}  {s.action:<16} {s.arm:<8} {s.start:7.2f} {s.end:7.2f}  {s.text}{mark}")
    for f in result.fallbacks:
        print(f"fallback: {f.kind.value} after step {f.step} failed (attempt {f.attempt}) at {f.time:.2f} s")
    for e in result.fixture_events:
        where = "" if e.center is None else " at (" + ", ".join(f"{c:.3f}" for c in e.center) + ") m"
        print(f"fixture: {e.reason} at {e.time:.2f} s, vertices {list(e.vertices)}{where}")
    if args.tree:
        print(result.tree_text)
    ident = result.identity
    top = ", ".join(f"{k} {v:.2f}" for k, v in list(ident.distribution.items())[:3])
    print(f"requested {result.knot}, identified {ident.name} with certainty {ident.certainty:.3f} "
          f"({ident.closures} random closures: {top}; Alexander {list(ident.alexander)}, determinant "
          f"{ident.determinant}); {'SUCCESS' if result.success else 'FAILURE'}"
          + ("" if result.success else f": {result.reason} (threshold {CERTAIN})"))
    c = result.clearances
    d = result.rope_diameter
    print(f"simulated {result.sim_time:.2f} s in {result.wall_time:.2f} s wall "
          f"({result.sim_time / max(result.wall_time, 1e-9):.1f}x real time), max edge stretch "
          f"{result.max_stretch:.3f}, max hand IK error {1000 * result.max_ik_error:.2f} mm")
    print(f"min rope self-distance {1000 * c.self_distance:.2f} mm = {c.self_distance / d:.2f} diameters "
          f"(at {c.self_distance_time:.2f} s; diameter {1000 * d:.1f} mm), rope to ring {1000 * c.ring:.1f} mm, "
          f"to hands {1000 * c.hands:.1f} mm, over table {1000 * c.table:.1f} mm, to stand {1000 * c.stand:.1f} mm; "
          f"max base turn rate {result.max_turn_rate:.2f} rad/s (bound {result.scene.spec.turn_speed:.2f})")
    if args.export:
        try:
            write_export(result, args.export)
        except OSError as error:
            return _error(f"cannot write {args.export}: {error}")
        print(f"wrote {args.export}")
    return 0 if result.success else 1


def _run_trials(args: argparse.Namespace, knots: list[str], disturbances: list[str]) -> int:
    import time

    from app.study.output import prepare_dir, write_csv, write_json
    from app.study.runner import SchedulerError, execute
    from robots.knotting.trials import TrialTask, run_trial, settings, summary

    try:
        out = prepare_dir(args.out)
    except (ValueError, OSError) as error:
        return _error(str(error))
    first = args.first_trial
    tasks = [TrialTask(k, d, args.seed, first + i, max_time=args.max_time) for k in knots for d in disturbances
             for i in range(args.trials)]
    started = time.perf_counter()
    try:
        rows = execute(run_trial, tasks, args.scheduler, args.workers, progress=not args.no_progress, desc="trials")
    except SchedulerError as error:
        return _error(str(error))
    seconds = time.perf_counter() - started
    groups = summary(rows)
    flat = [{k: v for k, v in r.items() if k != "layout"} | {"layout": _layout_text(r["layout"])} for r in rows]
    try:
        write_json(out / "trials.json", settings(knots, disturbances, args.trials, args.seed, args.scheduler), rows,
                   summary=groups, seconds=seconds)
        write_csv(out / "trials.csv", flat)
        (out / "trials.md").write_text(markdown(groups) + "\n")
    except OSError as error:
        return _error(f"cannot write the output: {error}")
    print(markdown(groups))
    print(f"{len(rows)} trials in {seconds:.1f} s ({60 * len(rows) / max(seconds, 1e-9):.1f} trials/min, "
          f"{args.scheduler})")
    for name in ("trials.json", "trials.csv", "trials.md"):
        print(out / name)
    return 0


def _layout_text(draws: dict) -> str:
    return "; ".join(f"{k}={v}" for k, v in draws.items())


def markdown(groups: list[dict]) -> str:
    """The trials table: one line per knot and disturbance."""
    from app.study.output import markdown_table

    header = ["knot", "disturbance", "trials", "success", "Wilson 95 %", "median sim [s]", "median wall [s]",
              "median certainty", "min self-distance [d]", "failures by step", "fallbacks fired"]
    lines = []
    for g in groups:
        failures = ", ".join(f"{k}: {v}" for k, v in g["failures_by_step"].items()) or "none"
        fallbacks = ", ".join(f"{k}: {v}" for k, v in g["fallbacks"].items()) or "none"
        lines.append([g["knot"], g["disturbance"], g["trials"], f"{g['successes']}/{g['trials']} "
                      f"({100 * g['rate']:.0f} %)", f"{100 * g['wilson_low']:.0f}-{100 * g['wilson_high']:.0f} %",
                      f"{g['median_sim_s']:.1f}", f"{g['median_wall_s']:.1f}", f"{g['median_certainty']:.2f}",
                      f"{g['min_self_distance_diameters']:.2f}", failures, fallbacks])
    return markdown_table(header, lines)
