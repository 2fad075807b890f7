"""Knotting: a soft cord tied by NAO's hands in MuJoCo (gravity on), scheduled by a behaviour tree.

- :mod:`.rope`: the MuJoCo world (cord, table, ring on its stand, mocap hands, grasps, fixture).
- :mod:`.scene`: the layout, robot + world advanced one control tick at a time, clearances.
- :mod:`.events`: typed records of a run (steps, conditions, grasps, fixture, fallbacks).
- :mod:`.actions`: Grasp, Release, Twist, TurnBase, Insertion, Tighten, ... (py_trees behaviours).
- :mod:`.recipes`: knots as step sequences, with the tree's tuning numbers.
- :mod:`.tree`: the paper's Fig. 8 behaviour tree with its fallbacks.
- :mod:`.identify`: knot type of the rope (random two-point closures, certainty), Alexander polynomial.
- :mod:`.runner`: :func:`tie`, the hybrid controller loop and the export.
- :mod:`.trials`: randomised layouts and batches of trials.
"""

from .identify import CERTAIN, KnotIdentity, OpenKnotIdentity, identify, identify_open
from .recipes import RECIPES, Recipe, Tuning, recipe
from .rope import RopeSpec, WorldSpec
from .runner import Disturbance, Faults, TieResult, tie, write_export
from .scene import KnotScene, SceneSpec

__all__ = ["CERTAIN", "RECIPES", "Disturbance", "Faults", "KnotIdentity", "KnotScene", "OpenKnotIdentity", "Recipe",
           "RopeSpec", "SceneSpec", "TieResult", "Tuning", "WorldSpec", "identify", "identify_open", "recipe", "tie",
           "write_export"]
