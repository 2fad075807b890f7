"""``knotfield bench study``: the full default noise study (42,000 attempts, <= 200 moves each).

Reports the wall time of the whole study (chunked, in-process scheduler, numba
threads on every core), the moves actually taken, the split of the per-move
cost between noise generation (counter-based normals + perturbing the 63
vertices) and field evaluation (exact Biot-Savart at one point + the alpha/beta
direction), measured by single-thread micro-kernels on the same sizes and
scaled by the moves taken, and the process's peak resident memory.
"""

from __future__ import annotations

import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

import numba
import numpy as np

from field.insertion import _weighted_direction
from field.kernels import _field_at
from field.noise import fill_normals, noise_key


@numba.njit(cache=True)
def _noise_only(steps, n, width, sigma):
    """``steps`` ticks of noise generation and vertex perturbation (no field)."""
    normals = np.empty(width)
    vx = np.empty(n)
    vy = np.empty(n)
    vz = np.empty(n)
    acc = 0.0
    per = width // n
    for k in range(steps):
        fill_normals(noise_key(numba.uint64(7), numba.uint64(k // 64), numba.uint64(k)), normals)
        for i in range(n):
            vx[i] = 1.0 + sigma * normals[per * i]
            vy[i] = sigma * normals[per * i + 1]
            vz[i] = sigma * normals[per * i + (2 if per == 3 else 1)]
        acc += vx[k % n] + vy[0] + vz[0]
    return acc


@numba.njit(cache=True)
def _field_only(steps, vertices, core_radius):
    """``steps`` field evaluations along a short walk, with core update and alpha/beta direction."""
    n = vertices.shape[0]
    vx = vertices[:, 0].copy()
    vy = vertices[:, 1].copy()
    vz = vertices[:, 2].copy()
    core = np.empty(n)
    scratch = np.empty((5, n))
    x, y, z = 2.0, 0.0, 2.0
    acc = 0.0
    for _ in range(steps):
        for i in range(n):
            m = i + 1 if i + 1 < n else 0
            dx, dy, dz = vx[m] - vx[i], vy[m] - vy[i], vz[m] - vz[i]
            core[i] = core_radius * core_radius * (dx * dx + dy * dy + dz * dz)
        _field_at(x, y, z, vx, vy, vz, core, scratch[0], scratch[1], scratch[2], scratch[3], scratch[4:5, :3], 0)
        wx, wy, wz, norm = _weighted_direction(scratch[4, 0], scratch[4, 1], scratch[4, 2], 0.0, 0.0, 1.0, 1.0, 1.0)
        x += 1e-6 * wx / norm
        y += 1e-6 * wy / norm
        z += 1e-6 * wz / norm
        acc += norm
    return acc


def _per_call(func, *args, steps: int, repeats: int) -> float:
    func(100, *args[1:])  # compile / load from cache
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        func(steps, *args[1:])
        times.append(time.perf_counter() - t0)
    return min(times) / steps


def main(quick: bool = False) -> int:
    from app.study.noise import NoiseConfig, aggregate
    from app.study.runner import execute
    from field.study.deformation import Chunk, run_chunk

    config = NoiseConfig()
    setup = config.setup
    repeats = 1 if quick else 3
    t0 = time.perf_counter()
    run_chunk(Chunk("isotropic", 0.1, 1.0, 1.0, 0, 4, 0, setup))
    run_chunk(Chunk("cylindrical", 0.1, 1.0, 1.0, 0, 4, 0, setup))
    warmup = time.perf_counter() - t0

    walls, results = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        results = execute(run_chunk, config.chunks(), "local", progress=False)
        aggregate(config, results)
        walls.append(time.perf_counter() - t0)
    wall = statistics.median(walls)

    moves = {"isotropic": 0, "cylindrical": 0}
    noisy_moves = {"isotropic": 0, "cylindrical": 0}
    for r in results:
        taken = int(np.where(r.delay >= 0, r.delay, setup.max_steps).sum())
        moves[r.chunk.noise] += taken
        if r.chunk.sigma > 0:
            noisy_moves[r.chunk.noise] += taken
    total_moves = sum(moves.values())

    vertices = setup.vertices()
    n = len(vertices)
    probe = 20_000 if quick else 200_000
    t_noise_iso = _per_call(_noise_only, probe, n, 3 * n, 0.1, steps=probe, repeats=repeats + 1)
    t_noise_cyl = _per_call(_noise_only, probe, n, 2 * n, 0.1, steps=probe, repeats=repeats + 1)
    t_field = _per_call(_field_only, probe, vertices, setup.core_radius, steps=probe, repeats=repeats + 1)
    noise_cpu = noisy_moves["isotropic"] * t_noise_iso + noisy_moves["cylindrical"] * t_noise_cyl
    field_cpu = total_moves * t_field
    threads = numba.get_num_threads()
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0

    attempts = len(config.settings_list()) * config.trajectories
    print(f"noise study, full default: {attempts} attempts, {len(config.chunks())} chunks, "
          f"{threads} numba threads on {os.cpu_count()} cores")
    print(f"  wall time           {wall:8.3f} s  (median of {repeats}; runs {', '.join(f'{w:.3f}' for w in walls)})")
    print(f"  first call (cache)  {warmup:8.3f} s  (loading the compiled kernels)")
    print(f"  moves taken         {total_moves:8d}     ({total_moves / attempts:.1f} per attempt; "
          f"{sum(noisy_moves.values())} with noise)")
    print(f"  per move, 1 thread  noise {1e6 * t_noise_iso:.2f} us isotropic / {1e6 * t_noise_cyl:.2f} us "
          f"cylindrical; field {1e6 * t_field:.2f} us")
    cpu = noise_cpu + field_cpu
    print(f"  CPU split (est.)    noise {noise_cpu:.2f} s ({100 * noise_cpu / cpu:.0f} %), "
          f"field {field_cpu:.2f} s ({100 * field_cpu / cpu:.0f} %); "
          f"sum {cpu:.2f} CPU-s vs wall x threads {wall * threads:.2f} s")
    print(f"  peak memory (RSS)   {peak_mb:8.1f} MB")
    command_walls = _command_walls(repeats)
    command_wall = statistics.median(command_walls)
    print(f"  `knotfield study noise` as a command (default scheduler: a process pool), start to files written: "
          f"{command_wall:.3f} s  (median; runs {', '.join(f'{w:.3f}' for w in command_walls)})")
    ok = wall < 10.0 and command_wall < 10.0 and peak_mb < 1024
    print(f"  target < 10 s and < 1 GB: {'met' if ok else 'NOT met'}")
    return 0


def _command_walls(repeats: int) -> list[float]:
    """Wall times [s] of the whole default command in a fresh process (imports, pool start-up, files)."""
    walls = []
    with tempfile.TemporaryDirectory() as out:
        for _ in range(repeats):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "app.cli", "study", "noise", "--out", out],
                           check=True, capture_output=True)
            walls.append(time.perf_counter() - t0)
    return walls
