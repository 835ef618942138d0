"""Access: the token on every state-changing request, optional token for viewing, the WebSocket
origin check, bounded uploads."""

import io

import httpx
import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

TOKEN = "s3cret-token"


def test_every_state_changing_route_needs_the_token(start_server):
    srv = start_server(env={"SMASENSE_API_TOKEN": TOKEN})
    with srv.client() as c:
        schema = c.get("/openapi.json").json()
        writes = [
            (m, p) for p, item in schema["paths"].items() for m in item if m in ("post", "put", "patch", "delete")
        ]
        assert len(writes) >= 15
        for method, path in writes:
            url = path.replace("{run_id}", "1").replace("{model_id}", "1").replace("{campaign_id}", "1")
            r = c.request(method.upper(), url, json={})
            assert r.status_code == 401, (method, path, r.status_code)
        assert (
            c.post("/api/rig/output", json={"voltage": 1.0}, headers={"Authorization": "Bearer wrong"}).status_code
            == 401
        )
        ok = c.post("/api/rig/output", json={"voltage": 1.0}, headers={"Authorization": f"Bearer {TOKEN}"})
        assert ok.status_code == 200
        assert c.get("/api/rig").status_code == 200, "viewing stays open by default"
    with connect(srv.ws_url, open_timeout=10) as ws:
        assert '"hello"' in ws.recv(timeout=10)


def test_a_setting_closes_viewing_too(start_server):
    srv = start_server(env={"SMASENSE_API_TOKEN": TOKEN, "SMASENSE_TOKEN_FOR_VIEWING": "true"})
    with srv.client() as c:
        assert c.get("/api/health").status_code == 200, "health stays open for monitoring"
        assert c.get("/api/rig").status_code == 401 and c.get("/api/runs").status_code == 401
        assert c.get("/api/rig", headers={"Authorization": f"Bearer {TOKEN}"}).status_code == 200
    with pytest.raises(InvalidStatus):
        connect(srv.ws_url, open_timeout=10).close()
    with connect(srv.ws_url + f"?token={TOKEN}", open_timeout=10) as ws:
        assert '"hello"' in ws.recv(timeout=10)


def test_websocket_connections_from_a_foreign_origin_are_refused(start_server):
    srv = start_server(env={"SMASENSE_ALLOWED_ORIGINS": '["http://lab-display.local:8080"]'})
    with pytest.raises(InvalidStatus) as refused:
        connect(srv.ws_url, origin="http://evil.example", open_timeout=10).close()
    assert refused.value.response.status_code == 403
    for origin in (f"http://127.0.0.1:{srv.port}", "http://lab-display.local:8080", None):
        with connect(srv.ws_url, origin=origin, open_timeout=10) as ws:
            assert '"hello"' in ws.recv(timeout=10), origin


def test_uploads_are_bounded_and_a_refused_one_leaves_nothing(start_server):
    srv = start_server(env={"SMASENSE_MAX_UPLOAD_MB": "1"})
    big = b"t,T,theta,R\n" + b"0.0,25.0,10.0,1.8\n" * 120_000          # about 2.1 MB
    with srv.client() as c:
        before = c.get("/api/runs").json()
        r = c.post("/api/datasets", files={"file": ("big.csv", big, "text/csv")})
        assert r.status_code == 413 and "bytes" in r.json()["detail"]

        def chunks():                                                   # no Content-Length: counted as it streams
            stream = io.BytesIO(b"--b\r\nContent-Disposition: form-data; name=\"file\"; filename=\"x.csv\"\r\n\r\n"
                                + big + b"\r\n--b--\r\n")
            while block := stream.read(65536):
                yield block

        r = c.post("/api/datasets", content=chunks(), headers={"Content-Type": "multipart/form-data; boundary=b"})
        assert r.status_code == 413
        assert c.get("/api/runs").json() == before, "nothing imported"
        small = c.post(
            "/api/datasets", files={"file": ("../../etc/passwd", b"t,T,theta,R\n0,25,10,1.8\n0.05,25,10,1.8\n")}
        )
        assert small.status_code == 201, small.text
        assert small.json()["params"]["source"] == "passwd", "a file name is a label, never a path"


def test_json_bodies_are_bounded_too(shared_server):
    r = httpx.post(f"{shared_server.url}/api/runs", content=b"[" + b"1," * (9 * 2**20) + b"1]",
                   headers={"Content-Type": "application/json"}, timeout=30)
    assert r.status_code == 413


def test_a_page_from_another_origin_cannot_change_state(shared_server):
    """Issue 35: a foreign page's no-cors fetch deactivated the supervisor, and its form POST reached the
    upload parser. Both now get a 403 before any route runs; the server's own page and scripts pass."""
    foreign = {"Origin": "http://evil.example:8080", "Sec-Fetch-Site": "cross-site"}
    with shared_server.client() as c:
        before = c.get("/api/rig").json()["supervisor"]
        r = c.post("/api/thermal-models/deactivate", headers=foreign)
        assert r.status_code == 403 and "cross-origin" in r.json()["detail"]
        assert c.get("/api/rig").json()["supervisor"] == before
        form = c.post("/api/datasets", headers=foreign, files={"file": ("x.csv", b"t,T\n0,1\n", "text/csv")})
        assert form.status_code == 403
        assert c.post("/api/rig/output", json={"voltage": 0.5}, headers={"Origin": "null"}).status_code == 403
        no_origin = c.post("/api/rig/output", json={"voltage": 0.5}, headers={"Sec-Fetch-Site": "cross-site"})
        assert no_origin.status_code == 403 and "Sec-Fetch-Site" in no_origin.json()["detail"]
        host = c.base_url.netloc.decode()
        own = c.post("/api/rig/output", json={"voltage": 0.5},
                     headers={"Origin": f"http://{host}", "Sec-Fetch-Site": "same-origin"})
        assert own.status_code == 200, own.text
        assert c.get("/api/runs", headers=foreign).status_code == 200, "reading stays open to any origin"
        assert c.post("/api/rig/output", json={"voltage": 0.0}).status_code == 200, "scripts send no Origin"


def test_allowed_origins_may_write(start_server):
    srv = start_server(env={"SMASENSE_ALLOWED_ORIGINS": '["http://lab-dashboard:3000"]'})
    with srv.client() as c:
        ok = c.post("/api/rig/output", json={"voltage": 0.3}, headers={"Origin": "http://lab-dashboard:3000"})
        assert ok.status_code == 200
        assert c.post("/api/rig/output", json={"voltage": 0.3},
                      headers={"Origin": "http://other:3000"}).status_code == 403


def _ws_handshake(port: int, host: str, origin: str | None = None, path: str = "/ws/stream",
                  authorization: bytes | None = None) -> int:
    """The status of a WebSocket handshake sent by hand (a client library sets Host itself)."""
    import socket

    lines = [f"GET {path} HTTP/1.1".encode(), f"Host: {host}".encode(), b"Upgrade: websocket", b"Connection: Upgrade",
             b"Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==", b"Sec-WebSocket-Version: 13"]
    if origin:
        lines.append(f"Origin: {origin}".encode())
    if authorization:
        lines.append(b"Authorization: " + authorization)
    with socket.create_connection(("127.0.0.1", port), timeout=30) as s:
        s.sendall(b"\r\n".join(lines) + b"\r\n\r\n")
        head = b""
        while b"\r\n" not in head:
            chunk = s.recv(4096)
            if not chunk:
                break
            head += chunk
    return int(head.split(b" ", 2)[1])


def test_a_rebound_host_name_is_refused_on_rest_and_the_websocket(shared_server):
    """DNS rebinding: a page on rebind.attacker.example, its name pointed at 127.0.0.1, is its own origin
    to the browser (Origin and Host agree); the server answers only the names it serves."""
    port = shared_server.port
    rebound = {"Host": f"rebind.attacker.example:{port}", "Origin": f"http://rebind.attacker.example:{port}"}
    with shared_server.client() as c:
        before = c.get("/api/rig").json()
        for method, path, body in (("POST", "/api/rig/output", {"voltage": 3.2}),
                                   ("POST", "/api/thermal-models/deactivate", None), ("GET", "/api/rig", None)):
            r = c.request(method, path, json=body, headers=rebound)
            assert r.status_code == 400, (path, r.status_code, r.text)
            assert "allowed_hosts" in r.json()["detail"]
        after = c.get("/api/rig").json()
        assert after["supervisor"] == before["supervisor"] and after["manual_V"] == before["manual_V"]
        for host in ("localhost", f"localhost:{port}", f"127.0.0.1:{port}", f"[::1]:{port}"):
            assert c.get("/api/health", headers={"Host": host}).status_code == 200, host
    assert _ws_handshake(port, rebound["Host"], rebound["Origin"]) == 403
    assert _ws_handshake(port, f"rebind.attacker.example:{port}") == 403, "no Origin, same refusal"
    assert _ws_handshake(port, f"127.0.0.1:{port}", f"http://127.0.0.1:{port}") == 101


def test_a_token_of_any_characters_is_a_401_never_a_500_and_a_configured_host_is_answered(start_server):
    srv = start_server(env={"SMASENSE_API_TOKEN": TOKEN, "SMASENSE_TOKEN_FOR_VIEWING": "true",
                            "SMASENSE_ALLOWED_HOSTS": '["lab-pc.local"]'})
    auth = {"Authorization": f"Bearer {TOKEN}"}
    with srv.client() as c:
        own = {"Host": f"lab-pc.local:{srv.port}", "Origin": f"http://lab-pc.local:{srv.port}", **auth}
        assert c.post("/api/rig/output", json={"voltage": 0.3}, headers=own).status_code == 200
        assert c.get("/api/rig", headers={"Host": f"other.local:{srv.port}", **auth}).status_code == 400
        for value in (b"Bearer \xe9", b"Bearer \xc3\xa9", b"Bearer " + TOKEN[:-1].encode() + b"\xe9"):
            headers = {"Authorization": value}
            assert c.post("/api/rig/output", json={"voltage": 0.3}, headers=headers).status_code == 401
            assert c.get("/api/rig", headers=headers).status_code == 401
        assert c.get("/api/rig", headers={"Authorization": f"Basic {TOKEN}"}).status_code == 401
    host = f"127.0.0.1:{srv.port}"
    assert _ws_handshake(srv.port, host, path="/ws/stream?token=%C3%A9") == 403
    assert _ws_handshake(srv.port, host, authorization=f"Basic {TOKEN}".encode()) == 403, "Bearer only"
    assert _ws_handshake(srv.port, host, authorization=b"Bearer \xe9") == 403
    assert _ws_handshake(srv.port, host, authorization=f"Bearer {TOKEN}".encode()) == 101
    assert _ws_handshake(srv.port, host, path=f"/ws/stream?token={TOKEN}") == 101
    assert _ws_handshake(srv.port, f"lab-pc.local:{srv.port}", path=f"/ws/stream?token={TOKEN}") == 101


def test_a_token_that_headers_cannot_carry_is_refused_at_start_up():
    from pydantic import ValidationError

    from smasense.config import Settings

    for token in ("caf\xe9", "two words"):
        with pytest.raises(ValidationError, match="printable ASCII"):
            Settings(api_token=token)
    assert Settings(api_token=TOKEN).api_token == TOKEN
