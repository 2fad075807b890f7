"""The Field lines panel: show them or not, how many, and the log |B| colour legend."""

from __future__ import annotations

import numpy as np

from ..scene import colormap
from . import View


def legend_image(width: int = 256, height: int = 14) -> np.ndarray:
    """The field-line colour bar, low |B| on the left (RGB uint8)."""
    row = colormap(np.linspace(0.0, 1.0, width))
    return np.repeat(row[None], height, axis=0)


class FieldLinesPanel:
    def __init__(self, app) -> None:
        gui, state = app.server.gui, app.state
        with gui.add_folder("Field lines"):
            self.show_lines = app.choice(gui.add_checkbox("Show field lines", state.show_lines),
                                         lambda value: app.set(show_lines=value))
            self.line_count = app.number(gui, "line_count", "Field lines traced from around the loop")
            gui.add_image(legend_image(), label="log |B|", format="png")
            self.legend = gui.add_markdown("")

    def show(self, view: View, force: bool = False) -> None:
        self.show_lines.show(view.snapshot.show_lines, force)
        self.line_count.show(view.snapshot.line_count, force)
        lo, hi = view.legend
        self.legend.content = (f"|B| from {lo:.2e} T (violet) to {hi:.2e} T (yellow), log scale"
                               if len(view.solution.segments) else "field lines hidden")
