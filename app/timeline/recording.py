"""A finished knotting run as an immutable, validated recording that replays without physics.

A :class:`Recording` is built from the knotting export dict (``TieResult.export()``,
or a file written by ``knotfield tie --export`` / this panel) and, when present,
its ``"timeline"`` block (see :mod:`.capture`): per control tick the joint
angles, base pose, hands, rope, ring, grasps, fixture, the active insertion's
target loop and the behaviour tree's statuses. Without that block what a
replay needs is derived from the export's typed records (step records with
their insertion targets, grasp and release events, fixture events; see
:attr:`Recording.derived`). Nothing here parses a node's name or a
condition's wording.

:meth:`Recording.state_at` gives the scene at any time: continuous quantities
(joints, base, hands, rope, ring) interpolated linearly between samples,
discrete ones (grasps, target, statuses) from the latest sample at or before
the time. Every array is read-only; nothing here runs physics.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np

TIMELINE_FORMAT = "knotfield.timeline"
TIMELINE_VERSION = 2  # 2: adds "clamped" (the fixture's vertices per sample); 1 is still read
KNOT_FORMAT = "knotfield.knot"  # the knotting export (robots.knotting.runner); files without "format" predate it
KNOT_VERSIONS = (2,)
STATUS_CODES = {"RUNNING": "R", "SUCCESS": "S", "FAILURE": "F", "INVALID": "I"}
STATUS_NAMES = {code: name for name, code in STATUS_CODES.items()}
SIDES = ("left", "right")

# The paper's step names (Marzinotto & Stork 2016, Sec. "Tying Knots"; arm 1 = left, arm 2 = right hand at the start).
STEP_TITLES = {
    "1": "Approach the loop with the base",
    "2": "Arm 2 grasps Rf",
    "3": "Arms 1, 2 insert Rf through the anchoring ring",
    "4": "Arm 1 grasps Rf, arm 2 releases Rf",
    "5": "Arm 2 grasps R0",
    "6": "Construct a rope loop",
    "6.1": "Turn base",
    "6.2": "Twist rope",
    "7": "Arm 1 passes R0 through the rope loop",
    "8": "Arm 2 releases Rf",
    "9": "Arm 2 grasps R0, arm 1 releases R0",
    "10": "Arm 1 grasps Rf",
}
KNOT_NAMES = {"0_1": "unknot", "3_1": "trefoil", "4_1": "figure-eight knot", "5_2": "three-twist knot",
              "7_3": "7_3 knot"}
_STEP_KEYS = ("step", "action", "arm", "start", "end", "condition", "status")


def knot_label(name: str) -> str:
    """``"3_1 trefoil"`` for ``"3_1"`` (the name itself when it has no common name)."""
    common = KNOT_NAMES.get(name)
    return f"{name} {common}" if common and common != f"{name} knot" else name


def step_title(step: str, action: str = "") -> str:
    """The paper's name of step ``step`` ("6.1" -> "Turn base"); repeats ("6#2") use their step's name."""
    base = str(step).split("#")[0]
    return STEP_TITLES.get(base, STEP_TITLES.get(base.split(".")[0], action or "step"))


@dataclass(frozen=True)
class StepRow:
    """One entry of the run's step log, with the paper's step name."""

    index: int
    step: str
    title: str
    action: str
    arm: str
    start: float
    end: float
    condition: str
    status: str
    condition_code: str = ""
    target: str | None = None
    end_of_rope: str | None = None

    @property
    def label(self) -> str:
        """``"7 Arm 1 passes R0 through the rope loop"``."""
        return f"{self.step} {self.title}"

    @property
    def duration(self) -> float:
        return self.end - self.start


@dataclass(frozen=True)
class TimelineState:
    """The scene at one time of a recording (positions [m], world frame; angles [rad]).

    Attributes:
        time: The time asked for, clamped to the recording [s].
        sample: Index of the latest sample at or before ``time``.
        q: Joint angles in :attr:`Recording.joint_names` order.
        base: Base pose (x [m], y [m], yaw [rad]).
        hands: Side -> hand (grip point) position.
        rope: Rope vertices (V, 3), R0 first.
        ring: Anchoring ring vertices (k, 3), closed.
        held: Side -> held rope vertex (None: hand open).
        fixed: Rope vertex held by the fixture (None: none).
        target_kind: "ring", "rope" (the rope's own loop) or None (no insertion running).
        target: Target loop vertices (n, 3), closed, or None.
        step: Index into :attr:`Recording.rows` of the current step (None before the first).
        statuses: Behaviour-tree node name -> status name.
        clamped: Rope vertices the fixture holds (empty: none).
    """

    time: float
    sample: int
    q: np.ndarray
    base: tuple[float, float, float]
    hands: dict[str, np.ndarray]
    rope: np.ndarray
    ring: np.ndarray
    held: dict[str, int | None]
    fixed: int | None
    target_kind: str | None
    target: np.ndarray | None
    step: int | None
    statuses: dict[str, str]
    clamped: tuple[int, ...] = ()


# ---------------------------------------------------------------- validation helpers
def _require(data: dict, key: str, where: str, kind=None):
    if not isinstance(data, dict) or key not in data:
        raise ValueError(f"{where}: missing {key!r}")
    value = data[key]
    if kind is not None and not isinstance(value, kind):
        raise ValueError(f"{where}.{key}: expected {getattr(kind, '__name__', kind)}, got {type(value).__name__}")
    return value


def _array(value, name: str, shape: tuple, dtype=float) -> np.ndarray:
    """``value`` as a finite array of ``shape`` (None = any size); ValueError names the problem."""
    text = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
    try:
        array = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a numeric array of shape {text} (ragged or non-numeric)") from None
    if array.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, array.shape)):
        raise ValueError(f"{name}: expected shape {text}, got {array.shape}")
    if array.dtype.kind == "f" and not np.all(np.isfinite(array)):
        raise ValueError(f"{name}: contains NaN or infinite values")
    return array


def _frozen(array: np.ndarray) -> np.ndarray:
    array = np.ascontiguousarray(array)
    array.setflags(write=False)
    return array


def _interp_rows(t_src: np.ndarray, values: np.ndarray, t_dst: np.ndarray) -> np.ndarray:
    """Linear interpolation of ``values (K, ...)`` given at ``t_src`` onto ``t_dst`` (held at the ends)."""
    if len(t_src) == 1:
        return np.repeat(values[:1], len(t_dst), axis=0)
    i = np.clip(np.searchsorted(t_src, t_dst, side="right") - 1, 0, len(t_src) - 2)
    span = np.maximum(t_src[i + 1] - t_src[i], 1e-12)
    f = np.clip((t_dst - t_src[i]) / span, 0.0, 1.0).reshape((-1,) + (1,) * (values.ndim - 1))
    return values[i] * (1 - f) + values[i + 1] * f


def rope_span(rope: np.ndarray, loop_vertices: np.ndarray) -> tuple[int, int] | None:
    """``(i, j)`` with ``rope[i:j + 1]`` equal to ``loop_vertices`` (a sub-chain), or None."""
    n = len(loop_vertices)
    for i in np.flatnonzero(np.all(rope == loop_vertices[0], axis=1)):
        if i + n <= len(rope) and np.array_equal(rope[i:i + n], loop_vertices):
            return int(i), int(i + n - 1)
    return None


def default_ring() -> np.ndarray:
    """The undisturbed anchoring ring of the default knotting scene."""
    from robots.knotting.rope import WorldSpec, ring_polyline
    from robots.knotting.scene import SceneSpec

    spec, world = SceneSpec(), WorldSpec()
    return ring_polyline(spec.ring_center, spec.ring_normal, world.ring_radius, world.ring_segments)


def find_rope_span(rope: np.ndarray) -> tuple[int, int] | None:
    """The rope's own loop (the knotting controller's rule, from the rope's shape) as a vertex span, or None."""
    from robots.knotting.actions import rope_crossing

    return rope_crossing(rope)


# ---------------------------------------------------------------- the recording
class Recording:
    """A finished run, validated and immutable. Build with :meth:`from_export`, :meth:`from_json`
    or :meth:`from_result`.

    Attributes:
        knot, identified, success, alexander, determinant: The run's request and result.
        times: Sample times [s] (M,), increasing.
        joint_names: Joint order of :attr:`q`.
        rows: The step log (:class:`StepRow`), in execution order.
        pending: Recipe steps never reached (a run that stopped early).
        control_dt: One control tick [s] (the tick step of the player).
        derived: What was not recorded but derived from the export (empty for panel runs).
        disturbance: The ring disturbance of the run, ``(kind, value)``; ``("none", 0.0)`` when undisturbed.
        tree: ``(depth, name)`` of every behaviour-tree node, in display order.
    """

    def __init__(self, data: dict) -> None:
        if not isinstance(data, dict):
            raise ValueError(f"export: expected a JSON object, got {type(data).__name__}")
        from robots.knotting import recipe

        if "format" in data:
            if data["format"] != KNOT_FORMAT:
                raise ValueError(f"export.format: {data['format']!r} is not {KNOT_FORMAT!r}")
            if data.get("version") not in KNOT_VERSIONS:
                raise ValueError(f"export.version: {data.get('version')!r} is not supported (expected one of "
                                 f"{', '.join(map(str, KNOT_VERSIONS))})")
        knot = _require(data, "knot", "export", str)
        try:
            self.recipe = recipe(knot)
        except ValueError as error:
            raise ValueError(f"export.knot: {error}") from None
        self.knot = self.recipe.knot
        self.identified = _require(data, "identified", "export", str)
        self.success = _require(data, "success", "export", bool)
        certainty = data.get("certainty")
        self.certainty = None if certainty is None else float(_array(certainty, "export.certainty", ()))
        if self.certainty is not None and not 0.0 <= self.certainty <= 1.0:
            raise ValueError("export.certainty: must lie in [0, 1]")
        self.physics = data.get("physics") if isinstance(data.get("physics"), dict) else None
        self.alexander = tuple(int(c) for c in _array(data.get("alexander", []), "export.alexander", (None,)))
        self.determinant = data.get("determinant")
        self.disturbance = self._disturbance(data.get("disturbance"))
        self.sim_time = float(_array(_require(data, "sim_time", "export"), "export.sim_time", ()))
        self.tree_text = data.get("tree", "") if isinstance(data.get("tree", ""), str) else ""
        self.rows = self._rows(_require(data, "steps", "export", list))
        jt = _require(data, "joint_trajectory", "export", dict)
        names = _require(jt, "joint_names", "export.joint_trajectory", list)
        if not names or not all(isinstance(n, str) for n in names) or len(set(names)) != len(names):
            raise ValueError("export.joint_trajectory.joint_names: expected unique joint names (strings)")
        self.joint_names = tuple(names)
        self.derived: tuple[str, ...] = ()
        block = data.get("timeline")
        if block is None:
            self._derive(data, jt)
        else:
            self._load_block(block)
        if len(self.times) < 1:
            raise ValueError("export: the run has no samples")
        if np.any(np.diff(self.times) < 0):
            raise ValueError("sample times must not decrease")
        self.duration = float(max(self.times[-1], self.sim_time, max((r.end for r in self.rows), default=0.0)))
        self.pending = self._pending()
        self.tree = self._tree(data.get("tree_nodes"))
        self._starts = np.array([r.start for r in self.rows]) if self.rows else np.zeros(0)
        self._json = json.dumps(data, separators=(",", ":")).encode()

    # ------------------------------------------------------------ constructors
    @classmethod
    def from_export(cls, data: dict) -> Recording:
        """Validate ``data`` (a knotting export dict, optionally with a ``"timeline"`` block)."""
        return cls(data)

    @classmethod
    def from_json(cls, content: bytes | str) -> Recording:
        """Parse and validate an exported file; ValueError says what is wrong with it."""
        try:
            data = json.loads(content)
        except (UnicodeDecodeError, json.JSONDecodeError) as error:
            raise ValueError(f"not valid JSON ({error})") from None
        return cls(data)

    @classmethod
    def from_result(cls, result, capture=None) -> Recording:
        """From a ``TieResult`` and, when given, the :class:`~.capture.Capture` attached to its run."""
        data = result.export()
        if capture is not None and len(capture):
            data["timeline"] = capture.block(final_statuses=result.status_log[-1] if result.status_log else None)
        return cls(data)

    # ------------------------------------------------------------ parsing
    @staticmethod
    def _disturbance(text) -> tuple[str, float]:
        """The ring disturbance the run had, ``(kind, value)``: ``("none", 0.0)`` when undisturbed."""
        if text is None or text == "none":
            return "none", 0.0
        from robots.knotting import Disturbance

        if not isinstance(text, str):
            raise ValueError(f"export.disturbance: expected a text such as 'wave-parallel:0.2', got {text!r}")
        try:
            disturbance = Disturbance.parse(text)
        except ValueError as error:
            raise ValueError(f"export.disturbance: {error}") from None
        return disturbance.kind, float(disturbance.value)

    def _tree(self, nodes) -> list[tuple[int, str]]:
        """``(depth, name)`` per tree node from the export's ``tree_nodes`` (flat when absent)."""
        if not isinstance(nodes, list):
            return [(0, n) for n in self.nodes]
        out = []
        for i, item in enumerate(nodes):
            ok = isinstance(item, list) and len(item) == 2 and isinstance(item[0], int) and isinstance(item[1], str)
            if not ok:
                raise ValueError(f"export.tree_nodes[{i}]: expected [depth, name]")
            out.append((item[0], item[1]))
        return out

    @staticmethod
    def _rows(steps: list) -> tuple[StepRow, ...]:
        rows = []
        for i, s in enumerate(steps):
            where = f"export.steps[{i}]"
            if not isinstance(s, dict):
                raise ValueError(f"{where}: expected an object")
            missing = [k for k in _STEP_KEYS if k not in s]
            if missing:
                raise ValueError(f"{where}: missing {', '.join(missing)}")
            start, end = (float(_array(s[k], f"{where}.{k}", ())) for k in ("start", "end"))
            if end < start:
                raise ValueError(f"{where}: ends ({end}) before it starts ({start})")
            step, action = str(s["step"]), str(s["action"])
            words = s.get("condition_text", s["condition"])
            target = s.get("target")
            if target not in (None, "ring", "rope"):
                raise ValueError(f"{where}.target: expected null, 'ring' or 'rope', got {target!r}")
            rows.append(StepRow(i, step, step_title(step, action), action, str(s["arm"]), start, end, str(words),
                                str(s["status"]), str(s["condition"]), target, s.get("end_of_rope")))
        return tuple(rows)

    def _load_block(self, block) -> None:
        where = "export.timeline"
        if not isinstance(block, dict) or block.get("format") != TIMELINE_FORMAT:
            raise ValueError(f"{where}: not a {TIMELINE_FORMAT} block")
        if block.get("version") not in (1, TIMELINE_VERSION):
            raise ValueError(f"{where}.version: {block.get('version')!r} is not supported "
                             f"(expected 1 or {TIMELINE_VERSION})")
        times = _array(_require(block, "time", where), f"{where}.time", (None,))
        m, j = len(times), len(self.joint_names)
        self.control_dt = float(_array(_require(block, "control_dt", where), f"{where}.control_dt", ()))
        if self.control_dt <= 0:
            raise ValueError(f"{where}.control_dt: must be positive")
        self.times = _frozen(times)
        self.q = _frozen(_array(_require(block, "q", where), f"{where}.q", (m, j)))
        self.base = _frozen(_array(_require(block, "base", where), f"{where}.base", (m, 3)))
        hands = _require(block, "hands", where, dict)
        self.hands = {s: _frozen(_array(_require(hands, s, f"{where}.hands"), f"{where}.hands.{s}", (m, 3)))
                      for s in SIDES}
        rope = _array(_require(block, "rope", where), f"{where}.rope", (m, None, 3))
        if rope.shape[1] < 2:
            raise ValueError(f"{where}.rope: a rope needs at least 2 vertices")
        self.rope = _frozen(rope)
        raw = _require(block, "ring", where, list)
        static = bool(raw) and isinstance(raw[0], list) and bool(raw[0]) and not isinstance(raw[0][0], list)
        ring = _array(raw, f"{where}.ring", (None, 3) if static else (m, None, 3))
        if ring.shape[-2] < 3:
            raise ValueError(f"{where}.ring: a loop needs at least 3 vertices")
        self.ring = _frozen(ring)
        v = rope.shape[1]
        held = _array(_require(block, "held", where), f"{where}.held", (m, 2), dtype=np.int64)
        fixed = _array(_require(block, "fixed", where), f"{where}.fixed", (m,), dtype=np.int64)
        for name, a in (("held", held), ("fixed", fixed)):
            if np.any((a < -1) | (a >= v)):
                raise ValueError(f"{where}.{name}: vertex indices must be -1 (none) or 0..{v - 1}")
        self.held, self.fixed = _frozen(held), _frozen(fixed)
        clamped = block.get("clamped")
        if clamped is None:  # version 1: the fixture's first vertex only
            self.clamped = tuple(() if f < 0 else (int(f),) for f in fixed)
        else:
            if not isinstance(clamped, list) or len(clamped) != m:
                raise ValueError(f"{where}.clamped: expected {m} lists of vertex indices")
            out = []
            for i, c in enumerate(clamped):
                c = _array(c, f"{where}.clamped[{i}]", (None,), dtype=np.int64) if c else np.zeros(0, np.int64)
                if np.any((c < 0) | (c >= v)):
                    raise ValueError(f"{where}.clamped[{i}]: vertex indices must lie in 0..{v - 1}")
                out.append(tuple(int(x) for x in c))
            self.clamped = tuple(out)
        targets = _require(block, "target", where, list)
        if len(targets) != m:
            raise ValueError(f"{where}.target: expected {m} entries, got {len(targets)}")
        kinds, spans = np.zeros(m, np.int8), np.full((m, 2), -1, np.int64)
        for i, t in enumerate(targets):
            if t is None:
                continue
            kind = t.get("kind") if isinstance(t, dict) else None
            if kind == "ring":
                kinds[i] = 1
            elif kind == "rope":
                span = _array(t.get("span"), f"{where}.target[{i}].span", (2,), dtype=np.int64)
                if not (0 <= span[0] and span[0] + 2 <= span[1] < v):
                    raise ValueError(f"{where}.target[{i}].span: {span.tolist()} is not a loop of the rope")
                kinds[i], spans[i] = 2, span
            else:
                raise ValueError(f"{where}.target[{i}]: expected null or kind 'ring' / 'rope'")
        self.target_kinds, self.target_spans = _frozen(kinds), _frozen(spans)
        nodes = _require(block, "nodes", where, list)
        codes = _require(block, "statuses", where, list)
        if not all(isinstance(n, str) for n in nodes):
            raise ValueError(f"{where}.nodes: expected node names (strings)")
        if len(codes) != m:
            raise ValueError(f"{where}.statuses: expected {m} entries, got {len(codes)}")
        for i, c in enumerate(codes):
            if not isinstance(c, str) or len(c) != len(nodes) or set(c) - set(STATUS_NAMES):
                raise ValueError(f"{where}.statuses[{i}]: expected {len(nodes)} status letters from "
                                 f"{''.join(STATUS_NAMES)}")
        self.nodes = tuple(nodes)
        self._codes = tuple(codes)

    def _derive(self, data: dict, jt: dict) -> None:
        """Per-sample state from a plain knotting export (no ``"timeline"`` block)."""
        times = _array(_require(jt, "time", "export.joint_trajectory"), "export.joint_trajectory.time", (None,))
        m, j = len(times), len(self.joint_names)
        if m == 0:
            raise ValueError("export.joint_trajectory.time: the run has no samples")
        if times[0] < 0 or np.any(np.diff(times) <= 0):
            raise ValueError("export.joint_trajectory.time: sample times must start at 0 s or later and increase "
                             "strictly (two samples share a time, or time runs backwards)")
        self.times = _frozen(times)
        layout = data.get("layout") if isinstance(data.get("layout"), dict) else {}
        self.control_dt = float(layout.get("control_dt", 0.02))
        self.q = _frozen(_array(_require(jt, "angles", "export.joint_trajectory"),
                                "export.joint_trajectory.angles", (m, j)))
        bp = _require(data, "base_path", "export", dict)
        self.base = _frozen(_array(_require(bp, "pose", "export.base_path"), "export.base_path.pose", (m, 3)))
        hp = _require(data, "hand_paths", "export", dict)
        self.hands = {s: _frozen(_array(_require(hp, s, "export.hand_paths"), f"export.hand_paths.{s}", (m, 3)))
                      for s in SIDES}
        final = _array(_require(data, "rope_final", "export"), "export.rope_final", (None, 3))
        v = len(final)
        if v < 2:
            raise ValueError("export.rope_final: a rope needs at least 2 vertices")
        rs = _require(data, "rope_states", "export", dict)
        dt = float(_array(_require(rs, "dt", "export.rope_states"), "export.rope_states.dt", ()))
        if dt <= 0:
            raise ValueError("export.rope_states.dt: must be positive")
        states = _require(rs, "vertices", "export.rope_states", list)
        states = _array(states, "export.rope_states.vertices", (None, v, 3)) if states else np.zeros((0, v, 3))
        t_rope = np.r_[dt * np.arange(1, len(states) + 1), max(self.sim_time, times[-1])]
        self.rope = _frozen(_interp_rows(t_rope, np.concatenate([states, final[None]]), times))
        self.ring = _frozen(default_ring())
        derived = [f"rope interpolated from samples every {dt:g} s", "ring assumed undisturbed",
                   "grasps and the fixture from the export's events"]
        # statuses: sample k of the export at k * (joint sample spacing) [s]
        statuses = _require(data, "statuses", "export", list)
        for i, s in enumerate(statuses):
            if not isinstance(s, dict) or not all(isinstance(v_, str) and v_ in STATUS_CODES for v_ in s.values()):
                raise ValueError(f"export.statuses[{i}]: expected node name -> one of {', '.join(STATUS_CODES)}")
        nodes = list(dict.fromkeys(n for s in statuses for n in s))
        self.nodes = tuple(nodes)
        spacing = float(times[1] - times[0]) if m > 1 else float(times[0]) or 1.0
        picked = []
        for t in times:
            k = min(int(round(t / spacing)), len(statuses) - 1) if statuses else -1
            picked.append(statuses[k] if k >= 0 else {})
        self._codes = tuple("".join(STATUS_CODES[p.get(n, "INVALID")] for n in nodes) for p in picked)
        # targets: the insertion step running at each sample (its typed target), the rope's loop from its shape
        kinds, spans = np.zeros(m, np.int8), np.full((m, 2), -1, np.int64)
        last = None
        for i, t in enumerate(times):
            row = next((r for r in self.rows if r.action == "insertion" and r.start - 1e-9 <= t < r.end - 1e-9), None)
            if row is None:
                last = None
            elif row.target == "ring":
                kinds[i] = 1
            elif row.target == "rope":
                span = find_rope_span(self.rope[i]) or last
                if span is not None:
                    kinds[i], spans[i], last = 2, span, span
        self.target_kinds, self.target_spans = _frozen(kinds), _frozen(spans)
        held, fixed, clamped = self._derive_grasps(data, v)
        self.held, self.fixed, self.clamped = _frozen(held), _frozen(fixed), clamped
        self.derived = tuple(derived)

    def _derive_grasps(self, data: dict, v: int) -> tuple[np.ndarray, np.ndarray, tuple]:
        """Held vertex per hand and sample (-1 = open) and the fixture's vertices, from the export's typed grasp,
        release and fixture events."""
        m = len(self.times)
        events = []  # (time, order, side, vertex | None)
        for key, order in (("releases", 0), ("grasps", 1)):
            records = _require(data, key, "export", list)
            for i, e in enumerate(records):
                where = f"export.{key}[{i}]"
                if not isinstance(e, dict) or e.get("side") not in SIDES:
                    raise ValueError(f"{where}: expected an object with side 'left' or 'right'")
                t = float(_array(_require(e, "time", where), f"{where}.time", ()))
                vertex = int(_array(_require(e, "vertex", where), f"{where}.vertex", (), dtype=np.int64))
                if not 0 <= vertex < v:
                    raise ValueError(f"{where}.vertex: must lie in 0..{v - 1}")
                events.append((t, order, e["side"], None if key == "releases" else vertex))
        events.sort(key=lambda e: (e[0], e[1]))
        held = np.full((m, 2), -1, np.int64)
        state = {s: -1 for s in SIDES}
        k = 0
        for j, t in enumerate(self.times):
            while k < len(events) and events[k][0] <= t + 1e-6:
                _, _, side, vertex = events[k]
                state[side] = -1 if vertex is None else vertex
                k += 1
            held[j] = (state["left"], state["right"])
        fixture = _require(data, "fixture", "export", list)
        changes = []
        for i, e in enumerate(fixture):
            where = f"export.fixture[{i}]"
            t = float(_array(_require(e, "time", where), f"{where}.time", ()))
            verts = _array(_require(e, "vertices", where), f"{where}.vertices", (None,), dtype=np.int64) \
                if e.get("vertices") else np.zeros(0, np.int64)
            if np.any((verts < 0) | (verts >= v)):
                raise ValueError(f"{where}.vertices: must lie in 0..{v - 1}")
            changes.append((t, tuple(int(x) for x in verts)))
        changes.sort()
        clamped, now, k = [], (), 0
        for t in self.times:
            while k < len(changes) and changes[k][0] <= t + 1e-6:
                now = changes[k][1]
                k += 1
            clamped.append(now)
        fixed = np.array([c[0] if c else -1 for c in clamped], np.int64)
        return held, fixed, tuple(clamped)

    def _pending(self) -> tuple[str, ...]:
        """Recipe steps after the furthest one reached (nothing when the tree finished)."""
        plan = [str(s) for s in self.recipe.steps if s != 1]
        pointer, previous = -1, None
        for row in self.rows:
            base = row.step.split("#")[0].split(".")[0]
            new = base != previous or row.step == "6.1"
            previous = base
            if not new:
                continue
            for k in range(pointer + 1, len(plan)):
                if plan[k] == base:
                    pointer = k
                    break
        last = self.rows[-1] if self.rows else None
        finished = last is not None and last.status == "SUCCESS" and pointer == len(plan) - 1
        return () if finished else tuple(plan[pointer + 1:])

    # ------------------------------------------------------------ queries
    def __len__(self) -> int:
        return len(self.times)

    @property
    def certainty_text(self) -> str:
        return "" if self.certainty is None else f"certainty {self.certainty:.2f}"

    @property
    def identity_text(self) -> str:
        """The result badge: ``"3_1 trefoil: verified (certainty 0.98)"`` or a clear failure message."""
        asked = knot_label(self.knot)
        cert = f" ({self.certainty_text})" if self.certainty is not None else ""
        if self.success:
            return f"{asked}: verified{cert}"
        failed = [r for r in self.rows if r.status == "FAILURE" and r.step != "6.1"]
        why = f"; step {failed[-1].label} failed ({failed[-1].condition})" if failed else ""
        if self.pending:
            why += f"; steps {' '.join(self.pending)} never ran"
        return (f"{asked}: NOT tied: the rope is {knot_label(self.identified)}{cert} (Alexander "
                f"{list(self.alexander)}, determinant {self.determinant}){why}")

    def sample_index(self, t: float) -> int:
        return int(np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 1))

    def statuses(self, sample: int) -> dict[str, str]:
        return {n: STATUS_NAMES[c] for n, c in zip(self.nodes, self._codes[sample])}

    def status_key(self, sample: int) -> str:
        """A compact key of the statuses at ``sample`` (equal keys: equal statuses)."""
        return self._codes[sample]

    def step_at(self, t: float) -> int | None:
        """Index of the step running at ``t``: the latest started; of equal starts the one that lasts."""
        if not self.rows:
            return None
        last = int(np.searchsorted(self._starts, t + 1e-9, side="right")) - 1
        if last < 0:
            return None
        start = self.rows[last].start
        same = [r for r in self.rows[: last + 1] if abs(r.start - start) < 1e-9]
        lasting = [r for r in same if r.end > t + 1e-9 and r.duration > 0]
        return (lasting[-1] if lasting else self.rows[last]).index

    def step_times(self) -> np.ndarray:
        """Start times [s] of the steps that take time (knot-step navigation), increasing, unique."""
        starts = [r.start for r in self.rows if r.duration > 0]
        return np.unique(np.round(np.array(starts + [0.0]), 9))

    def clamp(self, t: float) -> float:
        return float(min(max(float(t), 0.0), self.duration))

    def state_at(self, t: float) -> TimelineState:
        """The scene at time ``t`` [s] (clamped): see the module docs. No physics."""
        t = self.clamp(t)
        times = self.times
        i = self.sample_index(t)
        if i + 1 < len(times) and times[i + 1] > times[i] and t > times[i]:
            f = min(1.0, (t - times[i]) / (times[i + 1] - times[i]))
        else:
            f = 0.0
        k = i + 1 if f > 0 else i

        def lerp(a: np.ndarray) -> np.ndarray:
            return a[i] if f == 0 else a[i] + f * (a[k] - a[i])

        base = self.base[i].copy()
        if f:
            d = self.base[k] - self.base[i]
            d[2] = math.remainder(d[2], math.tau)
            base = base + f * d
        rope = lerp(self.rope)
        ring = self.ring if self.ring.ndim == 2 else lerp(self.ring)
        kind = {0: None, 1: "ring", 2: "rope"}[int(self.target_kinds[i])]
        target = None
        if kind == "ring":
            target = ring
        elif kind == "rope":
            a, b = self.target_spans[i]
            target = rope[a:b + 1]
        held = {s: (None if self.held[i, n] < 0 else int(self.held[i, n])) for n, s in enumerate(SIDES)}
        fixed = None if self.fixed[i] < 0 else int(self.fixed[i])
        return TimelineState(t, i, lerp(self.q), (float(base[0]), float(base[1]), float(base[2])),
                             {s: lerp(self.hands[s]) for s in SIDES}, rope, ring, held, fixed, kind, target,
                             self.step_at(t), self.statuses(i), self.clamped[i])

    def hand_path(self, side: str, start: float, end: float) -> np.ndarray:
        """The ``side`` hand's recorded positions with ``start <= time <= end`` (K, 3)."""
        lo = int(np.searchsorted(self.times, start - 1e-9, side="left"))
        hi = int(np.searchsorted(self.times, end + 1e-9, side="right"))
        return self.hands[side][lo:hi]

    # ------------------------------------------------------------ export
    def to_json(self) -> bytes:
        """The run as exported (the knotting export plus the timeline block): replays identically."""
        return self._json

    def to_export(self) -> dict:
        return json.loads(self._json)

    def steps_csv(self) -> str:
        """Per-step summary: step, name, action, arm, start, end, duration [s], switching condition, status."""
        import csv
        import io

        out = io.StringIO()
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow(["index", "step", "name", "action", "arm", "start_s", "end_s", "duration_s",
                         "switching_condition", "status"])
        for r in self.rows:
            writer.writerow([r.index, r.step, r.title, r.action, r.arm, f"{r.start:.3f}", f"{r.end:.3f}",
                             f"{r.duration:.3f}", r.condition, r.status])
        for step in self.pending:
            writer.writerow(["", step, step_title(step), "", "", "", "", "", "not reached", "NOT_RUN"])
        return out.getvalue()
