"""The Teleoperation panel: draggable hand targets, hands open/close, hand-over to the field, joint table."""

from __future__ import annotations

import numpy as np

from . import View

HAND_JOINTS = ("LHand", "RHand")  # opening fractions: 0 closed, 1 open (not angles)


class TeleopPanel:
    def __init__(self, app) -> None:
        gui, g = app.server.gui, app.guarded
        self.robot = app.robot
        with gui.add_folder("Teleoperation", expand_by_default=False):
            self.teleop = app.choice(gui.add_checkbox("Drag hand targets", False,
                                                      hint="Show a target per hand; the arm follows through IK"),
                                     app.set_teleop)
            self.hands = {}
            for side in ("left", "right"):
                group = gui.add_button_group(f"{side.capitalize()} hand", ("Open", "Close"))
                group.on_click(g(lambda event, side=side: app.set_hand(side, event.target.value == "Open")))
                self.hands[side] = group
            self.follow = gui.add_button("Follow field", hint="Hand the arm(s) from the targets to the field "
                                                              "controller (live mode, from where the hand is)")
            self.follow.on_click(g(lambda event: app.follow_field()))
            self.reset = gui.add_button("Reset pose", hint="Back to the insertion start pose")
            self.reset.on_click(g(lambda event: app.reset_pose()))
            self.report = gui.add_markdown("")
            self.joints = gui.add_markdown("")

    def show(self, view: View, force: bool = False) -> None:
        self.teleop.show(view.motion.mode == "teleop", force)
        self.report.content = view.motion.reports.get("teleop", "")
        self.joints.content = joint_table(self.robot, view.snapshot.q)


def joint_table(robot, q: np.ndarray) -> str:
    """Markdown table of the arm and hand joints: value and limits (angles [rad], hands opening fraction)."""
    names = [*robot.arm_joint_names("left"), "LHand", *robot.arm_joint_names("right"), "RHand"]
    index = {name: i for i, name in enumerate(robot.joint_names)}
    rows = ["| joint | value | limits | unit |", "|---|---|---|---|"]
    for name in names:
        if name in index and len(q):
            i = index[name]
            lo, hi = robot.limits[i]
            unit = "open fraction" if name in HAND_JOINTS else "rad"
            rows.append(f"| {name} | {q[i]:+.3f} | {lo:+.2f} … {hi:+.2f} | {unit} |")
    return "\n".join(rows)
