"""`lcil serve` against hostile requests: deep nesting, huge bodies, stalled and trickling
clients, foreign `Host` and `Origin`. Each gets a clear 4xx answer or a closed connection, and
the server goes on answering its own page."""

from __future__ import annotations

import http.client
import json
import socket
import threading
import time
from collections.abc import Iterator

import pytest

from lcil import Policy
from lcil.drive.server import DriveApp, make_server

pytestmark = pytest.mark.usefixtures("one_torch_thread")

WAIT = 60.0  # s a test waits for the server's answer before calling it stalled


def _start(app: DriveApp, **limits: float) -> tuple[object, int]:
    srv = make_server(app, port=0, **limits)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    return srv, srv.server_address[1]


@pytest.fixture(scope="module")
def app(pristine) -> DriveApp:
    return DriveApp(Policy.load(pristine["finished"], unknown="drop"), pristine["finished"])


@pytest.fixture(scope="module")
def port(app) -> Iterator[int]:
    srv, port = _start(app)
    yield port
    srv.shutdown()
    srv.server_close()


def _request(port: int, method: str, path: str, body: bytes | None = None, headers: dict | None = None):
    """(status, JSON body) of one request; `headers` may replace Host."""
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=WAIT)
    try:
        given = {"Content-Type": "application/json", **(headers or {})}
        conn.putrequest(method, path, skip_host="Host" in given, skip_accept_encoding=True)
        for k, v in given.items():
            conn.putheader(k, v)
        if body is not None:
            conn.putheader("Content-Length", str(len(body)))
        conn.endheaders(body)
        r = conn.getresponse()
        data = r.read()
        return r.status, json.loads(data) if data else {}
    finally:
        conn.close()


def _closed_or_answered(sock: socket.socket, deadline: float | None = None) -> bytes | None:
    """What the server sent before closing `sock` (b"" for a plain close); None if it held the
    connection open until `deadline` (`time.monotonic()`; default: `WAIT` from now)."""
    end = time.monotonic() + WAIT if deadline is None else deadline
    got = b""
    try:
        while True:
            sock.settimeout(max(0.1, end - time.monotonic()))
            chunk = sock.recv(4096)
            if not chunk:
                break
            got += chunk
    except TimeoutError:
        return None
    except OSError:  # reset by the server
        pass
    return got


def test_deeply_nested_body_gets_a_clear_error(port):
    for body in (b"[" * 4000, b'{"sentence": ' + b"[" * 4000 + b"]" * 4000 + b"}"):
        status, data = _request(port, "POST", "/drive", body)
        assert status == 400 and "nested deeper" in data["error"]
    assert _request(port, "GET", "/info")[0] == 200


def test_huge_body_is_refused_as_too_large(port):
    status, data = _request(port, "POST", "/drive", b'{"sentence": "' + b"a" * 50_000 + b'"}')
    assert status == 413 and "at most" in data["error"]
    # A length announced but never sent: refused from the header alone.
    with socket.create_connection(("127.0.0.1", port)) as s:
        s.sendall(
            f"POST /drive HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nContent-Type: application/json\r\n"
            "Content-Length: 1000000000\r\n\r\n{".encode()
        )
        answer = _closed_or_answered(s)
    assert answer is not None and answer.startswith(b"HTTP/1.0 413")


def test_stalled_clients_are_disconnected_and_the_page_still_answers(port):
    stalled = [socket.create_connection(("127.0.0.1", port)) for _ in range(40)]
    try:
        for s in stalled:
            s.sendall(b"POST /drive HTTP/1.1\r\nHost: 127.0.0.1\r\n")  # and then nothing
        deadline = time.monotonic() + WAIT  # one wait for all of them
        answers = [_closed_or_answered(s, deadline) for s in stalled]
    finally:
        for s in stalled:
            s.close()
    assert all(a is not None for a in answers), f"{answers.count(None)} of 40 stalled clients still held"
    assert _request(port, "GET", "/info")[0] == 200


def test_trickling_client_is_cut_off(app):
    srv, port = _start(app, idle_timeout=2.0, request_deadline=3.0)
    try:
        with socket.create_connection(("127.0.0.1", port)) as s:
            s.sendall(b"GET /info HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ")
            cut = False
            for _ in range(int(WAIT)):  # a byte a second: never silent for the idle timeout
                try:
                    s.sendall(b"a")
                except OSError:
                    cut = True
                    break
                s.settimeout(1.0)
                try:
                    if s.recv(1) == b"":
                        cut = True
                        break
                except TimeoutError:
                    pass
                except OSError:
                    cut = True
                    break
        assert cut, "a client sending a byte a second kept its connection"
    finally:
        srv.shutdown()
        srv.server_close()


@pytest.mark.parametrize("host", ["evil.example", f"evil.example:{0}", "rebound.attacker.test:8765"])
def test_foreign_host_is_refused(port, host):
    host = host.replace(":0", f":{port}")
    status, data = _request(port, "GET", "/info", headers={"Host": host})
    assert status == 403 and "Host" in data["error"]
    status, data = _request(port, "POST", "/drive", b'{"sentence": "turn left"}', headers={"Host": host})
    assert status == 403


def test_own_host_names_are_served(port):
    for host in (f"127.0.0.1:{port}", f"localhost:{port}"):
        assert _request(port, "GET", "/info", headers={"Host": host})[0] == 200


@pytest.mark.parametrize("origin", ["http://evil.example", "null", "https://127.0.0.1:1", "http://localhost:1"])
def test_foreign_origin_cannot_drive(port, origin):
    status, data = _request(port, "POST", "/drive", b'{"sentence": "turn left"}', headers={"Origin": origin})
    assert status == 403 and origin in data["error"]


def test_own_origin_is_served(port):
    # An empty sentence: refused by the driving itself, so the origin was let through.
    status, data = _request(port, "POST", "/drive", b'{"sentence": ""}', headers={"Origin": f"http://127.0.0.1:{port}"})
    assert status == 400 and "at least one word" in data["error"]


def test_form_post_a_foreign_page_may_send_unasked_is_refused(port):
    # text/plain needs no CORS preflight: any page could send it without the browser asking.
    status, data = _request(
        port, "POST", "/drive", b'{"sentence": "turn left"}', headers={"Content-Type": "text/plain"}
    )
    assert status == 415 and "application/json" in data["error"]


def test_nesting_depth_ignores_brackets_in_strings():
    from lcil.drive.server import nesting_depth

    assert nesting_depth('{"sentence": "[[[[[[[[ {{{{"}') == 1
    assert nesting_depth('{"a": [[1], {"b": [2]}]}') == 4  # object, array, object, array
    assert nesting_depth('"\\"[["') == 0
