"""Who may drive the app: only its own pages, and beyond loopback only with the token.

A browser lets any web page open a websocket to ``ws://127.0.0.1:8080``; the
server sees where the page came from only in the handshake's ``Origin``
header. Without a check, any page the user has open could arm a real robot
(cross-site websocket hijacking). So, like Jupyter's server:

- a websocket handshake whose ``Origin`` is not one of the server's own
  addresses (or an ``--allow-origin``) is refused with 403;
- on loopback the own addresses are exactly ``http://127.0.0.1:PORT``,
  ``http://localhost:PORT`` and ``http://[::1]:PORT``; a page served under any
  other name (DNS rebinding: ``evil.example`` resolving to 127.0.0.1) is foreign;
- bound beyond loopback (``--host 0.0.0.0``, the container) every request
  must also carry the token, printed in the URL at start (``/?token=...``).
  The page request with a valid token sets an HttpOnly, SameSite=Strict cookie,
  because viser's client opens its websocket at the page's URL without the
  query; scripts may instead send ``?token=`` or ``Authorization: token ...``.

A handshake without ``Origin`` does not come from a browser page (browsers
always send it), so on loopback it is accepted: local scripts and tests.

viser 1.1.1 has no public hook for the handshake. :func:`install` wraps the
``process_request`` that viser passes to ``websockets.asyncio.server.serve``
while (and only while) a ``ViserServer`` starts, and fails closed: if viser
did not go through that call, the server is stopped and an error raised.
"""

from __future__ import annotations

import contextlib
import hmac
import http
import ipaddress
import secrets
import threading
import urllib.parse
from collections.abc import Iterator
from dataclasses import dataclass

import viser
import websockets.asyncio.server

VISER_VERSION = "1.1.1"  # the version whose handshake path :func:`install` is written and tested for
TOKEN_COOKIE = "knotfield-token"
_PATCH_LOCK = threading.Lock()


def is_loopback(host: str) -> bool:
    """Whether binding ``host`` reaches only this machine."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def normalise_origin(origin: str) -> str:
    """``scheme://host[:port]`` in lower case, the default port left out, or ValueError."""
    parts = urllib.parse.urlsplit(origin.strip())
    if parts.scheme not in ("http", "https") or not parts.hostname or parts.path not in ("", "/") \
            or parts.query or parts.username:
        raise ValueError(f"not an origin: {origin!r} (expected scheme://host[:port], e.g. http://lab.example:8080)")
    port = parts.port
    host = parts.hostname.lower()
    netloc = f"[{host}]" if ":" in host else host
    if port is not None and port != {"http": 80, "https": 443}[parts.scheme]:
        netloc += f":{port}"
    return f"{parts.scheme}://{netloc}"


def check_token(token: str) -> str:
    """``token`` if it can travel in a URL and a cookie as it is (8-128 of A-Z a-z 0-9 - _ . ~), else ValueError."""
    if not (8 <= len(token) <= 128 and all(c.isascii() and (c.isalnum() or c in "-_.~") for c in token)):
        raise ValueError("a token must be 8 to 128 characters of A-Z, a-z, 0-9, '-', '_', '.', '~'")
    return token


def new_token() -> str:
    """A fresh random token (32 url-safe characters)."""
    return secrets.token_urlsafe(24)


@dataclass(frozen=True)
class AccessPolicy:
    """What a request must show to be served.

    Attributes:
        host: The address the server binds.
        port: The port it serves on (the real one, not 0).
        allowed_origins: Extra origins allowed to open the websocket (``--allow-origin``), normalised.
        token: Required on every request when set (always set beyond loopback).
    """

    host: str
    port: int
    allowed_origins: tuple[str, ...] = ()
    token: str | None = None

    def __post_init__(self) -> None:
        if self.token is None and not is_loopback(self.host):
            raise ValueError(f"serving on {self.host} (beyond loopback) needs a token")
        object.__setattr__(self, "allowed_origins", tuple(normalise_origin(o) for o in self.allowed_origins))

    @property
    def own_origins(self) -> frozenset[str]:
        """Origins of pages this server itself serves under its loopback names (or its bound address)."""
        names = ["127.0.0.1", "localhost", "[::1]"] if is_loopback(self.host) or self.host in ("", "0.0.0.0", "::") \
            else [f"[{self.host}]" if ":" in self.host else self.host]
        return frozenset(normalise_origin(f"http://{name}:{self.port}") for name in names)

    def url(self, host: str | None = None) -> str:
        """The URL to open (with the token when one is required)."""
        host = host or ("127.0.0.1" if self.host in ("", "0.0.0.0", "::") else self.host)
        netloc = f"[{host}]" if ":" in host and not host.startswith("[") else host
        query = f"/?token={self.token}" if self.token else ""
        return f"http://{netloc}:{self.port}{query}"

    def refusal(self, headers, path: str, websocket: bool) -> str | None:
        """Why a request is refused (None: serve it). ``headers``: the request's HTTP headers."""
        if websocket:
            origin = headers.get("Origin")
            if origin is not None and not self._origin_allowed(origin, headers.get("Host", "")):
                return (f"websocket from origin {origin!r} refused: only this server's own pages may drive it "
                        "(start with --allow-origin ORIGIN for a deliberate exception)")
        if self.token is not None and not self._has_token(headers, path):
            return "a token is required: open the URL printed when knotfield serve started (…/?token=…)"
        return None

    def sets_cookie(self, path: str) -> bool:
        """Whether the response to ``path`` should store the token in the browser (a page opened with it)."""
        return self.token is not None and _query_token(path) is not None

    def cookie(self) -> str:
        return f"{TOKEN_COOKIE}={self.token}; HttpOnly; SameSite=Strict; Path=/"

    def _origin_allowed(self, origin: str, host_header: str) -> bool:
        try:
            origin = normalise_origin(origin)
        except ValueError:
            return False
        if origin in self.allowed_origins or origin in self.own_origins:
            return True
        # Beyond loopback the server has names we cannot list (LAN address, container port mapping):
        # a page of the same origin is ours. The token, not the name, authenticates there.
        beyond = not is_loopback(self.host)
        return beyond and bool(host_header) and origin.split("://", 1)[1] == host_header.lower()

    def _has_token(self, headers, path: str) -> bool:
        offered = [_query_token(path)]
        authorization = headers.get("Authorization", "")
        if authorization.lower().startswith("token "):
            offered.append(authorization[6:].strip())
        for cookie in headers.get_all("Cookie") if hasattr(headers, "get_all") else [headers.get("Cookie", "")]:
            for item in cookie.split(";"):
                name, _, value = item.strip().partition("=")
                if name == TOKEN_COOKIE:
                    offered.append(value)
        assert self.token is not None
        return any(t is not None and hmac.compare_digest(t.encode(), self.token.encode()) for t in offered)


def _query_token(path: str) -> str | None:
    values = urllib.parse.parse_qs(urllib.parse.urlsplit(path).query).get("token")
    return values[-1] if values else None


class _Gate:
    """The ``process_request`` put in front of viser's: refuse, or pass on (adding the cookie)."""

    def __init__(self, policy: AccessPolicy, viser_process_request) -> None:
        self.policy = policy
        self.viser_process_request = viser_process_request

    def __call__(self, connection, request):
        try:
            websocket = request.headers.get("Upgrade", "").lower() == "websocket"
            reason = self.policy.refusal(request.headers, request.path, websocket)
        except Exception as error:  # e.g. a header given twice: refuse, never serve on a guess  # noqa: BLE001
            return connection.respond(http.HTTPStatus.BAD_REQUEST, f"malformed request: {error}\n")
        if reason is not None:
            return connection.respond(http.HTTPStatus.FORBIDDEN, reason + "\n")
        response = self.viser_process_request(connection, request) if self.viser_process_request else None
        if response is not None and self.policy.sets_cookie(request.path):
            response.headers["Set-Cookie"] = self.policy.cookie()
        return response


@contextlib.contextmanager
def install(policy_for_port) -> Iterator[list]:
    """Guard the handshakes of the ``ViserServer`` created inside this block.

    ``policy_for_port(port) -> AccessPolicy`` is asked once viser has picked its
    port. Yields a list that holds the policy once installed; raises
    RuntimeError after the block if viser never went through the hook.
    """
    if viser.__version__ != VISER_VERSION:
        raise RuntimeError(f"knotfield's websocket origin check is written for viser {VISER_VERSION}, "
                           f"found {viser.__version__}: install viser=={VISER_VERSION}")
    installed: list[AccessPolicy] = []
    original = websockets.asyncio.server.serve

    def serve(handler, host=None, port=None, *args, process_request=None, **kwargs):
        policy = policy_for_port(port)
        installed.append(policy)
        return original(handler, host, port, *args, process_request=_Gate(policy, process_request), **kwargs)

    with _PATCH_LOCK:
        websockets.asyncio.server.serve = serve
        try:
            yield installed
        finally:
            websockets.asyncio.server.serve = original
    if not installed:
        raise RuntimeError(f"viser {viser.__version__} did not start its websocket through "
                           "websockets.asyncio.server.serve: the origin check is not in place, refusing to serve")


def start_server(host: str, port: int, allowed_origins=(), token: str | None = None,
                 **viser_options) -> tuple[viser.ViserServer, AccessPolicy]:
    """A ``ViserServer`` on ``host:port`` whose every request passes :class:`AccessPolicy`.

    ``token`` defaults to a fresh one beyond loopback (None on loopback).
    With ``port=0`` the OS picks a port; the policy learns it from the bound socket.
    """
    if token is None and not is_loopback(host):
        token = new_token()
    checked = AccessPolicy(host, port, tuple(allowed_origins), token)  # bad origins raise here, not in viser's thread

    def policy_for_port(requested: int) -> AccessPolicy:
        return _LatePortPolicy(host, requested, checked.allowed_origins, token)

    with install(policy_for_port) as installed:
        server = viser.ViserServer(host=host, port=port, **viser_options)
    policy = installed[-1]
    assert isinstance(policy, _LatePortPolicy)
    policy.bind(server.get_port())
    return server, policy


class _LatePortPolicy(AccessPolicy):
    """An :class:`AccessPolicy` whose port is filled in once the socket is bound (``port=0``)."""

    def bind(self, port: int) -> None:
        object.__setattr__(self, "port", int(port))
