"""knotfield's field package: the virtual magnetic field of a rope loop, and following it.

Pure computation (NumPy and numba): no robot, no viewer. SI units throughout:
metres, amperes, tesla, radians. The method: Marzinotto & Stork, "Rope through
Loop Insertion for Robotic Knotting: A Virtual Magnetic Field Formulation",
Humanoids 2016.

Main entry points:

- :class:`Loop`: the target loop (closed polyline; vertex order = current).
- :func:`biot_savart`: exact field of the loop at any points [T].
- :class:`InsertionParams`, :func:`next_reference`, :func:`insert`,
  :class:`InsertionController`: the insertion controller, one pure tick, a
  whole path, or tick by tick with the stopping rules and measured feedback.
- :func:`field_lines`: batched field lines with |B| for drawing.
- :mod:`field.deformations`: the paper's disturbances as per-step loop providers.
- :func:`compile_in_background`, :func:`compiled_kernels_ready`: answer at once on
  a fresh install, from NumPy references, while numba compiles (:mod:`field.compiled`).
"""

from . import deformations
from .compiled import compile_in_background, compile_kernels, compiled_kernels_ready, wait_for_compiled_kernels
from .field import biot_savart
from .field_lines import FieldLines, field_lines
from .insertion import (
    Insertion,
    InsertionController,
    LoopProviderError,
    StopReason,
    insert,
    next_reference,
    weighted_field,
)
from .kernels import DEFAULT_CORE_RADIUS, MU0, solid_angle, wire_distance
from .loop import PRESETS, Loop, Opening, Plane
from .params import InsertionParams

__all__ = [
    "DEFAULT_CORE_RADIUS",
    "MU0",
    "PRESETS",
    "FieldLines",
    "Insertion",
    "InsertionController",
    "LoopProviderError",
    "InsertionParams",
    "Loop",
    "Opening",
    "Plane",
    "StopReason",
    "biot_savart",
    "compile_in_background",
    "compile_kernels",
    "compiled_kernels_ready",
    "deformations",
    "field_lines",
    "insert",
    "next_reference",
    "solid_angle",
    "wait_for_compiled_kernels",
    "weighted_field",
    "wire_distance",
]
