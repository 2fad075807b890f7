"""The NumPy references that serve while numba compiles, and the switch to the compiled kernels."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import field
from field import PRESETS, InsertionController, InsertionParams, Loop, deformations
from field import compiled as compiled_module
from field.noise import standard_normal

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def references(monkeypatch):
    """Run the public functions on their NumPy references (as while :func:`field.compile_in_background` works)."""

    def run(function):
        monkeypatch.setattr(compiled_module, "_ready", threading.Event())  # not set: not ready
        assert not field.compiled_kernels_ready()
        try:
            return function()
        finally:
            monkeypatch.undo()

    return run


def test_the_kernels_are_compiled_by_default():
    """In a fresh interpreter (in this one, an earlier test may have started a background compile)."""
    check = "import field; print(field.compiled_kernels_ready())"
    done = subprocess.run([sys.executable, "-c", check], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.stdout.strip() == "True", done.stderr


@pytest.mark.parametrize("preset", PRESETS)
def test_field_lines_from_the_references_match_the_compiled_ones(references, preset):
    loop = getattr(Loop, preset)(n=48)
    compiled = field.field_lines(loop, 12, 300)
    reference = references(lambda: field.field_lines(loop, 12, 300))
    np.testing.assert_array_equal(reference.lengths, compiled.lengths)
    np.testing.assert_array_equal(reference.ends, compiled.ends)
    np.testing.assert_allclose(reference.points, compiled.points, atol=1e-10)
    np.testing.assert_allclose(reference.magnitude, compiled.magnitude, rtol=1e-9)
    reversed_current = references(lambda: field.field_lines(loop, 12, 300, current=-2.0))
    np.testing.assert_allclose(reversed_current.points, field.field_lines(loop, 12, 300, current=-2.0).points,
                               atol=1e-10)


@pytest.mark.parametrize("preset", ["circle", "folded", "double", "trefoil"])
@pytest.mark.parametrize("stopping", ["robust", "paper"])
def test_insertions_from_the_references_match_the_compiled_ones(references, preset, stopping):
    loop = getattr(Loop, preset)(n=64)
    params = InsertionParams(gamma=0.02 * loop.mean_radius)
    start = loop.centroid - 0.7 * loop.mean_radius * loop.plane().normal + 0.1 * loop.mean_radius * loop.plane().axis1
    compiled = field.insert(loop, start, params, stopping=stopping)
    reference = references(lambda: field.insert(loop, start, params, stopping=stopping))
    assert compiled.passed_through or preset == "double"  # the scene is one where something happens
    assert (reference.stop_reason, reference.linking_number, reference.crossing_index) == \
        (compiled.stop_reason, compiled.linking_number, compiled.crossing_index)
    np.testing.assert_allclose(reference.path, compiled.path, atol=1e-10)
    np.testing.assert_allclose(reference.field_magnitude, compiled.field_magnitude, rtol=1e-9)
    if compiled.crossing_point is not None:
        np.testing.assert_allclose(reference.crossing_point, compiled.crossing_point, atol=1e-10)


def test_controller_on_a_moving_loop_matches_between_references_and_compiled(references):
    base = Loop.circle(0.1, n=32)
    provider = deformations.IsotropicNoise(deformations.RigidMotion(base, (0.01, 0.01, 0.0)), 0.002, dt=0.05)
    start = np.array([0.02, 0.01, -0.08])  # below the loop: its field leads up through it

    def run():
        controller = InsertionController(InsertionParams(gamma=0.004), max_steps=200)
        reference = start
        step = 0
        while reference is not None:
            reference = controller.step(reference, provider(step))
            step += 1
        return controller.result()

    compiled = run()
    reference = references(run)
    assert compiled.passed_through and compiled.stop_reason == reference.stop_reason
    np.testing.assert_allclose(reference.path, compiled.path, atol=1e-10)


def test_point_kernels_and_noise_match_between_references_and_compiled(references):
    rng = np.random.default_rng(1)
    loop = Loop.trefoil(n=40)
    points = rng.normal(scale=0.1, size=(700, 3))  # above the size where the field runs in parallel
    for function in (lambda: field.biot_savart(points, loop, 2.5), lambda: field.biot_savart(points[0], loop),
                     lambda: field.solid_angle(points, loop.vertices),
                     lambda: field.wire_distance(points, loop.vertices)):
        np.testing.assert_allclose(references(function), function(), rtol=1e-10, atol=1e-18)
    for shape in ((63, 3), (5,), (7, 2)):
        np.testing.assert_allclose(references(lambda s=shape: standard_normal(3, 1, 41, s)),
                                   standard_normal(3, 1, 41, shape), rtol=1e-15, atol=0)


def test_compile_in_background_serves_at_once_then_switches_to_the_compiled_kernels(tmp_path):
    """In a fresh process: answers from the references at once, compiled kernels later, the same numbers."""
    script = textwrap.dedent("""
        import numpy as np
        import field
        loop = field.Loop.circle(0.1, n=32)
        start = (0.01, 0.0, -0.08)
        field.compile_in_background()
        assert not field.compiled_kernels_ready()
        early = field.insert(loop, start), field.field_lines(loop, 6, 100)
        assert not field.compiled_kernels_ready()  # the child process has barely started
        assert field.wait_for_compiled_kernels(timeout=300), "the compiled kernels never took over"
        late = field.insert(loop, start), field.field_lines(loop, 6, 100)
        assert early[0].passed_through and early[0].steps == late[0].steps
        assert np.allclose(early[0].path, late[0].path, atol=1e-10)
        assert np.allclose(early[1].points, late[1].points, atol=1e-10)
        print("switched")
    """)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    done = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=400)
    assert done.returncode == 0 and "switched" in done.stdout, done.stderr[-3000:]


def _children(pid: int) -> list[int]:
    children = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            children.append(int(stat.parent.name))
    return children


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc to find the child process")
def test_the_background_compile_ends_with_the_process_that_started_it(tmp_path):
    script = "import time, field; field.compile_in_background(); print('started', flush=True); time.sleep(120)"
    env = dict(os.environ, PYTHONPATH=str(ROOT), NUMBA_CACHE_DIR=str(tmp_path / "cache"))  # empty: a long compile
    parent = subprocess.Popen([sys.executable, "-c", script], env=env, stdout=subprocess.PIPE, text=True)
    try:
        assert parent.stdout.readline().strip() == "started"
        deadline = time.monotonic() + 30
        while not (children := _children(parent.pid)) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert children, "no child process compiles the kernels"
    finally:
        parent.kill()
        parent.wait()
    deadline = time.monotonic() + 60  # a grace, not a speed bound: an orphaned compile would run for minutes
    while any(Path(f"/proc/{c}").exists() and "Z" not in Path(f"/proc/{c}/stat").read_text().rsplit(")", 1)[1][:3]
              for c in children) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert time.monotonic() < deadline, "the compile went on after its parent was gone"
