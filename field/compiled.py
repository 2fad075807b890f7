"""Which implementation the field's public functions run: the compiled kernels or their NumPy references.

numba compiles each kernel on its first call and caches it on disk
(``cache=True``); on a fresh install that takes about 15 s on 2 cores. By
default a process simply waits for that on first use, as numba does. A process
that must answer at once (the browser app) calls :func:`compile_in_background`
first: until the compiled kernels are ready, :func:`field.biot_savart`,
:func:`field.field_lines`, :func:`field.insert`,
:class:`field.InsertionController`, :func:`field.solid_angle`,
:func:`field.wire_distance` and the noise of :mod:`field.deformations` compute
with NumPy references of the same formulas (the same results to rounding,
a few times slower). A child process (``python -m field.precompile
--background PID``) compiles the kernels into numba's cache on another core, then
this process loads them and switches over; :func:`compiled_kernels_ready` says
which is in use.

The study kernels (:mod:`field.study`) have no NumPy twin (a study's numbers
must not depend on when they were computed); they compile on first use, or
are found in the cache: the child compiles them too, after the others.

``python -m field.precompile`` compiles every kernel (the Dockerfile runs it at build time).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from pathlib import Path

_ready = threading.Event()
_ready.set()  # until compile_in_background() is called, kernels compile on first use
_started = False
_start_lock = threading.Lock()
_local = threading.local()  # .loading: this thread loads the compiled kernels, whatever _ready says


def compiled_kernels_ready() -> bool:
    """True once the compiled kernels are in use (always, unless :func:`compile_in_background` is still at work)."""
    return _ready.is_set()


def use_compiled() -> bool:
    """Whether the calling thread should run the compiled kernels now."""
    return _ready.is_set() or getattr(_local, "loading", False)


def compile_in_background() -> None:
    """Serve from the NumPy references until the compiled kernels are ready; returns at once.

    Call it before the first computation. Idempotent. If compiling fails, the
    NumPy references go on serving and the error is printed to stderr.
    """
    global _started
    with _start_lock:
        if _started:
            return
        _started = True
        _ready.clear()
    threading.Thread(target=_compile_then_switch, name="field-compile", daemon=True).start()


def wait_for_compiled_kernels(timeout: float | None = None) -> bool:
    """Block until the compiled kernels are in use (or ``timeout`` [s] passed); whether they are."""
    return _ready.wait(timeout)


READY_LINE = "interactive kernels compiled"
"""What ``python -m field.precompile --background`` prints once the kernels this process waits for are cached."""


def _compile_then_switch() -> None:
    # The child fills numba's on-disk cache on another core without holding this
    # process's GIL; loading the cached kernels here then takes a fraction of a second.
    # It goes on with the study's kernels afterwards, so that a later `knotfield study` starts warm.
    package_root = str(Path(__file__).resolve().parents[1])
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [package_root, os.environ.get("PYTHONPATH")])))
    with tempfile.TemporaryFile("w+") as errors:
        child = subprocess.Popen([sys.executable, "-m", "field.precompile", "--background", str(os.getpid())],
                                 env=env, stdout=subprocess.PIPE, stderr=errors, text=True)
        with child.stdout:
            compiled = child.stdout.readline().strip() == READY_LINE
        if not compiled:
            child.wait()
            errors.seek(0)
            print(f"field: compiling the kernels in a child process failed ({errors.read().strip()[-500:]}); "
                  "compiling them here", file=sys.stderr)
    _local.loading = True
    try:
        compile_kernels(study=False)  # loads from the cache the child wrote (or compiles, if it could not)
    except Exception:
        print("field: the compiled kernels could not be loaded; the NumPy references keep serving", file=sys.stderr)
        traceback.print_exc()
        return
    finally:
        _local.loading = False
    _ready.set()


def compile_kernels(interactive: bool = True, study: bool = True) -> None:
    """Compile (or load from numba's cache) the kernels, with the argument types the public functions pass.

    ``interactive``: those with a NumPy reference (the app's and the knot tying's);
    ``study``: the study's (:mod:`field.study`).
    """
    if interactive:
        import numpy as np

        from . import noise
        from .field import biot_savart
        from .field_lines import field_lines
        from .insertion import InsertionController, insert
        from .kernels import solid_angle, wire_distance
        from .loop import Loop
        from .params import InsertionParams

        loop = Loop.circle(0.1, n=16)
        biot_savart(np.zeros(3), loop)
        biot_savart(np.zeros((300, 3)), loop)  # the parallel kernel
        field_lines(loop, 2, 10)
        insert(loop, (0.0, 0.0, -0.2), InsertionParams(), max_steps=5)
        InsertionController().step((0.0, 0.0, -0.2), loop)
        solid_angle(np.zeros((1, 3)), loop.vertices)
        wire_distance(np.zeros((1, 3)), loop.vertices)
        noise.standard_normal(0, 0, 0, (2, 3))
    if study:
        from .study.deformation import Chunk, run_chunk, trajectory_paths

        run_chunk(Chunk("isotropic", 0.1, 1.0, 1.0, 0, 1, 0))
        trajectory_paths("cylindrical", 0.1, 1.0, 1.0, [0])


def exit_with_parent(parent: int) -> None:
    """A background compile is for process ``parent`` only: stop once it has gone (Ctrl-C on ``serve``)."""
    while os.getppid() == parent:
        time.sleep(0.5)
    os._exit(0)
