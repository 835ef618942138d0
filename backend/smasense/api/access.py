"""Access rules as ASGI middleware: the host names the server answers, upload size bounds, same-origin
writes and, when asked for, a token for viewing.

State-changing routes carry :func:`~smasense.api.deps.require_token` themselves; this module adds
what applies across routes before a body is read: a request whose body would exceed its bound
gets a 413 as soon as that is known (from Content-Length, or while the body streams in), so a
huge upload never reaches the disk or the event loop's time.
"""

from __future__ import annotations

import json
import secrets

from smasense.config import Settings, is_loopback, served_hosts


async def _reply(send, status: int, detail: str, headers: list | None = None) -> None:
    body = json.dumps({"detail": detail}).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                            *(headers or [])]})
    await send({"type": "http.response.body", "body": body})


def token_matches(given: str, token: str) -> bool:
    """Constant-time comparison of the bytes (``secrets.compare_digest`` refuses non-ASCII ``str``, which a
    client can send: a wrong token of any characters is a 401, never a 500)."""
    return secrets.compare_digest(given.encode("utf-8", "surrogateescape"), token.encode("utf-8"))


def bearer_matches(authorization: str, token: str) -> bool:
    """``Authorization: Bearer <token>``: the scheme too, not any word before the token."""
    scheme, _, value = authorization.partition(" ")
    return scheme.lower() == "bearer" and token_matches(value.strip(), token)


def host_name(host_header: str) -> str:
    """The name in a ``Host`` header, without its port: ``[::1]:8000`` -> ``::1``, ``Lab.Local:80`` -> ``lab.local``."""
    host = host_header.strip().lower()
    if host.startswith("["):
        return host[1:].partition("]")[0]
    if host.count(":") == 1:
        host = host.partition(":")[0]
    return host.rstrip(".")


class TrustedHost:
    """400 for a request, HTTP or WebSocket, whose ``Host`` is not a name this server serves (the loopback
    names, the bind address, ``allowed_hosts``). A page on a name an attacker's DNS points at 127.0.0.1
    (DNS rebinding) is that page's own origin to the browser, so the same-origin rule alone would let it
    drive the rig; its requests carry its own name in ``Host``, and are refused here before anything else."""

    def __init__(self, app, settings: Settings) -> None:
        self.app, self.hosts = app, served_hosts(settings)

    async def __call__(self, scope, receive, send):
        if scope["type"] in ("http", "websocket") and "*" not in self.hosts:
            host = dict(scope.get("headers", ())).get(b"host", b"").decode("latin-1")
            name = host_name(host)
            if name not in self.hosts and not is_loopback(name):
                detail = (f"host {host!r} is not a name this server answers; add it to allowed_hosts "
                          "(SMASENSE_ALLOWED_HOSTS) if the server is reached by that name")
                if scope["type"] == "websocket":
                    await send({"type": "websocket.close", "code": 1008, "reason": "host not allowed"})
                    return None
                return await _reply(send, 400, detail)
        return await self.app(scope, receive, send)


class BodyLimit:
    """413 for request bodies over ``limit`` bytes (``upload_limit`` for ``upload_paths``)."""

    def __init__(self, app, *, limit: int, upload_limit: int, upload_paths: tuple[str, ...]) -> None:
        self.app, self.limit, self.upload_limit, self.upload_paths = app, limit, upload_limit, upload_paths

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        limit = self.upload_limit if scope["path"] in self.upload_paths else self.limit
        for name, value in scope.get("headers", ()):
            if name == b"content-length":
                try:
                    if int(value) > limit:
                        return await _reply(send, 413, f"request body over {limit} bytes")
                except ValueError:
                    return await _reply(send, 400, "bad Content-Length")
        seen = 0
        started = refused = False

        async def counted_receive():
            nonlocal seen, refused
            if refused:
                return {"type": "http.disconnect"}
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > limit:            # answer now; the app sees the client gone and stops reading
                    refused = True
                    if not started:
                        await _reply(send, 413, f"request body over {limit} bytes")
                    return {"type": "http.disconnect"}
            return message

        async def tracked_send(message):
            nonlocal started
            if refused:
                return                      # the 413 has been sent; whatever the app says now is dropped
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        await self.app(scope, counted_receive, tracked_send)


class ViewingToken:
    """With ``token_for_viewing``, reads under /api (and the page's data) need the token too."""

    OPEN = ("/api/health",)

    def __init__(self, app, settings: Settings) -> None:
        self.app, self.settings = app, settings

    async def __call__(self, scope, receive, send):
        s = self.settings
        if (scope["type"] == "http" and s.api_token and s.token_for_viewing and scope["path"].startswith("/api/")
                and scope["path"] not in self.OPEN):
            auth = dict(scope.get("headers", ())).get(b"authorization", b"").decode("latin-1")
            if not bearer_matches(auth, s.api_token):
                return await _reply(send, 401, "missing or wrong bearer token", [(b"www-authenticate", b"Bearer")])
        return await self.app(scope, receive, send)


def origin_allowed(origin: str | None, host: str, allowed: list[str]) -> bool:
    """A request's ``Origin`` is this server's own (``Host``), one of ``allowed``, or absent (a script,
    not a browser): the one rule of the WebSocket and of every state-changing request."""
    if origin is None:
        return True
    return origin in (f"http://{host}", f"https://{host}") or origin in allowed


class SameOrigin:
    """403 for a state-changing request (any method but GET, HEAD, OPTIONS) that a browser sends from
    another site: its ``Origin`` is not this server's nor on ``allowed_origins``, or, with no Origin,
    its ``Sec-Fetch-Site`` says cross-site. Checked before any body is read or any route runs, with or
    without a token: a page elsewhere cannot deactivate the supervisor (``fetch(..., {mode: "no-cors"})``)
    nor post a form to the upload route. Scripts (curl, the notebook client) send neither header."""

    SAFE = (b"GET", b"HEAD", b"OPTIONS")

    def __init__(self, app, settings: Settings) -> None:
        self.app, self.settings = app, settings

    async def __call__(self, scope, receive, send):
        if scope["type"] == "http" and scope["method"].encode() not in self.SAFE:
            headers = dict(scope.get("headers", ()))
            origin = headers.get(b"origin")
            origin = None if origin is None else origin.decode("latin-1")
            host = headers.get(b"host", b"").decode("latin-1")
            site = headers.get(b"sec-fetch-site", b"").decode("latin-1")
            if origin == "null" or not origin_allowed(origin, host, self.settings.allowed_origins):
                return await _reply(send, 403, f"cross-origin request refused: origin {origin!r} is not this "
                                               f"server's (add it to allowed_origins to let it write)")
            if origin is None and site in ("cross-site", "same-site"):
                return await _reply(send, 403, f"cross-site request refused (Sec-Fetch-Site: {site})")
        return await self.app(scope, receive, send)
