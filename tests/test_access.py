"""Only the app's own pages may drive it: real websocket handshakes against a real viser server.

A page on any other origin (an open tab on evil.example, or evil.example
resolving to 127.0.0.1) is refused with 403 before viser sees the
connection; beyond loopback every request also needs the token.
"""

from __future__ import annotations

import http.server
import socket
import threading
import urllib.error
import urllib.request
from pathlib import Path

import pytest
import viser
import websockets.asyncio.server
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from app.access import VISER_VERSION, AccessPolicy, install, normalise_origin, start_server
from tests.waiting import wait_for

SUBPROTOCOL = f"viser-v{viser.__version__}"


def handshake(port: int, path: str = "/", **options) -> str:
    """'accepted' once the server sent its first message, else 'refused <status>: <reason>'."""
    try:
        with connect(f"ws://127.0.0.1:{port}{path}", subprotocols=[SUBPROTOCOL], open_timeout=10, **options) as ws:
            ws.recv(timeout=10)
            return "accepted"
    except InvalidStatus as error:
        return f"refused {error.response.status_code}: {bytes(error.response.body).decode()}"


@pytest.fixture
def loopback():
    server, policy = start_server("127.0.0.1", 0, allowed_origins=["https://lab.example:8443"], verbose=False)
    yield server, policy
    server.stop()


@pytest.fixture
def beyond_loopback():
    server, policy = start_server("0.0.0.0", 0, verbose=False)
    yield server, policy
    server.stop()


def test_the_check_is_pinned_to_the_viser_it_was_written_for():
    assert viser.__version__ == VISER_VERSION


def test_a_foreign_origin_is_refused_and_the_own_origins_accepted(loopback):
    port = loopback[0].get_port()
    refused = handshake(port, origin="http://evil.example")
    assert refused.startswith("refused 403") and "only this server's own pages" in refused
    for own in (f"http://127.0.0.1:{port}", f"http://localhost:{port}", f"http://[::1]:{port}"):
        assert handshake(port, origin=own) == "accepted", own
    assert handshake(port, origin="https://lab.example:8443") == "accepted"  # --allow-origin
    assert handshake(port) == "accepted"  # no Origin: not a browser page (local scripts, tests)


def test_a_rebound_name_is_foreign_on_loopback(loopback):
    """DNS rebinding: evil.example resolving to 127.0.0.1 makes Origin and Host agree; still refused."""
    port = loopback[0].get_port()
    with socket.create_connection(("127.0.0.1", port)) as rebound:  # the name resolved to us
        try:
            with connect(f"ws://evil.example:{port}/", sock=rebound, origin=f"http://evil.example:{port}",
                         subprotocols=[SUBPROTOCOL], open_timeout=10):
                result = "accepted"
        except InvalidStatus as error:
            result = f"refused {error.response.status_code}"
    assert result == "refused 403"
    for near_miss in (f"http://127.0.0.1:{port + 1}", f"https://127.0.0.1:{port}", "null", "http://127.0.0.1"):
        assert handshake(port, origin=near_miss).startswith("refused 403"), near_miss


def test_beyond_loopback_a_missing_or_wrong_token_is_refused(beyond_loopback):
    server, policy = beyond_loopback
    port = server.get_port()
    own = f"http://127.0.0.1:{port}"
    assert policy.token and len(policy.token) >= 32
    assert "a token is required" in handshake(port, origin=own)
    assert handshake(port, f"/?token={'x' * 32}", origin=own).startswith("refused 403")
    assert handshake(port, f"/?token={policy.token}", origin=own) == "accepted"
    assert handshake(port, origin=own, additional_headers={"Authorization": f"token {policy.token}"}) == "accepted"
    cookie = {"Cookie": f"knotfield-token={policy.token}"}
    assert handshake(port, origin=own, additional_headers=cookie) == "accepted"
    assert handshake(port, origin="http://evil.example", additional_headers=cookie).startswith("refused 403")


def test_beyond_loopback_the_page_needs_the_token_and_then_sets_the_cookie(beyond_loopback):
    server, policy = beyond_loopback
    port = server.get_port()
    with pytest.raises(urllib.error.HTTPError) as refused:
        urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=10)
    assert refused.value.code == 403
    page = urllib.request.urlopen(policy.url(), timeout=10)
    assert page.status == 200 and b"<html" in page.read(2000).lower()
    cookie = page.headers["Set-Cookie"]
    assert cookie.startswith(f"knotfield-token={policy.token};")
    assert "HttpOnly" in cookie and "SameSite=Strict" in cookie
    assert policy.url() == f"http://127.0.0.1:{port}/?token={policy.token}"


def test_the_hook_is_removed_after_start_and_fails_closed_without_viser():
    original = websockets.asyncio.server.serve
    with pytest.raises(RuntimeError, match="origin check is not in place"):
        with install(lambda port: AccessPolicy("127.0.0.1", port)):
            pass  # no ViserServer started here
    assert websockets.asyncio.server.serve is original
    server, _ = start_server("127.0.0.1", 0, verbose=False)
    server.stop()
    assert websockets.asyncio.server.serve is original


def test_origins_are_validated():
    assert normalise_origin("HTTP://Lab.Example:80/") == "http://lab.example"
    assert normalise_origin("https://lab.example:8443") == "https://lab.example:8443"
    for bad in ("lab.example", "ftp://lab.example", "http://lab.example/path", "http://user@lab.example", "*"):
        with pytest.raises(ValueError, match="not an origin"):
            normalise_origin(bad)
    with pytest.raises(ValueError, match="needs a token"):
        AccessPolicy("0.0.0.0", 8080)


@pytest.mark.browser
def test_a_page_from_another_origin_cannot_drive_the_app(loopback, request, tmp_path: Path):
    """A real page on another origin (another port of 127.0.0.1) opens a websocket to the app: refused."""
    from app.screenshot import CHROMIUM

    if not Path(CHROMIUM).exists():
        pytest.skip(f"Debian chromium is not installed at {CHROMIUM}")
    server = loopback[0]
    port = server.get_port()
    (tmp_path / "index.html").write_text(f"""<!doctype html><script>
      const ws = new WebSocket("ws://127.0.0.1:{port}/", ["{SUBPROTOCOL}"]);
      ws.onopen = () => document.title = "opened";
      ws.onerror = () => document.title = "refused";
    </script>""")
    handler = lambda *a: http.server.SimpleHTTPRequestHandler(*a, directory=str(tmp_path))  # noqa: E731
    foreign = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=foreign.serve_forever, daemon=True).start()
    browser = request.getfixturevalue("browser")
    page = browser.new_page()
    try:
        page.goto(f"http://127.0.0.1:{foreign.server_address[1]}/index.html")
        page.wait_for_function("document.title !== ''", timeout=20_000)
        assert page.title() == "refused" and len(server.get_clients()) == 0
        page.goto(f"http://127.0.0.1:{port}/")  # the app's own page connects
        assert wait_for(lambda: len(server.get_clients()) == 1, 30.0) is not None
    finally:
        page.close()
        foreign.shutdown()
