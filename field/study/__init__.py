"""Batched computations behind ``knotfield study`` (pure: numpy and numba only).

- :mod:`field.study.deformation`: the 42,000-attempt noise study kernel, split
  into independent :class:`~field.study.deformation.Chunk` s.
- :mod:`field.study.stopping`: the paper's stopping experiment (Fig. 2).
- :mod:`field.study.alphabeta`: alpha/beta path families (Fig. 3).
"""

from .deformation import (
    NOISE_KINDS,
    OUTCOMES,
    PLANES,
    Chunk,
    ChunkResult,
    DeformationSetup,
    Paths,
    circle_vertices,
    run_chunk,
    trajectory_paths,
)

__all__ = [
    "NOISE_KINDS",
    "OUTCOMES",
    "PLANES",
    "Chunk",
    "ChunkResult",
    "DeformationSetup",
    "Paths",
    "circle_vertices",
    "run_chunk",
    "trajectory_paths",
]

from .alphabeta import RATIOS, AlphaBetaResult, alphabeta_study  # noqa: E402
from .stopping import SHAPES, StoppingResult, stopping_study  # noqa: E402

__all__ += ["RATIOS", "SHAPES", "AlphaBetaResult", "StoppingResult", "alphabeta_study", "stopping_study"]
