"""Export of insertions (JSON, CSV) and export/import of loops (JSON).

Trajectory JSON (``format: "knotfield.trajectory"``, :data:`TRAJECTORY_SCHEMA`)::

    {
      "format": "knotfield.trajectory", "version": 1,
      "units": {"time": "s", "position": "m", "angle": "rad", "hand": "open fraction",
                "field": "T", "gamma": "m", "alpha": "1", "beta": "1", "speed": "m/s"},
      "frame": {"name": "world", "origin": "...", "axes": {"x": "...", "y": "...", "z": "..."},
                "robot_base": {"x": 0.0, "y": 0.0, "yaw": 0.0}, "torso": [x, y, z]},
      "timing": {"speed_fraction": 0.25, "max_hand_speed": 0.1, "rule": "..."},
      "parameters": {"alpha": 1.0, "beta": 1.0, "gamma": 0.005, "max_steps": 400,
                     "current": "forward", "arm": "right", "stopping": "robust"},
      "loop": {"n": 64, "control_points": [[x, y, z], ...], "vertices": [[x, y, z], ...]},
      "arms": [{
        "side": "right", "current_sign": 1,
        "passed_through": true, "linking_number": 1, "stop_reason": "field_peak", "steps": 26,
        "crossing_point": [x, y, z] | null, "crossing_distance": 0.044 | null,
        "all_reached": true,
        "joint_names": ["HeadYaw", ...], "joint_units": ["rad", ..., "open fraction", ...],
        "start_q": [0.1, ...],
        "samples": [{"t": 0.02, "hand": [x, y, z], "B": 1.2e-06,
                     "reached": true, "q": [0.1, ...]}, ...]
      }]
    }

Every position is in the world frame named in ``frame``: origin on the floor
below the robot's torso when its walking base stands at x = y = 0, x forward
(the way the robot faces at yaw 0), y to its left, z up [m]; ``robot_base``
says where the robot stands. ``t`` [s] counts from ``start_q`` (the insertion
start pose, t = 0): each step lasts as long as the slowest joint needs at
``timing.speed_fraction`` of its velocity limit, and at least as long as the
hand needs at ``timing.max_hand_speed`` [m/s], so the file can be sent to a
real NAO as it is (move it to ``start_q`` first). ``B`` is |B| of the virtual
loop current (1 A) at the hand [T]; ``q`` holds one value per name in
``joint_names``, in the unit of ``joint_units`` (angles [rad]; LHand and
RHand are opening fractions, 0 closed to 1 open); ``crossing_distance`` is the
distance from the loop's centroid to where the path passed through it [m];
``reached`` says whether IK reached that path point.

Trajectory CSV: one row per time stamp (per arm), columns
``arm, t_s, hand_x_m, hand_y_m, hand_z_m, B_T, reached, <joint>_rad...``
(``LHand_open_fraction`` and ``RHand_open_fraction`` for the hands), same frame and timing.

Loop JSON (``format: "knotfield.loop"``, :data:`LOOP_SCHEMA`)::

    {"format": "knotfield.loop", "version": 1, "units": "m", "n": 64,
     "control_points": [[x, y, z], ...]}

An upload may also be a bare list of ``[x, y, z]`` points. It is rejected
(:func:`parse_loop`, ValueError saying why) when it is over
:data:`MAX_UPLOAD_BYTES`, not UTF-8 JSON, of the wrong shape, or holds NaN,
duplicate or fewer than 3 points.
"""

from __future__ import annotations

import csv
import io
import json
import math

import numpy as np

from .state import MAX_CONTROL_POINTS, NUMBERS, validate_points

N_RANGE = (NUMBERS["n"].low, NUMBERS["n"].high)
HAND_JOINTS = ("LHand", "RHand")  # opening fractions, not angles

MAX_UPLOAD_BYTES = 1_000_000

_POINT = {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}
_NULLABLE_POINT = {"oneOf": [_POINT, {"type": "null"}]}

TRAJECTORY_SCHEMA: dict = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "knotfield trajectory",
    "type": "object",
    "required": ["format", "version", "units", "frame", "timing", "parameters", "loop", "arms"],
    "properties": {
        "format": {"const": "knotfield.trajectory"},
        "version": {"const": 1},
        "units": {
            "type": "object",
            "required": ["time", "position", "angle", "hand", "field", "gamma", "speed"],
            "properties": {
                "time": {"const": "s"}, "position": {"const": "m"}, "angle": {"const": "rad"},
                "hand": {"const": "open fraction"}, "field": {"const": "T"}, "gamma": {"const": "m"},
                "speed": {"const": "m/s"},
            },
        },
        "frame": {
            "type": "object",
            "required": ["name", "origin", "axes", "robot_base", "torso"],
            "properties": {
                "name": {"const": "world"},
                "origin": {"type": "string"},
                "axes": {"type": "object", "required": ["x", "y", "z"]},
                "robot_base": {"type": "object", "required": ["x", "y", "yaw"]},
                "torso": _POINT,
            },
        },
        "timing": {
            "type": "object",
            "required": ["speed_fraction", "max_hand_speed", "rule"],
            "properties": {
                "speed_fraction": {"type": "number", "exclusiveMinimum": 0, "maximum": 1},
                "max_hand_speed": {"type": "number", "exclusiveMinimum": 0},
                "rule": {"type": "string"},
            },
        },
        "parameters": {
            "type": "object",
            "required": ["alpha", "beta", "gamma", "max_steps", "current", "arm", "stopping"],
            "properties": {
                "alpha": {"type": "number", "exclusiveMinimum": 0},
                "beta": {"type": "number", "exclusiveMinimum": 0},
                "gamma": {"type": "number", "exclusiveMinimum": 0},
                "max_steps": {"type": "integer", "minimum": 1},
                "current": {"enum": ["forward", "reversed"]},
                "arm": {"enum": ["right", "left", "both"]},
                "stopping": {"enum": ["paper", "robust"]},
            },
        },
        "loop": {
            "type": "object",
            "required": ["n", "control_points", "vertices"],
            "properties": {
                "n": {"type": "integer", "minimum": 3},
                "control_points": {"type": "array", "items": _POINT, "minItems": 3},
                "vertices": {"type": "array", "items": _POINT, "minItems": 3},
            },
        },
        "arms": {
            "type": "array",
            "minItems": 1,
            "items": {
                "type": "object",
                "required": ["side", "current_sign", "passed_through", "linking_number", "stop_reason", "steps",
                             "crossing_point", "crossing_distance", "all_reached", "joint_names", "joint_units",
                             "start_q", "samples"],
                "properties": {
                    "side": {"enum": ["left", "right"]},
                    "current_sign": {"enum": [1, -1]},
                    "passed_through": {"type": "boolean"},
                    "linking_number": {"type": "integer"},
                    "stop_reason": {"enum": ["field_peak", "max_steps", "wire", "zero_field"]},
                    "steps": {"type": "integer", "minimum": 0},
                    "crossing_point": _NULLABLE_POINT,
                    "crossing_distance": {"type": ["number", "null"], "minimum": 0},
                    "all_reached": {"type": "boolean"},
                    "joint_names": {"type": "array", "items": {"type": "string"}, "minItems": 1},
                    "joint_units": {"type": "array", "items": {"enum": ["rad", "open fraction"]}, "minItems": 1},
                    "start_q": {"type": "array", "items": {"type": "number"}},
                    "samples": {
                        "type": "array",
                        "minItems": 1,
                        "items": {
                            "type": "object",
                            "required": ["t", "hand", "B", "reached", "q"],
                            "properties": {
                                "t": {"type": "number", "minimum": 0},
                                "hand": _POINT,
                                "B": {"type": "number", "minimum": 0},
                                "reached": {"type": "boolean"},
                                "q": {"type": "array", "items": {"type": "number"}},
                            },
                        },
                    },
                },
            },
        },
    },
}
"""JSON Schema (draft 2020-12) of an exported trajectory; see the module docs."""

LOOP_SCHEMA: dict = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "knotfield loop",
    "type": "object",
    "required": ["format", "control_points"],
    "properties": {
        "format": {"const": "knotfield.loop"},
        "version": {"const": 1},
        "units": {"const": "m"},
        "n": {"type": "integer", "minimum": N_RANGE[0], "maximum": N_RANGE[1]},
        "control_points": {"type": "array", "items": _POINT, "minItems": 3, "maxItems": MAX_CONTROL_POINTS},
    },
}
"""JSON Schema of an exported loop; see the module docs."""


def world_frame(robot) -> dict:
    """The ``frame`` block: the world frame every position is in, and where the robot stands."""
    base = robot.base_pose
    return {
        "name": "world",
        "origin": "on the floor (the soles' plane) below the robot's torso when its walking base is at x = y = 0",
        "axes": {"x": "forward: the way the robot faces at yaw 0", "y": "to the robot's left", "z": "up"},
        "robot_base": {"x": float(base.x), "y": float(base.y), "yaw": float(base.yaw)},
        "torso": _floats(robot.torso_pose()[:3, 3]),
    }


def trajectory_document(snapshot, solution, robot) -> dict:
    """The trajectory JSON document (a dict) of ``solution`` computed from ``snapshot`` for ``robot``."""
    arms = []
    for plan in solution.plans:
        trajectory = plan.trajectory
        ins = plan.insertion
        q = np.asarray(trajectory.positions)
        samples = [
            {
                "t": float(trajectory.times[i]),
                "hand": _floats(ins.path[i]),
                "B": float(ins.field_magnitude[i]),
                "reached": bool(plan.reached[i]),
                "q": _floats(q[i]),
            }
            for i in range(len(ins.path))
        ]
        arms.append({
            "side": plan.side,
            "current_sign": 1 if plan.sign > 0 else -1,
            "passed_through": bool(ins.passed_through),
            "linking_number": int(ins.linking_number),
            "stop_reason": ins.stop_reason.value,
            "steps": int(ins.steps),
            "crossing_point": None if ins.crossing_point is None else _floats(ins.crossing_point),
            "crossing_distance": plan.crossing_distance,
            "all_reached": bool(np.all(plan.reached)),
            "joint_names": list(trajectory.joint_names),
            "joint_units": ["open fraction" if name in HAND_JOINTS else "rad" for name in trajectory.joint_names],
            "start_q": _floats(solution.start_q),
            "samples": samples,
        })
    return {
        "format": "knotfield.trajectory",
        "version": 1,
        "units": {"time": "s", "position": "m", "angle": "rad", "hand": "open fraction", "field": "T",
                  "gamma": "m", "alpha": "1", "beta": "1", "speed": "m/s"},
        "frame": world_frame(robot),
        "timing": {
            "speed_fraction": snapshot.speed_fraction, "max_hand_speed": snapshot.hand_speed,
            "rule": "each step lasts as long as the slowest joint needs at speed_fraction of its velocity limit, "
                    "and the hand moves at most max_hand_speed [m/s]; t = 0 is start_q",
        },
        "parameters": {
            "alpha": snapshot.alpha, "beta": snapshot.beta, "gamma": snapshot.gamma,
            "max_steps": snapshot.max_steps, "current": snapshot.current, "arm": snapshot.arm,
            "stopping": "robust",
        },
        "loop": {
            "n": solution.loop.n,
            "control_points": [_floats(p) for p in snapshot.control_points],
            "vertices": [_floats(v) for v in solution.loop.vertices],
        },
        "arms": arms,
    }


def trajectory_json(snapshot, solution, robot) -> bytes:
    return json.dumps(trajectory_document(snapshot, solution, robot), indent=1, allow_nan=False).encode()


def trajectory_csv(snapshot, solution, robot) -> bytes:
    """One row per time stamp and arm; the joint columns are the union over the arms."""
    document = trajectory_document(snapshot, solution, robot)
    joints: list[str] = []
    for arm in document["arms"]:
        joints += [name for name in arm["joint_names"] if name not in joints]
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["arm", "t_s", "hand_x_m", "hand_y_m", "hand_z_m", "B_T", "reached"]
                    + [f"{name}_open_fraction" if name in HAND_JOINTS else f"{name}_rad" for name in joints])
    for arm in document["arms"]:
        column = {name: i for i, name in enumerate(arm["joint_names"])}
        for s in arm["samples"]:
            angles = [repr(s["q"][column[name]]) if name in column else "" for name in joints]
            writer.writerow([arm["side"], repr(s["t"]), *map(repr, s["hand"]), repr(s["B"]),
                             int(s["reached"]), *angles])
    return out.getvalue().encode()


def loop_json(control_points: np.ndarray, n: int) -> bytes:
    document = {"format": "knotfield.loop", "version": 1, "units": "m", "n": int(n),
                "control_points": [_floats(p) for p in control_points]}
    return json.dumps(document, indent=1, allow_nan=False).encode()


def parse_loop(content: bytes) -> tuple[np.ndarray, int | None]:
    """Control points (k, 3) [m] and resolution n (or None) from an uploaded loop file.

    Raises:
        ValueError: with a message fit for the user, when the file is too
            large, not JSON, of the wrong shape, or its points are NaN,
            duplicate, too few or do not make a loop.
    """
    if len(content) > MAX_UPLOAD_BYTES:
        raise ValueError(f"the file is {len(content):,} bytes; the limit is {MAX_UPLOAD_BYTES:,} bytes (1 MB)")
    try:
        document = json.loads(content.decode("utf-8"), parse_constant=_reject_constant)
    except UnicodeDecodeError:
        raise ValueError("the file is not UTF-8 text (expected a JSON loop file)") from None
    except json.JSONDecodeError as error:
        raise ValueError(f"the file is not valid JSON: {error.msg} at line {error.lineno}") from None
    except RecursionError:
        raise ValueError("the file is nested too deeply to be a loop file") from None
    n = None
    if isinstance(document, dict):
        if document.get("format", "knotfield.loop") != "knotfield.loop":
            raise ValueError(f"format is {document.get('format')!r}, expected 'knotfield.loop'")
        if "control_points" not in document:
            raise ValueError("the JSON object has no 'control_points' list")
        points = document["control_points"]
        if "n" in document:
            n = document["n"]
            whole = _is_number(n) and float(n).is_integer()  # 64 and 64.0 alike: JSON does not tell them apart
            if not whole or not N_RANGE[0] <= n <= N_RANGE[1]:
                raise ValueError(f"n must be a whole number in {N_RANGE[0]}..{N_RANGE[1]}, got {n!r}")
            n = int(n)
    elif isinstance(document, list):
        points = document
    else:
        raise ValueError("expected a JSON object with 'control_points' or a list of [x, y, z] points")
    if not isinstance(points, list) or not all(
        isinstance(p, list) and len(p) == 3 and all(_is_number(c) for c in p) for p in points
    ):
        raise ValueError("control_points must be a list of [x, y, z] number triples")
    return validate_points(points), n


def _reject_constant(name: str):
    raise ValueError(f"the file contains {name}: every coordinate must be a finite number")


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _floats(values) -> list[float]:
    return [float(v) for v in values]
