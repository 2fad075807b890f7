"""``knotfield robot``: play an exported trajectory on a (real or simulated) NAO, or dry-run it.

Without ``--robot`` the simulated NAO plays it. A real NAO (``--robot
tcp://nao.local:9559``, needs ``pip install 'knotfield[nao]'``) only moves with
``--arm``; ``--dry-run`` prints what would be sent and sends nothing.

Also the ``--robot`` option of ``knotfield serve``: :func:`add_robot_option`
and :func:`backend_from_args`. Only the standard library is imported at module level.
"""

from __future__ import annotations

import argparse
import json
import sys

from app.options import bounded_float, bounded_int

ROBOT_HELP = ("NAOqi address of a real NAO to drive, e.g. tcp://nao.local:9559 "
              "(needs: pip install 'knotfield[nao]'); default: the simulated robot")


def add_robot_option(parser: argparse.ArgumentParser) -> None:
    """``--robot URL``, ``--speed-fraction``, ``--max-jump``, ``--heartbeat-timeout``: for ``serve`` and ``robot``."""
    parser.add_argument("--robot", metavar="URL", default=None, help=ROBOT_HELP)
    parser.add_argument("--speed-fraction", type=bounded_float(0.0, 1.0), default=0.25, metavar="F",
                        help="fraction of each joint's velocity limit a command may reach, in (0, 1] (default 0.25)")
    parser.add_argument("--max-jump", type=bounded_float(0.0, 3.2), default=0.5, metavar="RAD",
                        help="refuse a goal that moves a joint more than this at once, in (0, 3.2] rad (default 0.5)")
    parser.add_argument("--heartbeat-timeout", type=bounded_float(0.0, 60.0), default=None, metavar="S",
                        help="a real NAO counts as lost when a measurement takes longer than this, in (0, 60] s "
                        "(default: adapts to the measured latency, at least 0.25 s)")


def robot_option_error(args: argparse.Namespace) -> str | None:
    """Why ``--robot`` cannot work (malformed URL, ``qi`` missing with the install hint), or None."""
    if getattr(args, "robot", None) is None:
        return None
    from robots.backends import NaoqiUnavailable, parse_robot_url
    from robots.backends.naoqi import import_qi

    if args.robot.strip().lower() in ("sim", "simulated"):
        return None
    try:
        parse_robot_url(args.robot)
        import_qi()
    except (ValueError, NaoqiUnavailable) as error:
        return str(error)
    return None


def backend_from_args(args: argparse.Namespace, parser: argparse.ArgumentParser | None = None):
    """The (not yet connected) backend for ``--robot``; a bad URL or missing ``qi`` exits with the reason."""
    from robots.backends import NaoqiUnavailable, make_backend

    try:
        return make_backend(args.robot, speed_fraction=args.speed_fraction, max_jump=args.max_jump,
                            heartbeat_timeout=args.heartbeat_timeout)
    except (ValueError, NaoqiUnavailable) as error:
        if parser is not None:
            parser.error(str(error))
        raise SystemExit(f"knotfield: error: {error}") from error


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("trajectory", help="exported trajectory JSON (app export, knotting export, "
                        "or robots JointTrajectory.to_dict())")
    add_robot_option(parser)
    parser.add_argument("--speed", type=bounded_float(0.1, 10.0, low_open=False), default=1.0,
                        help="time scale in [0.1, 10], 2 = twice as fast (default 1)")
    parser.add_argument("--dry-run", action="store_true", help="print what would be sent; send nothing")
    parser.add_argument("--arm", action="store_true",
                        help="arm the backend: without it a real robot is not moved")
    parser.add_argument("--approach", action="store_true",
                        help="first move from the measured pose to the trajectory's start at the rate limit")
    parser.add_argument("--connect-timeout", type=bounded_float(0.0, 120.0), default=10.0, metavar="S",
                        help="how long to wait for the robot, in (0, 120] s (default 10)")
    parser.add_argument("--show", type=bounded_int(0, 10_000), default=5, metavar="N",
                        help="in a dry run, print the first and last N commands, 0..10000 (default 5)")


def _print_commands(commands, show: int) -> None:
    picked = commands if len(commands) <= 2 * show else commands[:show] + [None] + commands[-show:]
    for item in picked:
        if item is None:
            print(f"  ... {len(commands) - 2 * show} more ...")
            continue
        t, command = item
        print(f"  t={t:8.3f} s  " + json.dumps({k: round(v, 4) for k, v in command.items()}))


def run(args: argparse.Namespace) -> int:
    from robots.backends import BackendError, NaoqiUnavailable, dry_run, load_trajectory, make_backend, play

    try:
        trajectory = load_trajectory(args.trajectory)
    except ValueError as error:
        print(f"knotfield robot: {error}", file=sys.stderr)
        return 2
    sim_start = {"start": trajectory.at(0.0)} if args.robot is None else {}
    try:
        backend = make_backend(args.robot, speed_fraction=args.speed_fraction, max_jump=args.max_jump,
                               heartbeat_timeout=args.heartbeat_timeout, connect_timeout=args.connect_timeout,
                               **sim_start)
    except (ValueError, NaoqiUnavailable) as error:
        print(f"knotfield robot: {error}", file=sys.stderr)
        return 2
    try:
        connected = backend.connect(args.connect_timeout)
        if args.dry_run:
            start = None
            if args.robot is not None:
                if connected:
                    start = backend.measured()
                else:
                    why = backend.status.last_error or f"no answer within {args.connect_timeout:g} s"
                    print(f"knotfield robot: cannot reach {args.robot} ({why}); "
                          "dry run from the trajectory's first point", file=sys.stderr)
            report = dry_run(trajectory, args.speed, backend.limits, args.speed_fraction, args.max_jump,
                             backend.rate_hz, start=start, approach=args.approach)
            print(report.summary())
            _print_commands(report.commands, args.show)
            return 0 if report.completed else 1
        if not connected:
            why = backend.status.last_error or f"no answer within {args.connect_timeout:g} s"
            print(f"knotfield robot: cannot reach {args.robot}: {why}", file=sys.stderr)
            return 1
        if args.robot is not None and not args.arm:
            print("knotfield robot: not armed, nothing sent: add --arm to move the robot "
                  "(or --dry-run to see what would be sent)", file=sys.stderr)
            return 2
        backend.arm()
        try:
            report = play(backend, trajectory, args.speed, approach=args.approach)
        except KeyboardInterrupt:
            print("knotfield robot: interrupted, disarmed", file=sys.stderr)
            return 130
        finally:
            backend.disarm()
        print(report.summary())
        return 0 if report.completed else 1
    except BackendError as error:
        print(f"knotfield robot: {error}", file=sys.stderr)
        return 1
    finally:
        backend.close()
