"""Alpha/beta path families on the planar loop (paper Sec. III-B, Fig. 3).

The noise-free case of :mod:`field.study.deformation`: the same loop, start,
step and crossing metrics, one path per ratio alpha/beta (beta = 1, as in the
authors' scripts; only the ratio changes the direction).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import checks
from .deformation import OUTCOMES, DeformationSetup, Paths, trajectory_paths

RATIOS = (1.0, math.sqrt(2.0), 2.0, 10.0, 100.0, 1 / math.sqrt(2.0), 0.5, 0.1, 0.01)
"""alpha = beta, sqrt2 beta, 2 beta, 10 beta, 100 beta and the inverse ratios."""


@dataclass(frozen=True)
class AlphaBetaResult:
    ratios: np.ndarray
    paths: Paths

    def rows(self) -> list[dict]:
        rows = []
        for i, ratio in enumerate(self.ratios):
            crossed = int(self.paths.delay[i]) >= 0
            rows.append({
                "ratio": float(ratio),
                "alpha": float(ratio),
                "beta": 1.0,
                "outcome": OUTCOMES[int(self.paths.outcome[i])],
                "crossing_distance": float(self.paths.quality[i]) if crossed else None,
                "delay": int(self.paths.delay[i]) if crossed else None,
            })
        return rows


def alphabeta_study(ratios=RATIOS, setup: DeformationSetup | None = None) -> AlphaBetaResult:
    """One noise-free path per ratio alpha/beta from ``setup.start`` (default: the noise study's setup)."""
    setup = DeformationSetup() if setup is None else setup
    values = np.array([checks.positive("ratio alpha/beta", r, unit="") for r in ratios])
    if not 1 <= len(values) <= 1000:
        raise ValueError(f"give 1 to 1000 ratios alpha/beta, got {len(values)}")
    paths = [trajectory_paths("isotropic", 0.0, float(r), 1.0, [0], 0, setup) for r in values]
    width = max(p.paths.shape[1] for p in paths)
    merged = Paths(
        paths=np.concatenate([p.paths for p in paths]).reshape(len(values), width, 3),
        lengths=np.concatenate([p.lengths for p in paths]),
        outcome=np.concatenate([p.outcome for p in paths]),
        delay=np.concatenate([p.delay for p in paths]),
        quality=np.concatenate([p.quality for p in paths]),
    )
    return AlphaBetaResult(values, merged)
