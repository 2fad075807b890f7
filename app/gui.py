"""The GUI panels: loop, controller (α, β, γ), field lines, insertion, live
mode, teleoperation and export.

Callbacks are small: they hand the new value to the :class:`~app.viewer.App`
(which updates the state and signals the worker) and never compute. Every
callback is wrapped by ``App.guarded`` so an error becomes a notification.
"""

from __future__ import annotations

import numpy as np
import viser

from field import PRESETS

from . import state as S
from .scene import colormap
from .solve import Solution
from .state import Snapshot


def legend_image(width: int = 256, height: int = 14) -> np.ndarray:
    """The field-line colour bar, low |B| on the left (RGB uint8)."""
    row = colormap(np.linspace(0.0, 1.0, width))
    return np.repeat(row[None], height, axis=0)


class Panels:
    """Builds every GUI element on ``server.gui`` (shared by all browsers) and wires it to ``app``."""

    def __init__(self, server: viser.ViserServer, app) -> None:
        gui = server.gui
        st = app.state
        g = app.guarded
        gui.configure_theme(control_width="large")
        self.status = gui.add_markdown("**knotfield**: starting…")

        with gui.add_folder("Loop"):
            self.preset = gui.add_dropdown("Preset", PRESETS, initial_value=st.preset,
                                           hint="Shape presets scaled to NAO, in front of its chest")
            self.n = gui.add_number("Resolution n", st.n, min=S.N_RANGE[0], max=S.N_RANGE[1], step=1,
                                    hint="Vertices of the loop polyline")
            self.points = gui.add_button_group("Control points", ("Add", "Remove"))
            self.export_loop = gui.add_button("Export loop (JSON)", icon=viser.Icon.DOWNLOAD)
            self.import_loop = gui.add_upload_button("Import loop (JSON)", icon=viser.Icon.UPLOAD,
                                                     mime_type="application/json")

        with gui.add_folder("Controller"):
            self.alpha = gui.add_slider("α (in-plane)", *S.ALPHA_RANGE, 0.01, st.alpha,
                                        hint="Weight of the field parallel to the loop's plane")
            self.beta = gui.add_slider("β (normal)", *S.BETA_RANGE, 0.01, st.beta,
                                       hint="Weight of the field normal to the loop's plane")
            self.gamma = gui.add_slider("γ step [m]", *S.GAMMA_RANGE, 0.0005, st.gamma,
                                        hint="Hand step length per control tick")
            self.max_steps = gui.add_slider("Step limit", *S.STEPS_RANGE, 10, st.max_steps)
            self.arm = gui.add_dropdown("Arm", S.ARMS, initial_value=st.arm,
                                        hint="'both': the hands approach from opposite sides (hand-over)")
            self.current = gui.add_dropdown("Current (side)", S.CURRENTS, initial_value=st.current,
                                            hint="Reversing the current makes the hand pass from the other side")

        with gui.add_folder("Field lines"):
            self.show_lines = gui.add_checkbox("Show field lines", st.show_lines)
            self.line_count = gui.add_slider("Lines", *S.LINES_RANGE, 1, st.line_count)
            gui.add_image(legend_image(), label="log |B|", format="png")
            self.legend = gui.add_markdown("")

        with gui.add_folder("Insertion"):
            self.readout = gui.add_markdown("")
            self.play = gui.add_button("Play insertion", icon=viser.Icon.PLAYER_PLAY)
            self.export = gui.add_button_group("Export trajectory", ("JSON", "CSV"))

        with gui.add_folder("Live mode", expand_by_default=False):
            self.live = gui.add_button("Start live mode", icon=viser.Icon.PLAYER_PLAY)
            self.noise = gui.add_checkbox("Isotropic noise", False)
            self.noise_sigma = gui.add_slider("σ iso [m]", 0.0, 0.01, 0.0005, 0.002)
            self.cylindrical = gui.add_checkbox("Cylindrical noise", False)
            self.cylindrical_sigma = gui.add_slider("σ cyl [m]", 0.0, 0.01, 0.0005, 0.002)
            self.wave = gui.add_checkbox("Cosine wave", True)
            self.wave_ratio = gui.add_slider("Wave amplitude / radius", 0.0, 0.5, 0.01, 0.2)
            self.motion = gui.add_checkbox("Translation / rotation", False)
            self.motion_amplitude = gui.add_slider("Translation [m]", 0.0, 0.05, 0.001, 0.02)
            self.motion_angle = gui.add_slider("Rotation [rad]", 0.0, 0.5, 0.01, 0.2)
            self.live_readout = gui.add_markdown("")

        with gui.add_folder("Teleoperation", expand_by_default=False):
            self.teleop = gui.add_checkbox("Drag hand targets", False,
                                           hint="Show a target per hand; the arm follows through IK")
            self.left_hand = gui.add_button_group("Left hand", ("Open", "Close"))
            self.right_hand = gui.add_button_group("Right hand", ("Open", "Close"))
            self.follow = gui.add_button("Follow field", hint="Hand the target to the field controller")
            self.reset = gui.add_button("Reset pose")
            self.joints = gui.add_markdown("")

        # ---------------------------------------------------------- callbacks
        for handle, name in ((self.alpha, "alpha"), (self.beta, "beta"), (self.gamma, "gamma"),
                             (self.max_steps, "max_steps"), (self.n, "n"), (self.line_count, "line_count"),
                             (self.show_lines, "show_lines"), (self.arm, "arm"), (self.current, "current")):
            handle.on_update(g(lambda event, name=name: app.set(**{name: event.target.value})))
        self.preset.on_update(g(lambda event: app.apply_preset(event.target.value)))
        self.points.on_click(g(lambda event: app.add_point() if event.target.value == "Add" else app.remove_point()))
        self.export_loop.on_click(g(lambda event: app.download_loop(event.client)))
        self.import_loop.on_upload(g(lambda event: app.upload_loop(event.client, event.target.value.content)))
        self.play.on_click(g(lambda event: app.play(event.client)))
        self.export.on_click(g(lambda event: app.download_trajectory(event.client, event.target.value)))
        self.live.on_click(g(lambda event: app.toggle_live(event.client)))
        self.teleop.on_update(g(lambda event: app.set_teleop(event.target.value)))
        self.left_hand.on_click(g(lambda event: app.set_hand("left", event.target.value == "Open")))
        self.right_hand.on_click(g(lambda event: app.set_hand("right", event.target.value == "Open")))
        self.follow.on_click(g(lambda event: app.follow_field(event.client)))
        self.reset.on_click(g(lambda event: app.reset_pose()))

    def disturbances(self) -> dict:
        """The live-mode disturbance amplitudes, 0 where switched off (read every live tick)."""
        return {
            "noise": self.noise_sigma.value if self.noise.value else 0.0,
            "cylindrical": self.cylindrical_sigma.value if self.cylindrical.value else 0.0,
            "wave": self.wave_ratio.value if self.wave.value else 0.0,
            "translation": self.motion_amplitude.value if self.motion.value else 0.0,
            "rotation": self.motion_angle.value if self.motion.value else 0.0,
        }

    # ------------------------------------------------------------ readouts
    def show(self, snapshot: Snapshot, solution: Solution, legend: tuple[float, float], total_ms: float,
             robot) -> None:
        """Readouts of one recompute (text only; called by the worker); ``legend``: |B| range [T]."""
        self.status.content = (f"**Recompute** {total_ms:.1f} ms · loop n = {solution.loop.n}, "
                               f"{len(snapshot.control_points)} control points")
        lo, hi = legend
        self.legend.content = (f"|B| from {lo:.2e} T (violet) to {hi:.2e} T (yellow), log scale"
                               if len(solution.segments) else "field lines hidden")
        rows = ["| hand | through | steps | crossing from centre | unreachable |", "|---|---|---|---|---|"]
        for plan in solution.plans:
            ins = plan.insertion
            distance = "–" if plan.crossing_distance is None else f"{1e3 * plan.crossing_distance:.1f} mm"
            missed = int(np.count_nonzero(~plan.reached))
            rows.append(f"| {plan.side} ({'+' if plan.sign > 0 else '−'}I) | {'yes' if ins.passed_through else 'no'}"
                        f" | {ins.steps} ({ins.stop_reason.value}) | {distance} | {missed} of {len(plan.reached)} |")
        self.readout.content = "\n".join(rows)
        self.joints.content = joint_table(robot, snapshot.q)


def joint_table(robot, q: np.ndarray) -> str:
    """Markdown table of the arm and hand joints: angle and limits [rad]."""
    names = [*robot.arm_joint_names("left"), "LHand", *robot.arm_joint_names("right"), "RHand"]
    index = {name: i for i, name in enumerate(robot.joint_names)}
    rows = ["| joint | angle [rad] | limits [rad] |", "|---|---|---|"]
    for name in names:
        if name in index and len(q):
            i = index[name]
            lo, hi = robot.limits[i]
            rows.append(f"| {name} | {q[i]:+.3f} | {lo:+.2f} … {hi:+.2f} |")
    return "\n".join(rows)
