"""``knotfield study noise``: the 42,000-attempt deformation study, chunked, with a verdict."""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from field.study.deformation import NOISE_KINDS, OUTCOMES, Chunk, DeformationSetup, run_chunk

from . import figures, verdict
from .output import fmt, markdown_table, prepare_dir, write_csv, write_json
from .runner import execute

ROW_KEYS = ("noise", "sigma", "alpha", "beta", "trajectories", "successes",
            "quality_mean", "quality_std", "delay_mean", "delay_std")
DEFAULT_SIGMAS = (0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3)
DEFAULT_PAIRS = ((1.0, 1.0), (2.0, 1.0), (1.0, 2.0))


@dataclass(frozen=True)
class NoiseConfig:
    sigmas: tuple[float, ...] = DEFAULT_SIGMAS
    pairs: tuple[tuple[float, float], ...] = DEFAULT_PAIRS
    kinds: tuple[str, ...] = NOISE_KINDS
    trajectories: int = 1000
    seed: int = 0
    setup: DeformationSetup = field(default_factory=DeformationSetup)
    chunk_size: int = 250

    def __post_init__(self) -> None:
        if not self.sigmas:
            raise ValueError("give at least one noise level (--sigmas)")
        for s in self.sigmas:
            if not (math.isfinite(s) and s >= 0):
                raise ValueError(f"noise std (sigma) must be a finite number >= 0 m, got {s!r}")
        if len(set(self.sigmas)) != len(self.sigmas):
            raise ValueError(f"noise levels must be distinct, got {list(self.sigmas)}")
        if not self.pairs:
            raise ValueError("give at least one alpha,beta pair (--pairs)")
        for a, b in self.pairs:
            if not (math.isfinite(a) and math.isfinite(b) and a >= 0 and b >= 0 and (a > 0 or b > 0)):
                raise ValueError(f"alpha,beta must be finite, >= 0 and not both 0, got {a!r},{b!r}")
        if not self.kinds or any(k not in NOISE_KINDS for k in self.kinds):
            raise ValueError(f"noise kinds must be among {NOISE_KINDS}, got {list(self.kinds)}")
        for name in ("trajectories", "chunk_size"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name.replace('_', ' ')} must be an integer >= 1, got {value!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not 0 <= self.seed < 2**64:
            raise ValueError(f"seed must be an integer in [0, 2**64), got {self.seed!r}")

    def settings_list(self) -> list[tuple[str, float, float, float]]:
        return [(k, float(s), float(a), float(b)) for k in self.kinds for a, b in self.pairs for s in self.sigmas]

    def chunks(self) -> list[Chunk]:
        return [
            Chunk(kind, sigma, alpha, beta, first, min(self.chunk_size, self.trajectories - first), self.seed,
                  self.setup)
            for kind, sigma, alpha, beta in self.settings_list()
            for first in range(0, self.trajectories, self.chunk_size)
        ]

    def settings(self) -> dict:
        s = self.setup
        return {
            "study": "noise",
            "seed": self.seed,
            "trajectories": self.trajectories,
            "sigmas": [float(x) for x in self.sigmas],
            "alpha_beta": [[float(a), float(b)] for a, b in self.pairs],
            "noise_kinds": list(self.kinds),
            "start": list(s.start),
            "gamma": s.gamma,
            "max_steps": s.max_steps,
            "radius": s.radius,
            "vertex_spacing": s.spacing,
            "vertices": len(s.vertices()),
            "orientation": ("clockwise seen from +z (vertex i at angle -i*spacing, as in the authors' scripts): "
                            "B at the centre points -z, so paths from z > 0 are drawn down through the loop")
            if s.clockwise else "counter-clockwise seen from +z",
            "plane": s.plane,
            "plane_meaning": ("alpha weights B's x, y components and beta its z component (the nominal XY plane, "
                              "as in the authors' scripts)") if s.plane == "nominal" else
            "alpha/beta split relative to the noisy loop's best-fit plane at each step",
            "core_radius": s.core_radius,
            "noise_model": ("every tick k, vertex i of the nominal loop moves by sigma * N(0,1): isotropic along "
                            "x, y, z; cylindrical along (cos t_i, sin t_i, 0) and z. Samples of trajectory j at "
                            "tick k: field.noise.noise_key(seed, j, k) (same streams at every setting)"),
            "success": "the path crosses the plane z = 0 at distance < radius from the centre (0, 0, 0)",
            "quality": "distance [m] from the centre of the plane crossing, interpolated linearly between the two "
                       "positions straddling z = 0",
            "delay": "moves until the path first reaches or crosses z = 0",
            "statistics": "means and sample standard deviations (ddof 1) over the successful attempts",
            "chunk_size": self.chunk_size,
        }


def _moments(values: np.ndarray) -> tuple[float | None, float | None]:
    """Mean and sample std; shifted by the first value so equal values give exactly (value, 0)."""
    if len(values) == 0:
        return None, None
    values = values.astype(np.float64)
    shift = values[0]
    d = values - shift
    m = d.mean()
    std = math.sqrt(float(np.sum((d - m) ** 2)) / (len(d) - 1)) if len(d) > 1 else 0.0
    return float(shift + m), std


@dataclass
class NoiseStudy:
    config: NoiseConfig
    rows: list[dict]
    outcomes: list[dict]
    seconds: float
    scheduler: str

    def claims(self) -> list[verdict.Claim]:
        return verdict.evaluate(self.rows)


def aggregate(config: NoiseConfig, results) -> tuple[list[dict], list[dict]]:
    by_setting: dict[tuple, list] = {}
    for result in results:
        c = result.chunk
        by_setting.setdefault((c.noise, float(c.sigma), float(c.alpha), float(c.beta)), []).append(result)
    rows, outcomes = [], []
    for key in config.settings_list():
        parts = sorted(by_setting.get(key, []), key=lambda r: r.chunk.first)
        outcome = np.concatenate([p.outcome for p in parts])
        delay = np.concatenate([p.delay for p in parts])
        quality = np.concatenate([p.quality for p in parts])
        if len(outcome) != config.trajectories:
            raise RuntimeError(f"setting {key} returned {len(outcome)} of {config.trajectories} trajectories")
        ok = outcome == 0
        q_mean, q_std = _moments(quality[ok])
        d_mean, d_std = _moments(delay[ok])
        noise, sigma, alpha, beta = key
        rows.append(dict(zip(ROW_KEYS, (noise, sigma, alpha, beta, int(len(outcome)), int(ok.sum()),
                                        q_mean, q_std, d_mean, d_std))))
        counts = np.bincount(outcome.astype(np.int64), minlength=len(OUTCOMES))
        outcomes.append({"noise": noise, "sigma": sigma, "alpha": alpha, "beta": beta,
                         **{name: int(counts[i]) for i, name in enumerate(OUTCOMES)}})
    return rows, outcomes


def run_study(config: NoiseConfig, scheduler: str = "local", workers: int | None = None,
              progress: bool = True) -> NoiseStudy:
    t0 = time.perf_counter()
    chunks = config.chunks()
    # On the pool: compile the kernel once here, into numba's on-disk cache, so that the workers load it
    # instead of each compiling it (a fresh install would otherwise wait for every worker).
    warm_up = (lambda: run_chunk(dataclasses.replace(chunks[0], count=1))) if scheduler == "processes" else None
    results = execute(run_chunk, chunks, scheduler, workers, progress, desc="noise study", warm_up=warm_up)
    rows, outcomes = aggregate(config, results)
    return NoiseStudy(config, rows, outcomes, time.perf_counter() - t0, scheduler)


# ------------------------------------------------------------------ reports
def verdict_markdown(claims, images: list[str] | None = None) -> str:
    lines = [markdown_table(["claim (paper Sec. V-A-2)", "verdict", "evidence"],
                            [[c.claim, f"**{c.verdict}**", c.evidence] for c in claims])]
    if images:
        lines.append("")
        lines += [f"![{Path(p).stem}]({p})" for p in images]
    return "\n".join(lines)


EXPLANATION = """\
What differs from the paper's setup (and may explain claims that do not reproduce):

- The start point, step length and iteration limit are not in the paper; we use the authors' scripts'
  (2, 0, 2), gamma 0.05 and 200 moves. The quality trends depend on where the noise-free path
  crosses (here {q0:.3f} m from the centre for alpha = beta): in our runs noise pulls the mean
  crossing distance towards the middle of the loop, under both noise kinds. Crossings near the
  centre without noise move outwards (worse); those far from it move inwards (better). So "worse with
  isotropic noise" holds only where the noise-free crossing is central (for all three pairs from an
  on-axis start, e.g. `--start 0,0,2`), and "better with cylindrical noise" only where it is far out.
  Neither claim holds for every alpha/beta pair from one start. Also, with gamma 0.05 m and 200
  moves a path has 10 m of travel; a smaller gamma (e.g. 0.01) never reaches the plane.
- Our field is the exact Biot-Savart field of the polyline; the authors' Matlab summed
  left-endpoint point elements (about 2.6 degrees of direction error at the start).
- The loop is perturbed at every tick, including the first; the authors' script moves once on the
  unperturbed loop. Crossings are interpolated at z = 0 rather than read at the first |z| < 0.05,
  which can shift the delay by one move and the quality by part of a step.
- Delay and quality statistics are over successful attempts. The paper's committed script ran one
  trial per setting (1000 intended), so its figures' sample sizes and error bars are unknown.
"""


def summary_markdown(study: NoiseStudy, claims, images: list[str]) -> str:
    cfg = study.config
    s = cfg.setup
    table = markdown_table(
        ["noise", "sigma", "alpha", "beta", "attempts", "successes", "outside", "no crossing",
         "quality mean [m]", "quality std", "delay mean", "delay std"],
        [[r["noise"], fmt(r["sigma"], 2), fmt(r["alpha"], 3), fmt(r["beta"], 3), r["trajectories"],
          r["successes"], o["outside"], o["no_crossing"] + o["zero_field"],
          fmt(r["quality_mean"], 4), fmt(r["quality_std"], 4), fmt(r["delay_mean"], 2), fmt(r["delay_std"], 2)]
         for r, o in zip(study.rows, study.outcomes)],
    )
    zero = [r for r in study.rows if r["sigma"] == min(cfg.sigmas) and r["quality_mean"] is not None]
    q0 = zero[0]["quality_mean"] if zero else math.nan
    return "\n\n".join([
        "# Noise study (deformation robustness)",
        f"{len(cfg.settings_list())} settings x {cfg.trajectories} trajectories = "
        f"{len(cfg.settings_list()) * cfg.trajectories} attempts; seed {cfg.seed}; start {list(s.start)}; "
        f"gamma {s.gamma}; at most {s.max_steps} moves; {len(s.vertices())}-vertex circle of radius {s.radius} m "
        f"(current clockwise seen from +z); alpha/beta split in the {s.plane} plane. "
        f"Computed in {study.seconds:.1f} s ({study.scheduler} scheduler).",
        "## Verdict",
        verdict_markdown(claims),
        "\n".join(f"- {c.claim}: " + "; ".join(c.details) for c in claims if c.details),
        EXPLANATION.format(q0=q0),
        "## Results per setting",
        table,
        "## Figures",
        "\n".join(f"![{Path(p).stem}]({p})" for p in images),
    ]) + "\n"


def write_outputs(study: NoiseStudy, out: str | Path) -> list[Path]:
    directory = prepare_dir(out)
    claims = study.claims()
    files = [directory / "noise.csv", directory / "noise.json", directory / "verdict.json"]
    write_csv(files[0], study.rows)
    write_json(files[1], study.config.settings(), study.rows)
    import json

    files[2].write_text(json.dumps({"claims": [c.as_dict() for c in claims], "outcomes": study.outcomes},
                                   indent=2) + "\n")
    images = figures.noise_figures(study.rows, directory)
    md = directory / "noise.md"
    md.write_text(summary_markdown(study, claims, [p.name for p in images]))
    return files + [md] + images
