"""The Insertion panel: the readout, the start, Play/Stop with its result, timing and trajectory export."""

from __future__ import annotations

import numpy as np
import viser

from robots import POSITION_TOLERANCE

from .. import export
from . import View


class InsertionPanel:
    def __init__(self, app) -> None:
        gui, g = app.server.gui, app.guarded
        self.app = app
        with gui.add_folder("Insertion"):
            self.readout = gui.add_markdown("")
            self.start = gui.add_markdown("")
            self.reset_start = gui.add_button("Reset start", icon=viser.Icon.REFRESH,
                                              hint="Each hand starts from its ready point again (green marker)")

            @self.reset_start.on_click
            @g
            def _(event) -> None:
                app.state.reset_starts()
                app.changed()

            self.play = gui.add_button("Play insertion", icon=viser.Icon.PLAYER_PLAY,
                                       hint="Move the arm to the start, then along the insertion; press again to "
                                            "stop")
            self.play.on_click(g(lambda event: app.toggle_play()))
            self.result = gui.add_markdown("")
            self.speed_fraction = app.number(gui, "speed_fraction",
                                             "Played and exported joint speed, as a fraction of each joint's "
                                             "velocity limit")
            self.hand_speed = app.number(gui, "hand_speed", "Played and exported hand speed is at most this")
            self.export = gui.add_button_group("Export trajectory", ("JSON", "CSV"),
                                               hint="World frame, SI units; timed as set above, safe to send "
                                                    "to a real NAO as it is")

            @self.export.on_click
            @g
            def _(event) -> None:
                snapshot, solution = app.latest()
                if event.target.value == "CSV":
                    name, content = "knotfield_insertion.csv", export.trajectory_csv(snapshot, solution, app.robot)
                else:
                    name, content = "knotfield_insertion.json", export.trajectory_json(snapshot, solution, app.robot)
                event.client.send_file_download(name, content, save_immediately=True)

    def show(self, view: View, force: bool = False) -> None:
        s, solution = view.snapshot, view.solution
        rows = ["| hand | through | linking number | steps | crossing from centre | unreachable | time |",
                "|---|---|---|---|---|---|---|"]
        starts = []
        for plan in solution.plans:
            ins = plan.insertion
            distance = "–" if plan.crossing_distance is None else f"{1e3 * plan.crossing_distance:.1f} mm"
            missed = int(np.count_nonzero(~plan.reached))
            rows.append(f"| {plan.side} ({'+' if plan.sign > 0 else '−'}I) | {'yes' if ins.passed_through else 'no'}"
                        f" | {ins.linking_number} | {ins.steps} ({ins.stop_reason.value}) | {distance}"
                        f" | {missed} of {len(plan.reached)} | {plan.trajectory.duration:.2f} s |")
            where = "dragged (green marker)" if plan.side in s.moved_starts else "ready point (green marker)"
            if plan.start_error > POSITION_TOLERANCE:
                where += f", out of reach: the hand starts {1e3 * plan.start_error:.0f} mm from it"
            starts.append(f"{plan.side}: {where}")
        self.readout.content = "\n".join(rows)
        self.start.content = "**Start** · " + " · ".join(starts)
        playing = view.motion.mode == "play"
        self.play.label = "Stop" if playing else "Play insertion"
        self.play.icon = viser.Icon.PLAYER_STOP if playing else viser.Icon.PLAYER_PLAY
        self.result.content = view.motion.reports.get("play", "")
        self.speed_fraction.show(s.speed_fraction, force)
        self.hand_speed.show(s.hand_speed, force)
