"""Security headers on every response, and refusal of cross-site state changes.

The app's own pages carry no inline script, so their CSP allows scripts from 'self' only. viser's
offline player is one prebuilt HTML file with inline scripts; it gets its own, looser policy, and
can only be framed by this app's pages (frame-ancestors 'self').
"""

from __future__ import annotations

from urllib.parse import urlsplit

from starlette.types import ASGIApp, Message, Receive, Scope, Send

APP_CSP = ("default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; "
           "img-src 'self' data: blob:; connect-src 'self'; frame-src 'self'; "
           "frame-ancestors 'self'; base-uri 'none'; form-action 'self'; object-src 'none'")
VIEWER_CSP = ("default-src 'self'; script-src 'self' 'unsafe-inline' 'unsafe-eval' blob:; "
              "style-src 'self' 'unsafe-inline'; img-src 'self' data: blob:; "
              "connect-src 'self' data: blob:; worker-src 'self' blob:; font-src 'self' data:; "
              "frame-ancestors 'self'; base-uri 'none'; object-src 'none'")
COMMON_HEADERS = [
    (b"x-content-type-options", b"nosniff"),
    (b"referrer-policy", b"no-referrer"),
    (b"cross-origin-opener-policy", b"same-origin"),
    (b"permissions-policy", b"camera=(), microphone=(), geolocation=()"),
]
UNSAFE_METHODS = {"POST", "PUT", "PATCH", "DELETE"}


class SecurityHeaders:
    """ASGI middleware adding the headers, and refusing cross-origin unsafe requests (CSRF):
    a browser always sends Origin on cross-site POSTs, and ours must match the Host."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = dict(scope.get("headers") or [])
        if scope["method"] in UNSAFE_METHODS and b"origin" in headers:
            origin = urlsplit(headers[b"origin"].decode("latin-1")).netloc
            host = headers.get(b"host", b"").decode("latin-1")
            if origin != host:
                await _refuse_cross_site(send)
                return
        csp = VIEWER_CSP if scope["path"].startswith("/viewer") else APP_CSP

        async def send_with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                message.setdefault("headers", [])
                message["headers"] = [*message["headers"], *COMMON_HEADERS,
                                      (b"content-security-policy", csp.encode())]
            await send(message)

        await self.app(scope, receive, send_with_headers)


async def _refuse_cross_site(send: Send) -> None:
    body = b'{"detail":"origin: cross-site request refused"}'
    await send({"type": "http.response.start", "status": 403,
                "headers": [(b"content-type", b"application/json"),
                            (b"content-length", str(len(body)).encode()), *COMMON_HEADERS]})
    await send({"type": "http.response.body", "body": body})
