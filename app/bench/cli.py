"""``knotfield bench NAME``: dispatch to the benchmark module ``app.bench.NAME``."""

from __future__ import annotations

import argparse
import importlib

# benchmark name -> what it measures
BENCHMARKS: dict[str, str] = {
    "field": "Biot-Savart kernel throughput, field lines and insertion",
    "app": "browser app server side: change -> flush latency, live ticks/s, startup",
    "robot": "NAO arm IK against pink on the same targets: cold solves, warm tracking points, a 400-point track",
    "knot": "knot tying in the MuJoCo rope simulation: wall time, real-time ratio",
    "timeline": "knot timeline panel: scrub -> scene updated + flushed, replay lag at 1x",
    "study": "the full default noise study (42,000 attempts): time, field/noise split, peak memory",
    "startup": "fresh install (empty numba cache) against warm start: serve, study and tie until work starts",
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("name", choices=sorted(BENCHMARKS), help="which benchmark")
    parser.add_argument("--quick", action="store_true", help="fewer repeats (a smoke run)")


def run(args: argparse.Namespace) -> int:
    module = importlib.import_module(f"app.bench.{args.name}")
    return int(module.main(quick=args.quick) or 0)
