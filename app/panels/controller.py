"""The Controller panel: the field-following controller's α, β, γ, step limit, arm and side."""

from __future__ import annotations

from ..state import ARMS, CURRENTS
from . import View


class ControllerPanel:
    def __init__(self, app) -> None:
        gui, state = app.server.gui, app.state
        with gui.add_folder("Controller"):
            self.alpha = app.number(gui, "alpha", "Weight of the field parallel to the loop's plane")
            self.beta = app.number(gui, "beta", "Weight of the field normal to the loop's plane")
            self.gamma = app.number(gui, "gamma", "Hand step length per control tick")
            self.max_steps = app.number(gui, "max_steps", "Most control ticks of one insertion")
            self.arm = app.choice(gui.add_dropdown("Arm", ARMS, initial_value=state.arm,
                                                   hint="'both': the hands approach from opposite sides "
                                                        "(hand-over)"),
                                  lambda value: app.set(arm=value))
            self.current = app.choice(gui.add_dropdown("Current (side)", CURRENTS, initial_value=state.current,
                                                       hint="Reversing the current makes the hand pass from the "
                                                            "other side"),
                                      lambda value: app.set(current=value))

    def show(self, view: View, force: bool = False) -> None:
        s = view.snapshot
        for box, value in ((self.alpha, s.alpha), (self.beta, s.beta), (self.gamma, s.gamma),
                           (self.max_steps, s.max_steps), (self.arm, s.arm), (self.current, s.current)):
            box.show(value, force)
