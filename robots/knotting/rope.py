"""The MuJoCo world: a soft cord on a small round table, the anchoring ring on a stand, NAO's hands, a fixture.

Physics (every number is a field of :class:`RopeSpec` or :class:`WorldSpec`, with its unit):

- Gravity 9.81 m/s^2 along -z. The medium is air (density 1.2 kg/m^3,
  viscosity 1.8e-5 Pa s, MuJoCo's inertia-box drag on every rope vertex): no
  artificial viscous medium holds the rope still.
- Rope: a 1-D ``<flexcomp dim="1">`` elastic rod (MuJoCo 4's discrete elastic
  rod: stretching held by edge equality constraints, bending stiffness
  E*pi*r^4/4 and twisting stiffness G*pi*r^4/2 with G = E / (2 (1 + nu)),
  Rayleigh damping of those elastic forces), with self-collision. Vertex 0 is
  the end R0, the last vertex the end Rf. It needs ``integrator="discrete"``.
- Table: a round table top (a cylinder geom) the rope rests and slides on,
  with Coulomb friction; its pedestal is below the top. NAO stands beside it
  and walks round it (the table is small enough for that; see
  :class:`~.scene.SceneSpec`).
- Anchoring ring: ``ring_segments`` capsules, each its own mocap body, so the
  ring can move and deform (the paper's disturbances) every tick. It stands on
  a post fixed to the table top (a static capsule from the table to the ring's
  rim, plus a short arm to the rim).
- Hands: two mocap bodies, placed every tick from the arm's forward
  kinematics by the controller and turned with the robot's heading. Each
  carries a collision sphere behind its grip point (toward the wrist) that the
  rope cannot pass through. Hands are kinematic: they do not collide with the
  table or the stand (the controller keeps them above the table top).
- Grasp: a ``connect`` equality between a hand and one rope vertex, switched on
  only when the grip point is within a few millimetres of that vertex (see
  :meth:`RopeWorld.grasp`).
- Fixture: a mocap body that can be connected the same way to a set of
  vertices (:meth:`RopeWorld.clamp`, each anchored at its current offset); it
  stands in for the person holding the rope's crossing in the paper's NAO
  trefoil. Every clamp and release is recorded (:attr:`RopeWorld.fixture_events`).
- Contacts: every contact of the rope uses a stiff ``solref`` (time constant
  two physics steps, critically damped) and a hard ``solimp``. Against the
  table, tray, ring, stand and hands ``margin`` makes contacts act slightly
  before the surfaces touch, so fast strands do not tunnel within one step.
  MuJoCo (4.2.0) gives a flex's contacts with itself no margin: the cord's
  contacts with itself start only once its capsules overlap (a test pins this).
"""

from __future__ import annotations

import functools
import math
from dataclasses import asdict, dataclass, field

import mujoco
import numpy as np

from .events import FixtureEvent

HANDS = ("left", "right")
GRAVITY = 9.81  # [m/s^2], standard gravity


@dataclass(frozen=True)
class RopeSpec:
    """The cord: a soft braided cotton cord of 8 mm, e.g. a sash cord.

    Attributes:
        radius: Cord radius [m] (8 mm diameter).
        linear_density: Mass per metre [kg/m]. A braided cotton cord of 8 mm
            weighs 35-45 g/m (fibre density about 1.5 g/cm^3 at about 50 %
            fill): 0.04 kg/m.
        young: Young's modulus of the rod [Pa]; sets the bending stiffness
            E*pi*r^4/4 (6.0e-5 N m^2 at 3e5 Pa). The cord's Peirce bending
            length (EI / (m g))^(1/3) is then 5.4 cm: held out flat, it droops
            within a few centimetres, as a soft cord does (a stiff nylon rope of
            this size is about ten times stiffer).
        poisson: Poisson ratio [-]; twisting stiffness G*pi*r^4/2 with
            G = E / (2 (1 + nu)) (4.6e-5 N m^2): a braided cord twists about as
            easily as it bends.
        damping: Rayleigh damping of the rod's elastic forces [s] (internal
            friction of the fibres; a bent cord stops swinging within a few
            tenths of a second). It damps bending and twisting relative to the
            cord itself, never motion relative to the world.
        friction: Coulomb friction coefficient of the cord on itself, the table,
            the ring and the hands [-] (cotton on cotton or wood: 0.3-0.6).
        spacing: Target rest length of one edge [m]; the layout's length over
            this gives the number of vertices. It must exceed the radius
            (MuJoCo) and, for self-contact, keep capsules of neighbours apart.
    """

    radius: float = 0.004
    linear_density: float = 0.04
    young: float = 3e5
    poisson: float = 0.3
    damping: float = 0.004
    friction: float = 0.5
    spacing: float = 0.015

    @property
    def bending_stiffness(self) -> float:
        """EI [N m^2]."""
        return self.young * math.pi * self.radius ** 4 / 4

    @property
    def twisting_stiffness(self) -> float:
        """GJ [N m^2]."""
        return self.young / (2 * (1 + self.poisson)) * math.pi * self.radius ** 4 / 2

    def bending_length(self, gravity: float = GRAVITY) -> float:
        """Peirce bending length (EI / (m g))^(1/3) [m]."""
        return (self.bending_stiffness / (self.linear_density * gravity)) ** (1 / 3)


@dataclass(frozen=True)
class WorldSpec:
    """Everything of the world that is not the cord (geometry of the table, ring and hands; the solver).

    Attributes:
        timestep: Physics step [s]. 1 ms: MuJoCo gives the cord's contacts with itself no margin, so they act
            only once its capsules overlap; with a 2 ms step (contact time constant 4 ms) a strand loaded
            with about 2 N sat about 1.5 mm deep in another and loaded contacts could slam 2 mm deep in one
            step (self-distance down to 0.45 d in randomised trials); at 1 ms 3 of the 480 randomised runs of
            3_1, 4_1 and 5_2 dip below 0.9 d (the README's trials table).
        gravity: Gravitational acceleration along -z [m/s^2].
        air_density: Density of the medium [kg/m^3] (air at 20 C).
        air_viscosity: Dynamic viscosity of the medium [Pa s] (air at 20 C).
        table_center: Centre of the round table top (x, y) [m].
        table_radius: Radius of the table top [m].
        table_height: Height of the table top above the floor [m].
        table_friction: Friction coefficient of the table top [-] (varnished wood).
        tray_radius: Inner radius of the low rim round the table top (a tray) [m]; the coiled cord lies
            against it. 0: no rim. It is placed from the cord's coil (see :class:`~.scene.SceneSpec`).
        tray_height: Height of the rim over the table top [m].
        ring_radius: Anchoring ring radius [m] (axis of its tube).
        ring_tube: Ring tube radius [m].
        ring_segments: Capsules forming the ring.
        stand_radius: Radius of the ring's post [m].
        stand_angle: Where round the table's edge the post is clamped (angle about its centre from +x) [rad].
        hand_radius: Radius of each hand's collision sphere [m].
        hand_offset: Where that sphere sits relative to the grip point, in the robot's heading frame
            (back, left, up) [m]: behind the grip point, toward the wrist.
        grasp_tolerance: Largest distance between the grip point and a vertex for the hand to close on it [m].
        fixture_time: Time constant [s] of the fixture's hold (a person's pinch gives a little).
        solref: Contact and constraint solref (time constant [s], damping ratio [-]); 0 time constant: two
            physics steps.
        solimp: Contact solimp (dmin, dmax, width [m]): hard contacts.
        margin: Contact margin of the rope [m]: its contacts with the table, ring, stand and hands act this far
            before the surfaces touch (MuJoCo applies none between the cord's own capsules).
        cone: Friction cone ("elliptic": exact Coulomb; "pyramidal": its polyhedral approximation).
        iterations: Most constraint-solver iterations per step.
        tolerance: Constraint-solver tolerance [-].
    """

    timestep: float = 0.001
    gravity: float = GRAVITY
    air_density: float = 1.2
    air_viscosity: float = 1.8e-5
    table_center: tuple[float, float] = (0.155, 0.0)
    table_radius: float = 0.09
    table_height: float = 0.31
    table_friction: float = 0.5
    tray_radius: float = 0.0795
    tray_height: float = 0.008
    ring_radius: float = 0.06
    ring_tube: float = 0.004
    ring_segments: int = 16
    stand_radius: float = 0.005
    stand_angle: float = 0.0
    hand_radius: float = 0.008
    hand_offset: tuple[float, float, float] = (0.02, 0.0, 0.01)
    grasp_tolerance: float = 0.005
    fixture_time: float = 0.02
    solref: tuple[float, float] = (0.0, 1.0)
    solimp: tuple[float, float, float] = (0.95, 0.99, 0.001)
    margin: float = 0.001
    cone: str = "elliptic"
    iterations: int = 100
    tolerance: float = 1e-8

    @property
    def time_constant(self) -> float:
        """The solref time constant in use [s]."""
        return self.solref[0] if self.solref[0] > 0 else 2 * self.timestep


def _quat_z_to(directions: np.ndarray) -> np.ndarray:
    """Unit quaternions (w, x, y, z), shape (k, 4), turning +z onto each row of ``directions (k, 3)``."""
    d = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    c = d[:, 2]
    q = np.stack([1.0 + c, -d[:, 1], d[:, 0], np.zeros(len(d))], axis=1)  # (1 + c, z x d)
    flip = c < -0.999999
    q[flip] = (0.0, 1.0, 0.0, 0.0)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _yaw_quat(yaw: float) -> np.ndarray:
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


@dataclass(frozen=True)
class GraspRecord:
    """A hand closing on the rope: where the grip point was and how far from the vertex it closed on.

    Attributes:
        time: Simulation time [s].
        side: "left" or "right".
        vertex: Rope vertex index (0 = R0).
        distance: Grip point to vertex centre when it closed [m] (at most ``grasp_tolerance``).
        position: Grip point [m].
    """

    time: float
    side: str
    vertex: int
    distance: float
    position: tuple[float, float, float]


@dataclass(frozen=True)
class ReleaseRecord:
    """A hand opening: when, which hand, which vertex it let go of."""

    time: float
    side: str
    vertex: int


class GraspTooFar(ValueError):
    """A grasp was asked for where the hand is not at the rope."""


@dataclass
class RopeWorld:
    """The compiled MuJoCo model and data, with handles for hands, grasps, ring and fixture.

    Build with :meth:`build`. Positions in metres, world frame (z up, the floor at z = 0).
    """

    rope_spec: RopeSpec
    spec: WorldSpec
    model: mujoco.MjModel
    data: mujoco.MjData
    length: float
    hand_mocap: dict[str, int]
    fixture_mocap: int
    ring_mocap: np.ndarray
    grasp_eq: dict[str, list[int]]
    fixture_eq: list[int]
    stand: tuple[np.ndarray, np.ndarray]
    held: dict[str, int | None] = field(default_factory=lambda: {"left": None, "right": None})
    clamped: list[int] = field(default_factory=list)
    grasps: list[GraspRecord] = field(default_factory=list)
    releases: list[ReleaseRecord] = field(default_factory=list)
    fixture_events: list[FixtureEvent] = field(default_factory=list)
    _ring_now: np.ndarray | None = None
    _forces: dict = field(default_factory=lambda: {"left": np.zeros(3), "right": np.zeros(3)})
    _forces_at: float = -1.0
    hands_mocap: slice | list[int] = field(init=False)

    def __post_init__(self) -> None:
        # The hands' rows of ``data.mocap_pos``, in HANDS order: a slice when they are consecutive (as built), so
        # every physics substep writes them without fancy indexing.
        rows = [self.hand_mocap[side] for side in HANDS]
        consecutive = rows == list(range(rows[0], rows[0] + len(rows)))
        self.hands_mocap = slice(rows[0], rows[0] + len(rows)) if consecutive else rows

    # ------------------------------------------------------------ building
    @classmethod
    def build(cls, rope_points: np.ndarray, ring_vertices: np.ndarray, rope: RopeSpec = RopeSpec(),
              world: WorldSpec = WorldSpec(), hands: dict[str, np.ndarray] | None = None,
              ) -> RopeWorld:
        """Compile the world with the rope initially along ``rope_points (vertices, 3)`` [m]."""
        pts = np.asarray(rope_points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 3 or not np.all(np.isfinite(pts)):
            raise ValueError(f"rope_points must be a finite (n >= 3, 3) array, got shape {pts.shape}")
        n = len(pts)
        length = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
        ring = np.asarray(ring_vertices, dtype=float)
        hands = hands or {"left": pts[-1], "right": pts[0]}
        w = world
        sr = f"{w.time_constant} {w.solref[1]}"
        si = " ".join(str(v) for v in w.solimp)
        seg = np.linalg.norm(np.roll(ring, -1, axis=0) - ring, axis=1)
        ring_xml = "\n".join(
            f'<body name="ring{k}" mocap="true"><geom type="capsule" size="{w.ring_tube} {0.5 * seg[k]:.6f}" '
            f'rgba="0.2 0.4 1 1" contype="2" conaffinity="1" friction="{rope.friction}"/></body>'
            for k in range(len(ring)))
        # the stand: a post clamped to the table's edge (at ``stand_angle``), up to just below the ring, and an
        # arm from its top to the ring's nearest rim point
        top = w.table_height
        cx, cy = w.table_center
        reach = w.table_radius + w.stand_radius
        foot = np.array([cx + reach * math.cos(w.stand_angle), cy + reach * math.sin(w.stand_angle)])
        rim = ring[int(np.argmin(np.linalg.norm(ring[:, :2] - foot, axis=1)))]
        post_top = np.array([foot[0], foot[1], rim[2] - w.ring_tube - w.stand_radius])
        post_bottom = np.array([foot[0], foot[1], top - 0.02])
        stand = (post_bottom, post_top)

        def capsule(a, b, r, name):
            return (f'<geom name="{name}" type="capsule" fromto="{a[0]} {a[1]} {a[2]} {b[0]} {b[1]} {b[2]}" '
                    f'size="{r}" rgba="0.45 0.45 0.5 1" contype="2" conaffinity="1" friction="{rope.friction}"/>')

        arm_end = np.array([rim[0], rim[1], post_top[2]])
        stand_xml = capsule(post_bottom, post_top, w.stand_radius, "stand_post")
        if np.linalg.norm(arm_end - post_top) > 1e-6:
            stand_xml += capsule(post_top, arm_end, w.stand_radius, "stand_arm")
        hand_xml = "\n".join(
            f'<body name="hand_{h}" mocap="true" pos="{hands[h][0]} {hands[h][1]} {hands[h][2]}">'
            f'<geom type="sphere" size="{w.hand_radius}" pos="{-w.hand_offset[0]} {w.hand_offset[1]} '
            f'{w.hand_offset[2]}" rgba="1 0.8 0.2 1" contype="2" conaffinity="1" friction="{rope.friction}"/>'
            f'</body>' for h in HANDS)
        vertex_str = " ".join(f"{v:.6f}" for v in pts.ravel())
        names = [f"rope_{i}" for i in range(n)]
        eq = []
        for h in HANDS:
            eq += [f'<connect name="grasp_{h}_{i}" body1="hand_{h}" body2="{b}" anchor="0 0 0" active="false" '
                   f'solref="{sr}"/>' for i, b in enumerate(names)]
        # the fixture is a person's pinch: compliant (time constant fixture_time), so contact between the pinched
        # strands wins over the pinch
        eq += [f'<connect name="fix_{i}" body1="fixture" body2="{b}" anchor="0 0 0" active="false" '
               f'solref="{w.fixture_time} 1"/>' for i, b in enumerate(names)]
        tray_xml = ""
        if w.tray_radius > 0:  # the rim: a ring of capsules standing on the table top
            rr, hr = w.tray_radius + 0.5 * w.tray_height, 0.5 * w.tray_height
            ang = np.linspace(0.0, 2 * math.pi, 33)
            ends = [(cx + rr * math.cos(a), cy + rr * math.sin(a)) for a in ang]
            tray_xml = "\n".join(
                f'<geom name="tray{k}" type="capsule" fromto="{x0:.6f} {y0:.6f} {top + hr} {x1:.6f} {y1:.6f} '
                f'{top + hr}" size="{hr}" rgba="0.55 0.44 0.33 1" contype="2" conaffinity="1" '
                f'friction="{w.table_friction}"/>' for k, ((x0, y0), (x1, y1)) in enumerate(zip(ends[:-1], ends[1:])))
        xml = f"""
<mujoco model="knotting">
  <option timestep="{w.timestep}" integrator="discrete" gravity="0 0 {-w.gravity}" density="{w.air_density}"
          viscosity="{w.air_viscosity}" cone="{w.cone}" iterations="{w.iterations}" tolerance="{w.tolerance}"/>
  <size memory="64M"/>
  <default><geom solref="{sr}" solimp="{si}"/></default>
  <worldbody>
    <geom name="table_top" type="cylinder" pos="{cx} {cy} {top - 0.01}" size="{w.table_radius} 0.01"
          rgba="0.62 0.5 0.38 1" contype="2" conaffinity="1" friction="{w.table_friction}"/>
    {tray_xml}
    <geom name="table_pedestal" type="cylinder" pos="{cx} {cy} {0.5 * (top - 0.02)}" size="0.015 {0.5 * (top - 0.02)}"
          rgba="0.5 0.4 0.3 1" contype="0" conaffinity="0"/>
    {stand_xml}
    {ring_xml}
    {hand_xml}
    <body name="fixture" mocap="true" pos="0 0 -1"/>
    <flexcomp name="rope" type="direct" dim="1" radius="{rope.radius}" mass="{rope.linear_density * length}"
              point="{vertex_str}" element="{' '.join(f'{i} {i + 1}' for i in range(n - 1))}"
              rgba="0.9 0.2 0.2 1">
      <edge equality="true" solref="{sr}"/>
      <elasticity young="{rope.young}" poisson="{rope.poisson}" damping="{rope.damping}"/>
      <contact selfcollide="auto" contype="1" conaffinity="3" condim="3" margin="{w.margin}"
               friction="{rope.friction}" solref="{sr}" solimp="{si}"/>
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

        grasp_eq = {h: [eq_id(f"grasp_{h}_{i}") for i in range(n)] for h in HANDS}
        fixture_eq = [eq_id(f"fix_{i}") for i in range(n)]
        for e in grasp_eq["left"] + grasp_eq["right"] + fixture_eq:
            model.eq_data[e, :6] = 0.0  # both anchors at the body origins
        result = cls(rope, w, model, data, length, {h: mocap(f"hand_{h}") for h in HANDS}, mocap("fixture"),
                     np.array([mocap(f"ring{k}") for k in range(len(ring))]), grasp_eq, fixture_eq, stand)
        straighten_rest_shape(model)
        result.set_ring(ring)
        mujoco.mj_forward(model, data)
        return result

    # ------------------------------------------------------------- queries
    @property
    def time(self) -> float:
        """Simulation time [s]."""
        return float(self.data.time)

    @property
    def vertices(self) -> int:
        return int(self.model.flex_vertnum[0])

    @property
    def spacing(self) -> float:
        """Rest length of one edge [m]."""
        return self.length / (self.vertices - 1)

    def rope(self) -> np.ndarray:
        """Rope vertices [m], shape (vertices, 3), from R0 to Rf."""
        return self.data.flexvert_xpos.copy()

    def edge_stretch(self) -> float:
        """Largest edge length over its rest length [-] (1 = unstretched)."""
        p = self.data.flexvert_xpos
        edges = p[1:] - p[:-1]
        return math.sqrt(float(np.max(np.einsum("ij,ij->i", edges, edges)))) / self.spacing

    def hand(self, side: str) -> np.ndarray:
        """Hand (grip point) position [m]."""
        return self.data.mocap_pos[self.hand_mocap[side]].copy()

    def hand_spheres(self) -> np.ndarray:
        """Centres of the two hands' collision spheres [m], shape (2, 3) (left, right)."""
        return self.data.geom_xpos[self._hand_geoms]

    @functools.cached_property
    def _hand_geoms(self) -> np.ndarray:
        """The hands' sphere geoms (left, right): the first geom of each hand's mocap body."""
        bodies = [int(np.flatnonzero(self.model.body_mocapid == self.hand_mocap[side])[0]) for side in HANDS]
        return self.model.body_geomadr[bodies].copy()

    def grip_force(self, side: str) -> float:
        """Magnitude of the force the cord exerts on the hand through its grasp in the last physics step [N]
        (0 when the hand is open): the cord's tension at that hand."""
        return float(np.linalg.norm(self.grip_vector(side)))

    def grip_vector(self, side: str) -> np.ndarray:
        """The force [N] (world frame) the cord exerts on the hand through its grasp (a hanging cord pulls down)."""
        if self._forces_at != self.data.time:
            self.refresh_grip_forces()
        return self._forces[side]

    def refresh_grip_forces(self) -> None:
        """Read both hands' grasp forces from the constraint solver's last result (one scan of its rows).

        A ``connect`` constraint's three rows are the world axes; their forces are
        what the second body (the rope vertex) exerts on the first (the hand).
        """
        self._forces_at = self.data.time
        self._forces = {"left": np.zeros(3), "right": np.zeros(3)}
        held = {self.grasp_eq[s][v]: s for s, v in self.held.items() if v is not None}
        if not held:
            return
        d = self.data
        # MuJoCo puts the equality constraints' rows first (mjData.ne of them), before friction, limits, contacts.
        ids = d.efc_id[:d.ne]
        for eq, side in held.items():
            rows = np.flatnonzero(ids == eq)
            if len(rows) == 3:
                self._forces[side] = d.efc_force[rows].copy()

    def ring_vertices(self) -> np.ndarray:
        """The ring as placed last (closed polyline (k, 3)) [m]."""
        return self._ring_now.copy()

    # ------------------------------------------------------------- control
    def set_hand(self, side: str, position, heading: float) -> None:
        """Place the hand's mocap body at ``position`` [m], turned to the robot's ``heading`` [rad] (kinematic)."""
        body = self.hand_mocap[side]
        self.data.mocap_pos[body] = position
        self.data.mocap_quat[body] = _yaw_quat(heading)

    def set_ring(self, vertices: np.ndarray) -> None:
        """Place the ring's capsules along the closed polyline ``vertices (k, 3)`` [m]."""
        v = np.asarray(vertices, dtype=float)
        if self._ring_now is not None and v.shape == self._ring_now.shape and np.array_equal(v, self._ring_now):
            return  # unchanged (an undisturbed ring): nothing to do
        nxt = np.roll(v, -1, axis=0)
        self.data.mocap_pos[self.ring_mocap] = 0.5 * (v + nxt)
        self.data.mocap_quat[self.ring_mocap] = _quat_z_to(nxt - v)
        self._ring_now = v.copy()

    def grasp(self, side: str, vertex: int) -> GraspRecord:
        """Close the hand on rope vertex ``vertex`` (switch its connect constraint on).

        Raises:
            GraspTooFar: the grip point is farther than ``grasp_tolerance`` from the vertex (a hand closes
                only where it is at the rope).
        """
        p = self.data.flexvert_xpos[vertex]
        x = self.hand(side)
        distance = float(np.linalg.norm(x - p))
        if distance > self.spec.grasp_tolerance + 1e-12:
            raise GraspTooFar(f"{side} hand is {1000 * distance:.1f} mm from vertex {vertex} "
                              f"(at most {1000 * self.spec.grasp_tolerance:.1f} mm)")
        self.release(side)
        self.data.eq_active[self.grasp_eq[side][vertex]] = 1
        self.held[side] = vertex
        record = GraspRecord(self.time, side, int(vertex), distance, tuple(float(c) for c in x))
        self.grasps.append(record)
        return record

    def release(self, side: str) -> None:
        """Open the hand (switch its constraint off)."""
        if self.held[side] is not None:
            self.data.eq_active[self.grasp_eq[side][self.held[side]]] = 0
            self.releases.append(ReleaseRecord(self.time, side, int(self.held[side])))
        self.held[side] = None

    def clamp(self, vertices, reason: str = "") -> None:
        """Hold the rope ``vertices`` where they are now with the fixture (empty frees the rope).

        One mocap body (the fixture, e.g. a helper's fingers pinching the
        rope's crossing) at the vertices' centroid, one ``connect`` per vertex
        anchored at that vertex's current offset: the pinched strands keep
        their places and directions, and stay apart by what separates them now.
        """
        for v in self.clamped:
            self.data.eq_active[self.fixture_eq[v]] = 0
        self._reset_fixture_stiffness()
        self.clamped = sorted(int(v) for v in vertices)
        if not self.clamped:
            self.fixture_events.append(FixtureEvent(self.time, (), None, reason or "released"))
            return
        points = self.data.flexvert_xpos[self.clamped].copy()
        # a pinch holds the strands side by side, never into each other: vertices of different strands closer
        # than touching (a diameter plus the contact margin) are anchored that far apart
        touching = 2 * self.rope_spec.radius + self.spec.margin
        for _ in range(3):
            for a in range(len(points)):
                for b in range(a + 1, len(points)):
                    if abs(self.clamped[a] - self.clamped[b]) <= 2:
                        continue
                    d = points[b] - points[a]
                    gap = float(np.linalg.norm(d))
                    if 1e-9 < gap < touching:
                        shift = 0.5 * (touching - gap) * d / gap
                        points[a] -= shift
                        points[b] += shift
        centre = points.mean(axis=0)
        self.data.mocap_pos[self.fixture_mocap] = centre
        self.data.mocap_quat[self.fixture_mocap] = (1.0, 0.0, 0.0, 0.0)
        for v, p in zip(self.clamped, points):
            e = self.fixture_eq[v]
            self.model.eq_data[e, 0:3] = p - centre
            self.data.eq_active[e] = 1
        self.fixture_events.append(FixtureEvent(self.time, tuple(self.clamped), tuple(float(c) for c in centre),
                                                reason or "clamped"))

    def soften_fixture(self, factor: float) -> None:
        """Slacken the fixture's hold: its time constant grows by ``factor`` (a pinch opening gradually)."""
        for v in self.clamped:
            self.model.eq_solref[self.fixture_eq[v], 0] *= factor

    def _reset_fixture_stiffness(self) -> None:
        for e in self.fixture_eq:
            self.model.eq_solref[e, 0] = self.spec.fixture_time

    def step(self, n: int = 1) -> None:
        """Advance the physics ``n`` steps."""
        mujoco.mj_step(self.model, self.data, n)

    # ------------------------------------------------------------- the record
    def physics(self) -> dict:
        """What the simulation ran with, for the export: gravity, the cord, the table, the ring and the stand."""
        r, w = self.rope_spec, self.spec
        ring = self._ring_now
        centre = ring.mean(axis=0)
        return {
            "engine": f"MuJoCo {mujoco.__version__}",
            "timestep_s": w.timestep,
            "gravity_m_s2": [0.0, 0.0, -w.gravity],
            "medium": {"density_kg_m3": w.air_density, "viscosity_Pa_s": w.air_viscosity},
            "rope": {
                "length_m": self.length, "vertices": self.vertices, "radius_m": r.radius,
                "linear_density_kg_m": r.linear_density, "mass_kg": r.linear_density * self.length,
                "young_Pa": r.young, "poisson": r.poisson, "bending_stiffness_N_m2": r.bending_stiffness,
                "twisting_stiffness_N_m2": r.twisting_stiffness, "bending_length_m": r.bending_length(w.gravity),
                "damping_s": r.damping, "friction": r.friction,
            },
            "contact": {"solref": [w.time_constant, w.solref[1]], "solimp": list(w.solimp), "margin_m": w.margin},
            "table": {"center_m": [*w.table_center, w.table_height], "radius_m": w.table_radius,
                      "friction": w.table_friction, "tray_radius_m": w.tray_radius, "tray_height_m": w.tray_height},
            "ring": {"center_m": centre.tolist(), "radius_m": w.ring_radius, "tube_radius_m": w.ring_tube,
                     "segments": len(ring), "normal": _normal(ring).tolist()},
            "stand": {"from_m": self.stand[0].tolist(), "to_m": self.stand[1].tolist(), "radius_m": w.stand_radius},
            "hands": {"sphere_radius_m": w.hand_radius, "sphere_offset_m": list(w.hand_offset),
                      "grasp_tolerance_m": w.grasp_tolerance},
        }

    def spec_dict(self) -> dict:
        return {"rope": asdict(self.rope_spec), "world": asdict(self.spec)}


REST_CURVATURE = 6  # offset of the rest curvature in each bending record of MuJoCo's ``flex_bending``


def straighten_rest_shape(model: mujoco.MjModel) -> None:
    """Make the compiled cords straight at rest.

    MuJoCo 4 takes a 1-D flex's rest curvature from the shape it is compiled
    in, so a cord laid out in a coil would behave like a coiled spring. MuJoCo
    has no attribute for a rod's rest shape, so this reaches into the compiled
    model: ``flex_bending`` holds, for each flex (from ``flex_bendingadr``), a
    count and then one record of 10 numbers per interior vertex (three vertex
    ids, -1, bending stiffness, 0, rest curvature 2 tan(phi/2), twist joint,
    twisting stiffness, rest twist), and the rest
    curvature is set to 0. ``tests/test_knot_physics.py`` checks the layout
    (a straight rod compiles with 0 there, a bent one relaxes to straight).
    """
    b = model.flex_bending
    ends = list(model.flex_bendingadr[1:]) + [b.size]
    for start, end in zip(model.flex_bendingadr, ends):
        if end - start == 0:
            continue
        count = int(round(b[start]))
        if end - start != 1 + 10 * count:
            raise RuntimeError(f"unexpected flex_bending layout ({end - start} numbers for {count} records): "
                               "MuJoCo changed; see straighten_rest_shape")
        b[start + 1 + REST_CURVATURE:end:10] = 0.0


def _normal(ring: np.ndarray) -> np.ndarray:
    c = ring.mean(axis=0)
    n = np.sum(np.cross(ring - c, np.roll(ring, -1, axis=0) - c), axis=0)
    return n / np.linalg.norm(n)


def ring_polyline(center, normal, radius: float, n: int = 16) -> np.ndarray:
    """Circle of ``radius`` [m] about ``center`` with unit ``normal`` (current right-handed about it)."""
    nrm = np.asarray(normal, float) / np.linalg.norm(normal)
    a = np.cross(nrm, [1.0, 0, 0] if abs(nrm[0]) < 0.9 else [0, 1.0, 0])
    a /= np.linalg.norm(a)
    b = np.cross(nrm, a)
    t = np.linspace(0, 2 * math.pi, n, endpoint=False)
    return np.asarray(center, float) + radius * (np.cos(t)[:, None] * a + np.sin(t)[:, None] * b)
