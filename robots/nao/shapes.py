"""Visual shapes of our NAO: rounded white shells and grey joints made with trimesh.

Every part is a convex hull of spheres (a smooth rounded solid that costs few
triangles) or an ellipsoid, expressed in its link frame at the zero pose (all
link frames share the torso's orientation). Only the left side is modelled;
the right side is its mirror image in the x-z plane. Sizes follow the
published outline of NAO H25 [m].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

WHITE = "nao_white"
GREY = "nao_grey"
DARK = "nao_dark"
# material -> RGBA
MATERIALS: dict[str, tuple[float, float, float, float]] = {
    WHITE: (0.94, 0.94, 0.92, 1.0),
    GREY: (0.46, 0.48, 0.52, 1.0),
    DARK: (0.12, 0.12, 0.14, 1.0),
}


@dataclass(frozen=True)
class Part:
    """One visual element of a link: a mesh with one material."""

    name: str
    material: str
    mesh: trimesh.Trimesh


def rounded_hull(centres, radii, subdivisions: int = 2) -> trimesh.Trimesh:
    """Convex hull of spheres at ``centres`` [m] with ``radii`` [m]."""
    centres = np.atleast_2d(np.asarray(centres, dtype=float))
    radii = np.broadcast_to(np.asarray(radii, dtype=float), (len(centres),))
    unit = trimesh.creation.icosphere(subdivisions=subdivisions).vertices
    points = np.concatenate([c + r * unit for c, r in zip(centres, radii)])
    return trimesh.convex.convex_hull(points)


def ellipsoid(centre, radii, subdivisions: int = 2) -> trimesh.Trimesh:
    """Ellipsoid with semi-axes ``radii`` [m] along x, y, z, centred at ``centre`` [m]."""
    mesh = trimesh.creation.icosphere(subdivisions=subdivisions)
    mesh.apply_scale(radii)
    mesh.apply_translation(centre)
    return mesh


def disc_y(centre, radius: float, thickness: float) -> trimesh.Trimesh:
    """Cylinder of ``radius`` [m] and ``thickness`` [m] whose axis is y."""
    mesh = trimesh.creation.cylinder(radius=radius, height=thickness, sections=32)
    mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (1, 0, 0)))
    mesh.apply_translation(centre)
    return mesh


def mirrored(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Mirror image of ``mesh`` in the x-z plane, with outward-facing triangles."""
    vertices = mesh.vertices * np.array([1.0, -1.0, 1.0])
    return trimesh.Trimesh(vertices=vertices, faces=mesh.faces[:, ::-1], process=True)


def _pair(y: float, *corners) -> list[tuple[float, float, float]]:
    """Points (x, +-y, z) for each (x, z) in ``corners``."""
    return [(x, s * y, z) for x, z in corners for s in (1.0, -1.0)]


def _trunk_parts() -> dict[str, list[Part]]:
    torso = rounded_hull(
        _pair(0.05, (0.025, 0.105), (-0.035, 0.105)) + _pair(0.04, (0.02, -0.02), (-0.035, -0.02)),
        0.02,
    )
    chest = ellipsoid((0.041, 0.0, 0.06), (0.008, 0.03, 0.026))
    pelvis = rounded_hull(
        _pair(0.045, (0.005, -0.07), (-0.03, -0.07)) + _pair(0.03, (0.0, -0.035), (-0.03, -0.035)), 0.018
    )
    neck = trimesh.creation.cylinder(radius=0.017, height=0.03, sections=24)
    head = ellipsoid((0.0, 0.0, 0.055), (0.06, 0.06, 0.058), subdivisions=3)
    face = ellipsoid((0.018, 0.0, 0.05), (0.047, 0.05, 0.035), subdivisions=3)
    eyes = trimesh.util.concatenate([ellipsoid((0.052, s * 0.03, 0.06), (0.006, 0.012, 0.012)) for s in (1, -1)])
    ears = trimesh.util.concatenate([disc_y((-0.005, s * 0.058, 0.05), 0.028, 0.014) for s in (1, -1)])
    return {
        "torso": [
            Part("torso_shell", WHITE, torso),
            Part("torso_chest", GREY, chest),
            Part("torso_pelvis", GREY, pelvis),
        ],
        "Neck": [Part("neck", GREY, neck)],
        "Head": [
            Part("head_shell", WHITE, head),
            Part("head_face", GREY, face),
            Part("head_eyes", DARK, eyes),
            Part("head_ears", GREY, ears),
        ],
    }


def _left_limb_parts() -> dict[str, list[Part]]:
    """Parts of the left arm and leg, keyed by left link name."""
    fingers = trimesh.util.concatenate(
        [rounded_hull([(0.003, y, 0.0), (0.03, y, -0.002)], [0.0075, 0.0065], subdivisions=1) for y in (0.011, -0.011)]
    )
    foot = rounded_hull(
        [(x, y, -0.035) for x in (-0.047, 0.097) for y in (-0.031, 0.041)], 0.007, subdivisions=1
    )
    sole = rounded_hull(
        [(x, y, -0.0421) for x in (-0.05, 0.1) for y in (-0.034, 0.044)], 0.003, subdivisions=1
    )
    palm = rounded_hull(
        [(x, y, z) for x in (0.005, 0.035) for y in (0.012, -0.012) for z in (-0.008, 0.004)], 0.012, subdivisions=1
    )
    # The thumb sits under the palm on the inner (-y) side, opposite the fingers.
    thumb = rounded_hull([(0.022, -0.012, -0.018), (0.05, -0.012, -0.028)], [0.0085, 0.007], subdivisions=1)
    return {
        "LShoulder": [Part("l_shoulder", GREY, ellipsoid((0, 0, 0), (0.025, 0.021, 0.025)))],
        "LBicep": [Part("l_bicep", WHITE, rounded_hull([(0.015, 0.005, 0.0), (0.085, 0.015, 0.0)], [0.024, 0.021]))],
        "LElbow": [Part("l_elbow", GREY, ellipsoid((0, 0, 0), (0.019, 0.019, 0.019)))],
        "LForeArm": [Part("l_forearm", WHITE, rounded_hull([(0.01, 0.0, 0.0), (0.045, 0.0, 0.0)], [0.02, 0.021]))],
        "l_wrist": [
            Part("l_palm", WHITE, palm),
            Part("l_thumb", GREY, thumb),
        ],
        "l_fingers": [Part("l_finger_pair", GREY, fingers)],
        "LPelvis": [Part("l_pelvis", GREY, ellipsoid((0, 0, 0), (0.02, 0.02, 0.02)))],
        "LThigh": [Part("l_thigh", WHITE, rounded_hull([(0.005, 0.0, -0.012), (0.0, 0.0, -0.085)], [0.035, 0.03]))],
        "LTibia": [
            Part("l_tibia", WHITE, rounded_hull([(0.005, 0.0, -0.012), (-0.003, 0.0, -0.09)], [0.03, 0.026])),
            Part("l_knee", GREY, ellipsoid((0.028, 0.0, 0.0), (0.012, 0.022, 0.018))),
        ],
        "LAnklePitch": [Part("l_ankle_joint", GREY, ellipsoid((0, 0, 0), (0.022, 0.02, 0.02)))],
        "l_ankle": [
            Part("l_foot", WHITE, foot),
            Part("l_instep", WHITE, rounded_hull([(-0.025, 0.005, -0.02), (0.045, 0.005, -0.027)], [0.022, 0.014])),
            Part("l_sole_plate", GREY, sole),
        ],
    }


def _right_name(name: str) -> str:
    """Right-side counterpart of a left link or part name (LBicep -> RBicep, l_palm -> r_palm)."""
    return "R" + name[1:] if name.startswith("L") else "r" + name[1:]


def nao_parts() -> dict[str, list[Part]]:
    """Every visual part of the robot, keyed by link name."""
    parts = _trunk_parts()
    for link, left in _left_limb_parts().items():
        parts[link] = left
        parts[_right_name(link)] = [Part(_right_name(p.name), p.material, mirrored(p.mesh)) for p in left]
    return parts
