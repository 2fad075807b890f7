"""``knotfield serve``: start the browser app (viser) and serve until Ctrl-C.

Binds 127.0.0.1 unless ``--host`` says otherwise. A busy port is reported
(exit status 2), never silently replaced by another one; ``--port 0`` takes
any free port and prints it.
"""

from __future__ import annotations

import argparse
import socket
import sys
import time


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--host", default="127.0.0.1",
                        help="interface to bind (default 127.0.0.1; 0.0.0.0 for every interface)")
    parser.add_argument("--port", type=int, default=8080, help="TCP port (default 8080; 0 = any free port)")
    parser.add_argument("--urdf", default=None, help="robot URDF (default: the project's NAO model)")
    parser.add_argument("--package-dir", action="append", default=[], metavar="DIR",
                        help="where package:// URIs of --urdf resolve (a folder holding the packages; repeatable)")
    from .robot_cli import add_robot_option

    add_robot_option(parser)


def port_is_free(host: str, port: int) -> bool:
    """Whether ``host:port`` can be bound now (as the server will: address reuse on)."""
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((host, port))
        except OSError:
            return False
    return True


def start(host: str = "127.0.0.1", port: int = 8080, urdf: str | None = None, package_dirs=(),
          robot_url: str | None = None, speed_fraction: float = 0.25, max_jump: float = 0.5):
    """Start the server and the app; returns ``(server, app)``.

    Raises OSError on a busy port and ``robots.RobotModelError`` (a ValueError)
    for a missing or malformed robot description.
    """
    import viser

    import robots

    from .viewer import App

    if port != 0 and not port_is_free(host, port):
        raise OSError(f"port {port} on {host} is already in use; pick another with --port (or --port 0)")
    robot = robots.load_nao(urdf, package_dirs=package_dirs)
    server = viser.ViserServer(host=host, port=port, label="knotfield", verbose=False)
    if port != 0 and server.get_port() != port:  # lost a race for the port: never serve elsewhere silently
        server.stop()
        raise OSError(f"port {port} on {host} was taken while starting; pick another with --port")
    try:
        app = App(server, robot)
        from .robot_panel import add_robot_panel
        from .timeline import add_timeline_panel

        app.robot_panel = add_robot_panel(server, lambda: robot.to_cfg(app.state.snapshot().q), url=robot_url,
                                          speed_fraction=speed_fraction, max_jump=max_jump)
        app.timeline = add_timeline_panel(server, robot, set_robot_q=app.scene.set_robot)
        from .share.gui import add_insertion_share

        app.share = add_insertion_share(server, app)  # Export insertion replay (.zip)
        if not app.worker.wait(timeout=60.0):  # the first recompute also warms the compiled kernels
            raise RuntimeError("the first recompute did not finish within 60 s")
    except BaseException:
        server.stop()
        raise
    return server, app


def run(args: argparse.Namespace) -> int:
    from .robot_cli import robot_option_error

    if error := robot_option_error(args):
        print(f"knotfield serve: {error}", file=sys.stderr)
        return 2
    started = time.perf_counter()
    try:
        server, app = start(args.host, args.port, args.urdf, args.package_dir, args.robot, args.speed_fraction,
                            args.max_jump)
    except (OSError, ValueError) as error:
        print(f"knotfield serve: {error}", file=sys.stderr)
        return 2
    url_host = "127.0.0.1" if args.host in ("0.0.0.0", "") else args.host
    print(f"knotfield serve: ready in {time.perf_counter() - started:.1f} s at "
          f"http://{url_host}:{server.get_port()} (Ctrl-C to stop)", flush=True)
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        print("knotfield serve: stopping", flush=True)
    finally:
        app.timeline.close()
        app.robot_panel.close()
        app.close()
        server.stop()
    return 0
