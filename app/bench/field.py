"""Field benchmark: Biot-Savart throughput against baselines, and the live scene's tracing.

Targets (issue "field"): the compiled kernel at least 100x magpylib and 20x our
NumPy reference on 2000 points x 64 segments; 32 field lines x 400 steps plus
one insertion under 5 ms median after warm-up; JIT compiles cached on disk.
All baselines are measured in the same run; figures are medians.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile

import numpy as np

from app.bench.common import median_p95, print_table, timings
from field import InsertionParams, Loop, field_lines, insert
from field.kernels import segment_field, segment_field_numpy

_FIRST_CALL = (
    "import time; t0 = time.perf_counter(); import field; t1 = time.perf_counter();"
    "L = field.Loop.circle(1.0, n=64);"
    "field.biot_savart([[0.1, 0.2, 0.3]] * 300, L); field.field_lines(L, 4, 40);"
    "field.insert(L, (0.2, 0.0, -1.0)); t2 = time.perf_counter();"
    "print(f'{t1 - t0:.3f} {t2 - t1:.3f}')"
)


def _random_loop(n: int, rng: np.random.Generator) -> np.ndarray:
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    wobble = 0.2 * rng.normal(size=(n, 3)) / np.sqrt(n)
    return np.stack([np.cos(t), np.sin(t), 0.3 * np.sin(3 * t)], axis=1) + wobble


def _magpylib_field():
    try:
        import magpylib
    except ImportError:
        return None

    def field(points, vertices):
        closed = np.vstack([vertices, vertices[:1]])
        return magpylib.current.Polyline(current=1.0, vertices=closed).getB(points)

    return field


def _throughput(fn, points, vertices, repeats) -> float:
    seconds = np.median(timings(lambda: fn(points, vertices), repeats, warmup=1))
    return len(points) * len(vertices) / seconds


def _first_call_seconds(cache_dir: str) -> tuple[float, float]:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    out = subprocess.run([sys.executable, "-c", _FIRST_CALL], env=env, capture_output=True, text=True, check=True)
    import_s, first_s = map(float, out.stdout.split())
    return import_s, first_s


def main(quick: bool = False) -> int:
    rng = np.random.default_rng(0)
    repeats = 5 if quick else 21
    magpylib_field = _magpylib_field()

    # --- kernel throughput, side by side
    points = rng.normal(size=(2000, 3)) * 1.5
    vertices = _random_loop(64, rng)
    compiled = _throughput(segment_field, points, vertices, repeats)
    reference = _throughput(segment_field_numpy, points, vertices, repeats)
    rows = [["knotfield compiled (numba)", f"{compiled / 1e6:.1f}", "1.0"],
            ["knotfield numpy reference", f"{reference / 1e6:.1f}", f"{compiled / reference:.0f}x"]]
    if magpylib_field is not None:
        magpy = _throughput(magpylib_field, points, vertices, max(3, repeats // 3))
        rows.append(["magpylib Polyline", f"{magpy / 1e6:.2f}", f"{compiled / magpy:.0f}x"])
    else:
        rows.append(["magpylib Polyline", "not installed (pip install magpylib)", "-"])
    print_table("B at 2000 points from a 64-segment loop (median; speed-up = compiled / row)",
                ["kernel", "M pairs/s", "speed-up"], rows)

    # --- scaling of the compiled kernel
    sizes_n = [16, 64, 256, 1024, 4096]
    sizes_m = [1, 100, 10_000] if quick else [1, 100, 10_000, 100_000]
    rows = []
    for n in sizes_n:
        vertices = _random_loop(n, rng)
        row = [str(n)]
        for m in sizes_m:
            if m * n > 5e7 and quick:
                row.append("-")
                continue
            pts = rng.normal(size=(m, 3)) * 1.5
            reps = max(3, min(repeats, int(2e8 / (m * n))))
            row.append(f"{_throughput(segment_field, pts, vertices, reps) / 1e6:.1f}")
        rows.append(row)
    print_table("Compiled kernel scaling, M pairs/s (median)", ["n \\ M", *map(str, sizes_m)], rows)

    # --- the live scene: 32 field lines x 400 steps + one insertion path
    loop = Loop.circle(1.0, n=64)
    params = InsertionParams(gamma=0.02)

    def scene():
        field_lines(loop, count=32, max_steps=400)
        insert(loop, (0.3, 0.1, -1.0), params, max_steps=400)

    lines_only = timings(lambda: field_lines(loop, count=32, max_steps=400), repeats * 3)
    insertion_only = timings(lambda: insert(loop, (0.3, 0.1, -1.0), params, max_steps=400), repeats * 3)
    both = timings(scene, repeats * 3)
    rows = [[name, f"{median_p95(t)[0] * 1e3:.2f}", f"{median_p95(t)[1] * 1e3:.2f}"]
            for name, t in (("32 field lines x 400 steps", lines_only),
                            ("one insertion (<= 400 steps)", insertion_only),
                            ("both (target < 5 ms median)", both))]
    print_table("Live scene tracing, 64-segment loop", ["work", "median ms", "p95 ms"], rows)

    # --- JIT compile cost and the on-disk cache
    with tempfile.TemporaryDirectory() as cache:
        cold_import, cold = _first_call_seconds(cache)
        warm_import, warm = _first_call_seconds(cache)
    print_table(
        "First call in a fresh process (import + first field, lines and insertion)",
        ["numba cache", "import s", "first calls s"],
        [["empty (compiles)", f"{cold_import:.2f}", f"{cold:.2f}"],
         ["filled by the run above", f"{warm_import:.2f}", f"{warm:.2f}"]],
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(quick="--quick" in sys.argv))
