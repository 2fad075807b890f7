"""Knotting: a MuJoCo flexcomp rope tied by NAO's hands, scheduled by a behaviour tree.

- :mod:`.rope`: the MuJoCo world (rope, ring, mocap hands, grasp constraints, fixture).
- :mod:`.scene`: robot + world advanced one control tick at a time.
- :mod:`.actions`: Grasp, Release, Twist, TurnBase, Insertion (py_trees behaviours).
- :mod:`.recipes`: knots as step sequences.
- :mod:`.tree`: the paper's Fig. 8 behaviour tree.
- :mod:`.identify`: knot type of the rope (closed far away), Alexander polynomial.
- :mod:`.runner`: :func:`tie`, the hybrid controller loop and the export.
"""

from .identify import KnotIdentity, close_far_away, identify
from .recipes import RECIPES, Recipe, recipe
from .runner import Disturbance, TieResult, tie, write_export

__all__ = ["RECIPES", "Disturbance", "KnotIdentity", "Recipe", "TieResult", "close_far_away", "identify",
           "recipe", "tie", "write_export"]
