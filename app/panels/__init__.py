"""The GUI panels of the insertion app, top to bottom.

Each panel owns its widgets and their callbacks (kept beside the widget, as in
viser's examples) and draws only its own readouts, from a :class:`View` of the
latest recompute; the :class:`~app.viewer.App` holds the state and runs the
actions. No panel writes into another's widgets.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..live import MotionStatus
from ..solve import Solution
from ..state import Snapshot


@dataclass(frozen=True)
class View:
    """What the panels show after one recompute.

    Attributes:
        snapshot: The state it was computed from.
        solution: The recompute.
        legend: |B| range [T] of the field-line colours.
        recompute_ms: Wall time of the whole recompute [ms].
        compiling: The compiled field kernels were not in use yet (the slower NumPy ones computed this).
        motion: What moves the robot, and the latest report of each mode.
    """

    snapshot: Snapshot
    solution: Solution
    legend: tuple[float, float]
    recompute_ms: float
    compiling: bool
    motion: MotionStatus


class StatusLine:
    """The line at the top: recompute time and loop size, or that the field kernels are compiling."""

    def __init__(self, gui) -> None:
        self.text = gui.add_markdown("**knotfield**: starting…")

    def compiling(self) -> None:
        self.text.content = "**knotfield**: starting; the field kernels compile in the background (first start)…"

    def show(self, view: View, force: bool = False) -> None:
        solution = view.solution
        line = (f"**Recompute** {view.recompute_ms:.1f} ms · loop n = {solution.loop.n}, "
                f"{len(view.snapshot.control_points)} control points")
        if view.compiling:
            line += (" · the field kernels are compiling in the background (first start): until they are "
                     "ready the slower NumPy ones compute")
        self.text.content = line


def build_panels(app) -> list:
    """Every panel, in display order, wired to ``app``."""
    from .controller import ControllerPanel
    from .field_lines import FieldLinesPanel
    from .insertion import InsertionPanel
    from .live_mode import LivePanel
    from .loop import LoopPanel
    from .teleop import TeleopPanel

    gui = app.server.gui
    gui.configure_theme(control_width="large")
    status = StatusLine(gui)
    return [status, LoopPanel(app), ControllerPanel(app), FieldLinesPanel(app), InsertionPanel(app),
            LivePanel(app), TeleopPanel(app)]


__all__ = ["StatusLine", "View", "build_panels"]
