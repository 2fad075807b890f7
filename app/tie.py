"""``knotfield tie KNOT``: tie a knot in the MuJoCo simulation and verify its type.

Prints the step log (step, action, arm, start and end time [s], the switching
condition that ended it) and the identified knot; exits 1 when the identified
knot is not the requested one.

``--disturb KIND:VALUE`` disturbs the anchoring ring (paper, in-context tests):
``wave-perpendicular:R`` / ``wave-parallel:R`` a cosine wave of amplitude/radius
ratio R (0..0.5) perpendicular to / in the ring's plane; ``motion:A`` a bounded
translation of amplitude A [m] (0..0.05) with a small rotation.

Step 6 turns the base (6.1) by default; ``--twist`` uses the arms' twist (6.2)
instead. In step 7 a fixture (standing in for the helper who held the
crossing in the paper's NAO trefoil) pinches the rope loop's crossing (and,
for more than one turn, the legs' twists) until the end; 7_3's second step 7
keeps that same hold.

Ring disturbances ``--disturb``: the unknot, 3_1 and 4_1 succeed with
``wave-perpendicular:0.2``, ``wave-parallel:0.2`` (the paper's 1/5) and
``motion:0.01``, 5_2 with ``wave-perpendicular:0.2`` and ``motion:0.01``, 7_3
with ``wave-perpendicular:0.2`` (its rope then comes within 0.31 diameters of
itself); 5_2 with ``wave-parallel:0.2`` and 7_3 with ``wave-parallel:0.2`` or
``motion:0.01`` lose a tail and fail. A grasp whose rope end the moving ring
carries out of reach moves the base again (rate limited) once it stops getting
closer; a hand backing off after a release stops where the arm gets no further.
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("knot", help="knot to tie: 0_1 (unknot), 3_1, 4_1, 5_2, 7_3")
    parser.add_argument("--export", metavar="FILE", help="write the run as JSON (steps, joints, hands, rope)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the identification and disturbance")
    parser.add_argument("--disturb", metavar="KIND:VALUE",
                        help="ring disturbance: wave-perpendicular:R, wave-parallel:R (R = amplitude/radius, "
                             "0..0.5) or motion:A (A translation amplitude [m], 0..0.05)")
    step6 = parser.add_mutually_exclusive_group()
    step6.add_argument("--turn-base", dest="turn_base", action="store_true", default=True,
                       help="build the rope loop by turning the base (6.1; the default)")
    step6.add_argument("--twist", dest="turn_base", action="store_false",
                       help="build the rope loop by twisting the rope with the arms (6.2; the hands hold the ends "
                            "too far apart to swap them, so only the unknot ties this way)")
    parser.add_argument("--max-time", type=float, default=120.0, help="simulated time limit [s]")
    parser.add_argument("--tree", action="store_true", help="print the behaviour tree at the end")


def run(args: argparse.Namespace) -> int:
    import sys

    from robots.knotting import Disturbance, recipe, tie, write_export

    try:
        recipe(args.knot)
        disturb = Disturbance.parse(args.disturb) if args.disturb else None
    except ValueError as error:
        print(f"knotfield tie: error: {error}", file=sys.stderr)
        return 2
    result = tie(args.knot, seed=args.seed, disturb=disturb, turn_base=args.turn_base, max_time=args.max_time)
    print(f"{'step':>6}  {'action':<24} {'arm':<8} {'start':>7} {'end':>7}  condition")
    for s in result.steps:
        mark = "" if s.status == "SUCCESS" else f" [{s.status}]"
        print(f"{s.step:>6}  {s.action:<24} {s.arm:<8} {s.start:7.2f} {s.end:7.2f}  {s.condition}{mark}")
    if args.tree:
        print(result.tree_text)
    ident = result.identity
    print(f"requested {result.knot}, identified {ident.name} (Alexander {list(ident.alexander)}, "
          f"determinant {ident.determinant}); {'SUCCESS' if result.success else 'FAILURE'}")
    print(f"simulated {result.sim_time:.2f} s in {result.wall_time:.2f} s wall "
          f"({result.sim_time / max(result.wall_time, 1e-9):.1f}x real time), max edge stretch "
          f"{result.max_stretch:.3f}, max hand IK error {1000 * result.max_ik_error:.2f} mm")
    print(f"min rope self-distance {1000 * result.min_self_distance:.1f} mm (rope diameter "
          f"{2000 * result.scene.world.spec.radius:.1f} mm), min rope-ring distance "
          f"{1000 * result.min_ring_distance:.1f} mm, max base turn rate {result.max_turn_rate:.2f} rad/s "
          f"(bound {result.scene.spec.turn_speed:.2f}), ring passes {result.ring_passes[0]} -> {result.ring_passes[1]}")
    if args.export:
        write_export(result, args.export)
        print(f"wrote {args.export}")
    return 0 if result.success else 1
