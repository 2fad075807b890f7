"""Trace a circle in front of NAO's chest, each hand taking its own side.

Run from the repository root::

    python -m robots.examples.nao_circle [--radius 0.08] [--urdf PATH --package-dir DIR] [--out circle.json]

Shows the robots API: loading NAO, placing the default target loop,
assigning hands by reachability, tracking with warm-started IK, and exporting
velocity-limited joint trajectories as JSON.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from robots import BasePose, RobotModelError, assign_sides, front_loop, load_nao


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--radius", type=float, default=0.08, help="circle radius [m]")
    parser.add_argument("--points", type=int, default=200, help="points on the circle")
    parser.add_argument("--urdf", type=Path, help="another NAO description (default: the project's own)")
    parser.add_argument("--package-dir", type=Path, action="append", default=[],
                        help="folder searched for package:// meshes (repeatable)")
    parser.add_argument("--out", type=Path, help="write both trajectories to this JSON file")
    args = parser.parse_args(argv)

    try:
        nao = load_nao(args.urdf, package_dirs=args.package_dir)
    except RobotModelError as error:
        parser.exit(2, f"error: {error}\n")
    # The walking base can stand anywhere: the loop and the IK follow it.
    nao.base_pose = BasePose(x=0.5, y=0.2, yaw=math.radians(30))

    loop = front_loop(nao, radius=args.radius, count=args.points)
    sides = assign_sides(nao, loop)
    if None in sides:
        print(f"{sides.count(None)} points are out of reach of both hands")
    trajectories = {}
    q = nao.neutral()
    for side in ("left", "right"):
        # Each hand's side of the loop is one arc; start it where the loop first enters that side.
        first = sides.index(side)
        order = np.roll(np.arange(len(loop)), -first)
        arc = loop[[k for k in order if sides[k] == side]]
        trajectory = nao.track(side, arc, q0=q)
        trajectories[side] = trajectory
        error = np.linalg.norm(trajectory.hand_path - trajectory.targets, axis=1).max()
        print(f"{side:>5} hand: {len(arc)} points, all reached: {trajectory.all_reached}, "
              f"largest error {error * 1e3:.3f} mm, duration {trajectory.duration:.2f} s at full speed")
        q = trajectory.positions[-1]

    if args.out:
        args.out.write_text(json.dumps({side: t.to_dict() for side, t in trajectories.items()}))
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
