"""``knotfield study alphabeta``: path families for alpha/beta ratios on the planar loop (Fig. 3)."""

from __future__ import annotations

from pathlib import Path

from field.study.alphabeta import alphabeta_study
from field.study.deformation import DeformationSetup

from . import figures
from .output import fmt, markdown_table, prepare_dir, write_csv, write_json


def run(args, setup: DeformationSetup) -> list[Path]:
    result = alphabeta_study(args.ratios, setup)
    rows = result.rows()
    out = prepare_dir(args.out)
    settings = {
        "study": "alphabeta",
        "seed": args.seed,
        "random": "none: the loop is static, the seed has no effect",
        "ratios": [float(r) for r in args.ratios],
        "weights": "alpha = ratio, beta = 1 (only the ratio changes the direction)",
        "start": list(setup.start),
        "gamma": setup.gamma,
        "max_steps": setup.max_steps,
        "radius": setup.radius,
        "vertex_spacing": setup.spacing,
        "vertices": len(setup.vertices()),
        "orientation": "clockwise seen from +z, as in the noise study",
        "crossing_distance": "distance [m] from the centre where the path crosses z = 0 (interpolated)",
        "delay": "moves until the path first reaches or crosses z = 0",
    }
    write_csv(out / "alphabeta.csv", rows)
    write_json(out / "alphabeta.json", settings, rows)
    figure = figures.alphabeta_figure(result, out / "alphabeta.png")
    table = markdown_table(["alpha / beta", "outcome", "crossing distance [m]", "delay [moves]"],
                           [[fmt(r["ratio"], 4), r["outcome"], fmt(r["crossing_distance"], 4),
                             fmt(r["delay"])] for r in sorted(rows, key=lambda r: r["ratio"])])
    text = "\n\n".join([
        "# Alpha/beta path families (paper Fig. 3)",
        f"Planar {len(setup.vertices())}-vertex circle of radius {setup.radius} m, start {list(setup.start)}, "
        f"gamma {setup.gamma} m, no noise. Larger alpha/beta: the path travels along the plane first and "
        "crosses nearer the centre, later; smaller: it dives and crosses nearer the wire.",
        table,
        f"![alphabeta]({figure.name})",
    ]) + "\n"
    (out / "alphabeta.md").write_text(text)
    return [out / "alphabeta.csv", out / "alphabeta.json", out / "alphabeta.md", figure]
