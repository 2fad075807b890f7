"""``python -m app.timeline.demo --port N``: the browser app with the timeline panel wired in.

Until ``knotfield serve`` wires the panel itself, this starts the real app
(``app.serve.start``) and adds :func:`~app.timeline.add_timeline_panel` to it.
``--bare`` serves only the robot and the panel (no app), e.g. while the app is
being changed. Prints ``ready at http://...`` once it serves.
"""

from __future__ import annotations

import argparse
import sys
import time


def start_bare(host: str = "127.0.0.1", port: int = 0):
    """A server with the robot (ViserUrdf under ``/robot``) and the panel; returns ``(server, panel)``."""
    import viser
    from viser.extras import ViserUrdf

    import robots

    from .panel import add_timeline_panel

    robot = robots.load_nao()
    server = viser.ViserServer(host=host, port=port, verbose=False)
    server.scene.set_up_direction("+z")
    position, wxyz = robot.root_placement()
    server.scene.add_frame("/robot", show_axes=False, position=position, wxyz=wxyz)
    urdf = ViserUrdf(server, urdf_or_path=robot.urdf_path, root_node_name="/robot")

    def set_q(q) -> None:
        with server.atomic():
            urdf.update_cfg(q)

    set_q(robot.neutral())
    server.initial_camera.position = (0.62, -0.52, 0.58)
    server.initial_camera.look_at = (0.12, 0.0, 0.33)
    return server, add_timeline_panel(server, robot, set_q)


def start_app(host: str = "127.0.0.1", port: int = 0):
    """The real app (``app.serve.start``) plus the panel; returns ``(server, panel, app)``."""
    from app.serve import start

    from .panel import add_timeline_panel

    server, app = start(host, port)
    panel = add_timeline_panel(server, app.robot, set_robot_q=app.scene.set_robot)
    return server, panel, app


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m app.timeline.demo", description=__doc__.splitlines()[0])
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=0, help="TCP port (0: any free port)")
    parser.add_argument("--bare", action="store_true", help="only the robot and the timeline panel")
    args = parser.parse_args(argv)
    app = None
    if args.bare:
        server, panel = start_bare(args.host, args.port)
    else:
        server, panel, app = start_app(args.host, args.port)
    print(f"timeline demo: ready at http://127.0.0.1:{server.get_port()} (Ctrl-C to stop)", flush=True)
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        pass
    finally:
        panel.close()
        if app is not None:
            app.close()
        server.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
