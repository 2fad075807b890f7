"""``knotfield study stopping``: static loops, the paper's |B|-drop stop (Fig. 2)."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

from field.study.stopping import SHAPES, stopping_study

from . import figures
from .output import fmt, markdown_table, prepare_dir, write_csv, write_json

ROW_KEYS = ("shape", "path", "start_x", "start_y", "start_z", "steps", "stop_x", "stop_y", "stop_z",
            "stop_ratio", "passed_through", "linking_number", "stop_reason")


def settings(args) -> dict:
    return {
        "study": "stopping",
        "seed": args.seed,
        "random": "none: the loops are static, the seed has no effect",
        "shapes": list(args.shapes),
        "loops": {"planar": "Loop.circle(1 m, n=64)", "folded": "Loop.folded(1 m, 90 deg, n=64)",
                  "double": "Loop.double(1 m, n=128), two turns"},
        "starts": args.starts,
        "start_height": args.height,
        "start_ring_radius": args.ring_radius,
        "start_ring": "starts at centroid - height*R*normal + ring_radius*R*(cos p axis1 + sin p axis2), "
                      "R the loop's mean radius, on the side from which the field enters the loop",
        "gamma": args.gamma,
        "max_steps": args.max_steps,
        "stopping": "paper: stop at the first decrease of |B| along the path",
        "stop_ratio": "distance of the stop point from the loop's centroid over its mean radius",
        "passed_through": "non-zero linking number of the path with the loop (solid-angle jumps)",
    }


def rows_of(results) -> list[dict]:
    rows = []
    for result in results:
        ratios = result.stop_ratios()
        for i, (start, insertion) in enumerate(zip(result.starts, result.insertions)):
            stop = insertion.stop_point
            rows.append(dict(zip(ROW_KEYS, (
                result.shape, i, float(start[0]), float(start[1]), float(start[2]), int(insertion.steps),
                float(stop[0]), float(stop[1]), float(stop[2]), float(ratios[i]), bool(insertion.passed_through),
                int(insertion.linking_number), insertion.stop_reason.value))))
    return rows


def run(args) -> list[Path]:
    results = stopping_study(args.shapes, args.starts, args.height, args.ring_radius, args.gamma, args.max_steps)
    out = prepare_dir(args.out)
    rows = rows_of(results)
    write_csv(out / "stopping.csv", rows)
    write_json(out / "stopping.json", settings(args), rows)
    figure = figures.stopping_figure(results, out / "stopping.png")
    summary = []
    for shape in args.shapes:
        sel = [r for r in rows if r["shape"] == shape]
        ratios = [r["stop_ratio"] for r in sel]
        summary.append([shape, len(sel), sum(r["passed_through"] for r in sel), fmt(min(ratios)),
                        fmt(sum(ratios) / len(ratios)), fmt(max(ratios)),
                        ", ".join(sorted({r["stop_reason"] for r in sel})),
                        ", ".join(f"{k}: {n}" for k, n in
                                  sorted(Counter(abs(r["linking_number"]) for r in sel).items()))])
    text = "\n\n".join([
        "# Stopping study (paper Fig. 2)",
        f"{args.starts} starts per loop on a ring {args.height} mean radii before the loop, "
        f"{args.ring_radius} mean radii wide; gamma {args.gamma} m; paper stopping rule (first drop of |B|).",
        markdown_table(["loop", "paths", "passed through", "stop ratio min", "mean", "max", "stop reasons",
                        "paths by turns passed"], summary),
        "Stop ratio: stop-point distance from the loop centroid over the loop's mean radius (< 1: inside). "
        "Turns passed: |linking number|, turns of the loop the path passed through (a two-turn loop can be "
        "passed through once or twice; the paper's rule may stop between the turns, where |B| first dips).",
        f"![stopping]({figure.name})",
    ]) + "\n"
    (out / "stopping.md").write_text(text)
    return [out / "stopping.csv", out / "stopping.json", out / "stopping.md", figure]


__all__ = ["SHAPES", "run"]
