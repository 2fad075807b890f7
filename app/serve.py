"""``knotfield serve``: start the browser app (viser) and serve until Ctrl-C.

Binds 127.0.0.1 unless ``--host`` says otherwise. A busy port is reported
(exit status 2), never silently replaced by another one; ``--port 0`` takes
any free port and prints it.

Only the app's own pages may drive it (:mod:`app.access`): websocket
handshakes from other origins are refused, and bound beyond loopback every
request needs the token printed in the URL at start.
"""

from __future__ import annotations

import argparse
import errno
import socket
import sys
import time


def port_number(text: str) -> int:
    """``--port``: a TCP port 0..65535 (0: any free port)."""
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a port number: {text!r}") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"port must be in 0..65535, got {port}")
    return port


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--host", default="127.0.0.1",
                        help="interface to bind (default 127.0.0.1; 0.0.0.0 for every interface, which "
                        "requires the token printed at start)")
    parser.add_argument("--port", type=port_number, default=8080,
                        help="TCP port 0..65535 (default 8080; 0 = any free port)")
    parser.add_argument("--urdf", default=None, help="robot URDF (default: the project's NAO model)")
    parser.add_argument("--package-dir", action="append", default=[], metavar="DIR",
                        help="where package:// URIs of --urdf resolve (a folder holding the packages; repeatable)")
    parser.add_argument("--allow-origin", action="append", default=[], metavar="ORIGIN",
                        help="also let pages from ORIGIN (scheme://host[:port]) drive the app; repeatable. "
                        "By default only the app's own pages may")
    parser.add_argument("--token", default=None,
                        help="the token every request must carry (default: none on loopback, a fresh random "
                        "one beyond loopback; printed in the URL)")
    from .robot_cli import add_robot_option

    add_robot_option(parser)


def bind_error(host: str, port: int) -> str | None:
    """Why ``host:port`` cannot be bound now (as the server will: address reuse on), or None."""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except (socket.gaierror, UnicodeError) as error:
        return f"cannot bind host {host!r}: not an address or name of this machine ({error})"
    family, _, _, _, address = infos[0]
    with socket.socket(family, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(address)
        except OSError as error:
            if error.errno == errno.EADDRINUSE:
                return f"port {port} on {host} is already in use; pick another with --port (or --port 0)"
            if error.errno == errno.EACCES:
                return (f"no permission to bind port {port} on {host} (ports below 1024 need root); "
                        "pick another with --port")
            if error.errno == errno.EADDRNOTAVAIL:
                return f"cannot bind host {host}: no such address on this machine"
            return f"cannot bind {host}:{port}: {error.strerror or error}"
    return None


def start(host: str = "127.0.0.1", port: int = 8080, urdf: str | None = None, package_dirs=(),
          robot_url: str | None = None, speed_fraction: float = 0.25, max_jump: float = 0.5,
          allowed_origins=(), token: str | None = None, heartbeat_timeout: float | None = None):
    """Start the server and the app; returns ``(server, app)``; ``app.access`` is the :class:`AccessPolicy`.

    Raises OSError when the address cannot be bound and ValueError for a bad
    origin or ``robots.RobotModelError`` (a ValueError) for a missing or
    malformed robot description.
    """
    from .access import check_token, normalise_origin

    origins = tuple(normalise_origin(o) for o in allowed_origins)
    if token is not None:
        check_token(token)
    if port != 0 and (error := bind_error(host, port)) is not None:
        raise OSError(error)

    import field
    import robots

    from .access import start_server
    from .viewer import App

    field.compile_in_background()  # a fresh install serves at once, from NumPy, while numba compiles

    robot = robots.load_nao(urdf, package_dirs=package_dirs)
    server, policy = start_server(host, port, origins, token, label="knotfield", verbose=False)
    if port != 0 and server.get_port() != port:  # lost a race for the port: never serve elsewhere silently
        server.stop()
        raise OSError(f"port {port} on {host} was taken while starting; pick another with --port")
    try:
        app = App(server, robot)
        app.access = policy
        from .robot_panel import add_robot_panel
        from .timeline import add_timeline_panel

        app.robot_panel = add_robot_panel(server, lambda: robot.to_cfg(app.state.snapshot().q), url=robot_url,
                                          speed_fraction=speed_fraction, max_jump=max_jump,
                                          heartbeat_timeout=heartbeat_timeout)
        app.timeline = add_timeline_panel(server, robot, set_robot_q=app.scene.set_robot)
        from .share.gui import add_insertion_share

        app.share = add_insertion_share(server, app)  # Export insertion replay (.zip)
        if not app.worker.wait(timeout=60.0):  # the scene is drawn before "ready" is printed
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
                            args.max_jump, args.allow_origin, args.token, args.heartbeat_timeout)
    except (OSError, ValueError) as error:
        print(f"knotfield serve: {error}", file=sys.stderr)
        return 2
    print(f"knotfield serve: ready in {time.perf_counter() - started:.1f} s at {app.access.url()} "
          "(Ctrl-C to stop)", flush=True)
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
