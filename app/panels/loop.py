"""The Loop panel: preset, resolution, control points (add, remove, reset), loop export and import."""

from __future__ import annotations

import viser

from .. import export
from ..state import CUSTOM, PRESET_CHOICES
from ..uploads import add_limited_upload
from . import View


class LoopPanel:
    def __init__(self, app) -> None:
        gui, state, g = app.server.gui, app.state, app.guarded
        self.app = app
        with gui.add_folder("Loop"):
            self.preset = app.choice(
                gui.add_dropdown("Preset", PRESET_CHOICES, initial_value=state.preset,
                                 hint="Shape presets scaled to NAO, placed in front of its chest; "
                                      f"'{CUSTOM}': an imported or edited loop"),
                app.apply_preset)
            self.n = app.number(gui, "n", "Vertices of the loop polyline")

            self.points = gui.add_button_group("Control points", ("Add", "Remove"),
                                               hint="Remove takes the point marked red")

            @self.points.on_click
            @g
            def _(event) -> None:
                if event.target.value == "Add":
                    app.state.add_point()
                else:
                    app.state.remove_point()
                app.changed()

            self.removal = gui.add_markdown("")
            self.reset = gui.add_button("Reset loop", icon=viser.Icon.REFRESH,
                                        hint="The default circle in front of the chest, n = 64")

            @self.reset.on_click
            @g
            def _(event) -> None:
                app.state.reset_loop()
                app.changed()

            self.export_loop = gui.add_button("Export loop (JSON)", icon=viser.Icon.DOWNLOAD)

            @self.export_loop.on_click
            @g
            def _(event) -> None:
                snapshot = app.state.snapshot()
                event.client.send_file_download("knotfield_loop.json",
                                                export.loop_json(snapshot.control_points, snapshot.n),
                                                save_immediately=True)

            self.import_loop = add_limited_upload(
                app.server, gui, "Import loop (JSON)", export.MAX_UPLOAD_BYTES, self.on_import,
                lambda client, message: app.notify(client, "Not imported", message, error=True),
                icon=viser.Icon.UPLOAD, mime_type="application/json",
                hint=f"A knotfield loop file or a list of [x, y, z] points [m], at most {export.MAX_UPLOAD_BYTES:,} "
                     "bytes")

    def on_import(self, client, content: bytes) -> None:
        """Replace the loop by an uploaded one; a bad file leaves the loop as it is (ValueError says why)."""
        points, n = export.parse_loop(content)
        self.app.state.set_points(points)
        if n is not None:
            self.app.state.update(n=n)
        self.app.changed()
        self.app.notify(client, "Loop imported", f"{len(points)} control points" +
                        (f", n = {n}" if n is not None else ""))

    def show(self, view: View, force: bool = False) -> None:
        s = view.snapshot
        self.preset.show(s.preset, force)
        self.n.show(s.n, force)
        k = len(s.control_points)
        if k <= 3:
            self.removal.content = f"{k} control points: a loop needs at least 3, none can be removed."
        else:
            which = "the one dragged or added last" if self.app.state.selected is not None else "the last one"
            self.removal.content = f"*Remove* takes point {s.removal_index + 1} of {k} (marked red: {which})."

