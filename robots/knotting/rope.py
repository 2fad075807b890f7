"""The MuJoCo world: a flexcomp rope, the anchoring ring, NAO's two hands and a fixture.

- Rope: a 1-D ``<flexcomp dim="1">`` elastic rod (MuJoCo 4; needs
  ``integrator="discrete"``) with edge equality constraints and self-collision.
  Vertex 0 is the end R0, the last vertex the end Rf.
- Ring (anchoring entity): ``ring_segments`` capsules, each its own mocap body,
  so the ring can move and deform (the paper's disturbances) every tick.
- Hands: two mocap bodies, placed every tick from the arm's forward
  kinematics by the controller. Each carries a small collision sphere behind
  its grip point (toward the wrist) so the rope cannot pass through the hand.
- Grasp: a ``connect`` equality between a hand and a rope vertex, one per
  (hand, vertex) pair, switched on and off with ``data.eq_active``.
- Fixture: a mocap body that can be connected the same way to any set of
  vertices (:meth:`RopeWorld.clamp`, each anchored at its current offset); it
  stands in for the person holding the rope's crossing point (paper, NAO
  trefoil). It is used only from step 7 on (see :mod:`.tree`).
- Contacts: the rope's own contacts (and the ring's and hands') use a stiff
  ``solref`` (time constant 2 physics steps) with ``solimp`` 0.95..0.99 and a
  4 mm margin, so capsules stay about a diameter apart (MuJoCo's default
  flex contact, 0.02 s, let crossing strands sink 8 mm into each other).

Gravity is a parameter; by default it is off (``gravity=0``): NAO's hands
reach about 0.15-0.22 m and cannot hold a 0.5 m rope up against its sag, so
the rope floats in a viscous medium as in a table-top/zero-g idealisation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

HANDS = ("left", "right")


@dataclass(frozen=True)
class RopeSpec:
    """Sizes and material of the rope and the world.

    Attributes:
        length: Rope length [m].
        radius: Rope radius [m].
        vertices: Number of rope vertices (edges = vertices - 1).
        mass: Rope mass [kg].
        young: Young's modulus of the rod [Pa].
        damping: Edge damping of the rod [N s/m].
        viscosity: Viscosity of the medium the rope moves in [Pa s] (drag keeps it still).
        timestep: Physics step [s].
        gravity: Gravity along -z [m/s^2].
        ring_radius: Anchoring ring radius [m].
        ring_tube: Ring tube (capsule) radius [m].
        ring_segments: Capsules forming the ring.
        hand_radius: Collision sphere radius of each hand [m].
        solref: Contact and equality solref (time constant [s], damping ratio), also the rope's own contacts.
        solimp: Contact solimp of the rope (hard contact keeps capsules from passing through each other).
        margin: Contact margin of the rope [m] (contacts act before the capsules touch).
    """

    length: float = 0.5
    radius: float = 0.004
    vertices: int = 40
    mass: float = 0.02
    young: float = 3e5
    damping: float = 0.004
    viscosity: float = 0.5
    timestep: float = 0.002
    gravity: float = 0.0
    ring_radius: float = 0.05
    ring_tube: float = 0.004
    ring_segments: int = 16
    hand_radius: float = 0.008
    solref: tuple[float, float] = (0.004, 1.0)
    solimp: str = "0.95 0.99 0.001"
    margin: float = 0.004

    @property
    def spacing(self) -> float:
        """Rest length of one edge [m]."""
        return self.length / (self.vertices - 1)


def _quat_z_to(direction: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) turning +z onto ``direction``."""
    d = direction / np.linalg.norm(direction)
    z = np.array([0.0, 0.0, 1.0])
    c = float(z @ d)
    if c < -0.999999:
        return np.array([0.0, 1.0, 0.0, 0.0])
    axis = np.cross(z, d)
    q = np.array([1.0 + c, *axis])
    return q / np.linalg.norm(q)


@dataclass
class RopeWorld:
    """The compiled MuJoCo model and data, with handles for hands, grasps and ring.

    Build with :meth:`build`. Positions in metres, world frame (z up).
    """

    spec: RopeSpec
    model: mujoco.MjModel
    data: mujoco.MjData
    hand_mocap: dict[str, int]
    fixture_mocap: int
    ring_mocap: list[int]
    grasp_eq: dict[str, list[int]]
    fixture_eq: list[int]
    held: dict[str, int | None] = field(default_factory=lambda: {"left": None, "right": None})
    fixed: int | None = None
    clamped: list[int] = field(default_factory=list)

    # ------------------------------------------------------------ building
    @classmethod
    def build(cls, rope_points: np.ndarray, ring_vertices: np.ndarray, spec: RopeSpec = RopeSpec(),
              hands: dict[str, np.ndarray] | None = None) -> RopeWorld:
        """Compile the world with the rope initially along ``rope_points (vertices, 3)`` [m]."""
        pts = np.asarray(rope_points, dtype=float)
        if pts.shape != (spec.vertices, 3):
            raise ValueError(f"rope_points must have shape ({spec.vertices}, 3), got {pts.shape}")
        ring = np.asarray(ring_vertices, dtype=float)
        hands = hands or {"left": pts[-1], "right": pts[0]}
        sr = f"{spec.solref[0]} {spec.solref[1]}"
        seg = np.linalg.norm(np.roll(ring, -1, axis=0) - ring, axis=1)
        ring_xml = "\n".join(
            f'<body name="ring{k}" mocap="true" pos="0 0 0"><geom type="capsule" size="{spec.ring_tube} '
            f'{0.5 * seg[k]:.6f}" rgba="0.2 0.4 1 1" contype="2" conaffinity="1"/></body>'
            for k in range(len(ring)))
        hand_xml = "\n".join(
            f'<body name="hand_{h}" mocap="true" pos="{hands[h][0]} {hands[h][1]} {hands[h][2]}">'
            f'<geom type="sphere" size="{spec.hand_radius}" pos="-0.02 0 0.01" rgba="1 0.8 0.2 1" '
            f'contype="2" conaffinity="1"/></body>' for h in HANDS)
        vertex_str = " ".join(f"{v:.6f}" for v in pts.ravel())
        names = [f"rope_{i}" for i in range(spec.vertices)]
        eq = []
        for h in HANDS:
            eq += [f'<connect name="grasp_{h}_{i}" body1="hand_{h}" body2="{n}" anchor="0 0 0" active="false" '
                   f'solref="{sr}"/>' for i, n in enumerate(names)]
        eq += [f'<connect name="fix_{i}" body1="fixture" body2="{n}" anchor="0 0 0" active="false" '
               f'solref="{sr}"/>' for i, n in enumerate(names)]
        xml = f"""
<mujoco model="knotting">
  <option timestep="{spec.timestep}" integrator="discrete" gravity="0 0 {-spec.gravity}" cone="elliptic" viscosity="{spec.viscosity}"/>
  <size memory="64M"/>
  <default><geom solref="{sr}" solimp="0.95 0.99 0.001"/></default>
  <worldbody>
    {ring_xml}
    {hand_xml}
    <body name="fixture" mocap="true" pos="0 0 -1"><geom type="sphere" size="0.003" contype="0" conaffinity="0"/></body>
    <flexcomp name="rope" type="direct" dim="1" radius="{spec.radius}" mass="{spec.mass}"
              point="{vertex_str}" element="{' '.join(f'{i} {i + 1}' for i in range(spec.vertices - 1))}"
              rgba="0.9 0.2 0.2 1">
      <edge equality="true" solref="{sr}"/>
      <elasticity young="{spec.young}" poisson="0.3" damping="{spec.damping}"/>
      <contact selfcollide="auto" contype="1" conaffinity="3" condim="3" margin="{spec.margin}" friction="0.3" solref="{sr}" solimp="{spec.solimp}"/>
    </flexcomp>
  </worldbody>
  <equality>{''.join(eq)}</equality>
</mujoco>"""
        model = mujoco.MjModel.from_xml_string(xml)
        data = mujoco.MjData(model)
        def mocap(name: str) -> int:
            return int(model.body_mocapid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)])

        def eq_id(name: str) -> int:
            return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, name)

        grasp_eq = {h: [eq_id(f"grasp_{h}_{i}") for i in range(spec.vertices)] for h in HANDS}
        fixture_eq = [eq_id(f"fix_{i}") for i in range(spec.vertices)]
        for e in grasp_eq["left"] + grasp_eq["right"] + fixture_eq:
            model.eq_data[e, :6] = 0.0  # both anchors at the body origins
        world = cls(spec, model, data, {h: mocap(f"hand_{h}") for h in HANDS}, mocap("fixture"),
                    [mocap(f"ring{k}") for k in range(len(ring))], grasp_eq, fixture_eq)
        world.set_ring(ring)
        mujoco.mj_forward(model, data)
        return world

    # ------------------------------------------------------------- queries
    @property
    def time(self) -> float:
        """Simulation time [s]."""
        return float(self.data.time)

    def rope(self) -> np.ndarray:
        """Rope vertices [m], shape (vertices, 3), from R0 to Rf."""
        return self.data.flexvert_xpos.copy()

    def edge_stretch(self) -> float:
        """Largest edge length over its rest length [-] (1 = unstretched)."""
        p = self.data.flexvert_xpos
        return float(np.max(np.linalg.norm(np.diff(p, axis=0), axis=1)) / self.spec.spacing)

    def hand_contact(self, side: str, on: bool) -> None:
        """Switch the hand's collision sphere on or off (off: an open gripper reaching round a free end)."""
        body = int(np.flatnonzero(self.model.body_mocapid == self.hand_mocap[side])[0])
        for g in range(self.model.body_geomadr[body], self.model.body_geomadr[body] + self.model.body_geomnum[body]):
            self.model.geom_contype[g] = 2 if on else 0
            self.model.geom_conaffinity[g] = 1 if on else 0

    def hand(self, side: str) -> np.ndarray:
        """Hand (grip point) position [m]."""
        return self.data.mocap_pos[self.hand_mocap[side]].copy()

    # ------------------------------------------------------------- control
    def set_hand(self, side: str, position) -> None:
        """Place the hand's mocap body at ``position`` [m] (kinematic)."""
        self.data.mocap_pos[self.hand_mocap[side]] = position

    def set_ring(self, vertices: np.ndarray) -> None:
        """Place the ring's capsules along the closed polyline ``vertices (k, 3)`` [m]."""
        v = np.asarray(vertices, dtype=float)
        nxt = np.roll(v, -1, axis=0)
        for k, body in enumerate(self.ring_mocap):
            self.data.mocap_pos[body] = 0.5 * (v[k] + nxt[k])
            self.data.mocap_quat[body] = _quat_z_to(nxt[k] - v[k])

    def grasp(self, side: str, vertex: int) -> None:
        """Close the hand on rope vertex ``vertex`` (switch its connect constraint on)."""
        self.release(side)
        self.data.eq_active[self.grasp_eq[side][vertex]] = 1
        self.held[side] = vertex

    def release(self, side: str) -> None:
        """Open the hand (switch its constraint off)."""
        if self.held[side] is not None:
            self.data.eq_active[self.grasp_eq[side][self.held[side]]] = 0
        self.held[side] = None

    def fix(self, vertex: int | None) -> None:
        """Hold rope vertex ``vertex`` where it is now with the fixture (None frees it)."""
        self.clamp([] if vertex is None else [vertex])

    def clamp(self, vertices) -> None:
        """Hold the rope ``vertices`` where they are now with the fixture (empty frees the rope).

        One mocap body (the fixture, e.g. a helper's fingers pinching the
        rope's crossing) at the vertices' centroid, one ``connect`` per vertex
        anchored at that vertex's current offset: the pinched strands keep
        their places and directions, and stay apart by what separates them now.
        """
        for v in self.clamped:
            self.data.eq_active[self.fixture_eq[v]] = 0
        self.clamped = [int(v) for v in vertices]
        self.fixed = self.clamped[0] if self.clamped else None
        if not self.clamped:
            return
        points = self.data.flexvert_xpos[self.clamped]
        centre = points.mean(axis=0)
        self.data.mocap_pos[self.fixture_mocap] = centre
        self.data.mocap_quat[self.fixture_mocap] = (1.0, 0.0, 0.0, 0.0)
        for v, p in zip(self.clamped, points):
            e = self.fixture_eq[v]
            self.model.eq_data[e, 0:3] = p - centre
            self.data.eq_active[e] = 1

    def step(self, n: int = 1) -> None:
        """Advance the physics ``n`` steps."""
        mujoco.mj_step(self.model, self.data, n)


def ring_polyline(center, normal, radius: float, n: int = 16) -> np.ndarray:
    """Circle of ``radius`` [m] about ``center`` with unit ``normal`` (current right-handed about it)."""
    nrm = np.asarray(normal, float) / np.linalg.norm(normal)
    a = np.cross(nrm, [1.0, 0, 0] if abs(nrm[0]) < 0.9 else [0, 1.0, 0])
    a /= np.linalg.norm(a)
    b = np.cross(nrm, a)
    t = np.linspace(0, 2 * math.pi, n, endpoint=False)
    return np.asarray(center, float) + radius * (np.cos(t)[:, None] * a + np.sin(t)[:, None] * b)
