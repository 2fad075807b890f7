"""The Live mode panel: the paper's closed-loop NAO experiment, with the loop disturbed while the hand follows."""

from __future__ import annotations

import viser

from . import View


class LivePanel:
    def __init__(self, app) -> None:
        gui, state, g = app.server.gui, app.state, app.guarded
        with gui.add_folder("Live mode", expand_by_default=False):
            self.live = gui.add_button("Start live mode", icon=viser.Icon.PLAYER_PLAY,
                                       hint="Move to the start, then follow the field of the disturbed loop until "
                                            "the switching rule fires")
            self.live.on_click(g(lambda event: app.toggle_live()))
            self.switches = {}
            self.amounts = {}
            for flag, amount, label, hint in (
                ("noise", "noise_sigma", "Isotropic noise", "Gaussian noise on every loop vertex"),
                ("cylindrical", "cylindrical_sigma", "Cylindrical noise", "Noise across the rope only"),
                ("wave", "wave_ratio", "Cosine wave", "A travelling cosine wave along the loop"),
                ("motion", "translation", "Translation / rotation", "The whole loop moves and turns"),
            ):
                self.switches[flag] = app.choice(gui.add_checkbox(label, getattr(state, flag), hint=hint),
                                                 lambda value, flag=flag: app.set(**{flag: value}))
                self.amounts[amount] = app.number(gui, amount, "Amplitude")
            self.amounts["rotation"] = app.number(gui, "rotation", "Amplitude of the rotation")
            self.report = gui.add_markdown("")

    def show(self, view: View, force: bool = False) -> None:
        s = view.snapshot
        live = view.motion.mode == "live"
        self.live.label = "Stop live mode" if live else "Start live mode"
        self.live.icon = viser.Icon.PLAYER_STOP if live else viser.Icon.PLAYER_PLAY
        for name, control in (*self.switches.items(), *self.amounts.items()):
            control.show(s.live_settings[name], force)
        self.report.content = view.motion.reports.get("live", "")
