"""Security headers on every response, and refusal of cross-site state changes.

The app's own pages carry no inline script, so their CSP allows scripts from 'self' only. viser's
offline player is one prebuilt HTML file with inline scripts; it gets its own, looser policy, and
can only be framed by this app's pages (frame-ancestors 'self'). The researchers' responses are
never cached (Cache-Control: no-store).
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
DOCS_CSP = ("default-src 'self'; script-src 'self' 'unsafe-inline' https://cdn.jsdelivr.net; "
            "style-src 'self' 'unsafe-inline' https://cdn.jsdelivr.net "
            "https://fonts.googleapis.com; "
            "font-src 'self' data: https://fonts.gstatic.com; "
            "img-src 'self' data: https://fastapi.tiangolo.com https://cdn.jsdelivr.net; "
            "connect-src 'self'; worker-src 'self' blob:; frame-ancestors 'self'; "
            "base-uri 'none'; object-src 'none'")
"""FastAPI's /docs and /redoc: an inline bootstrap script and Swagger UI / ReDoc from their CDN.
They are served outside production only (backend/app.py); /openapi.json always."""
DOCS_PATHS = ("/docs", "/docs/oauth2-redirect", "/redoc")
RESEARCHER_PREFIXES = ("/dashboard", "/api/agreement", "/api/auth/", "/vendor/")
"""Paths whose responses are the researchers' (the dashboard, its data, its login and its
scripts): never stored by a browser or a proxy."""
NO_STORE = (b"cache-control", b"no-store")
UNSAFE_METHODS = {"POST", "PUT", "PATCH", "DELETE"}


def content_security_policy(path: str) -> str:
    if path.startswith("/viewer"):
        return VIEWER_CSP
    return DOCS_CSP if path in DOCS_PATHS else APP_CSP


def same_origin(origin: str, scheme: str, host: str) -> bool:
    """``origin`` (the Origin header) is this site: the same scheme and host[:port]."""
    parts = urlsplit(origin)
    return parts.scheme == scheme and parts.netloc == host


def cross_site(scope: Scope, https: bool) -> bool:
    """An unsafe request whose Origin is another site's (refused, CSRF): a browser always sends
    Origin on cross-site POSTs, and ours must match the Host."""
    if scope["method"] not in UNSAFE_METHODS:
        return False
    headers = dict(scope.get("headers") or [])
    if b"origin" not in headers:
        return False
    scheme = "https" if https else scope.get("scheme", "http")
    return not same_origin(headers[b"origin"].decode("latin-1"), scheme,
                           headers.get(b"host", b"").decode("latin-1"))


def added_headers(path: str) -> list[tuple[bytes, bytes]]:
    """The headers every response to ``path`` carries besides its own."""
    return [*COMMON_HEADERS, (b"content-security-policy", content_security_policy(path).encode())]


class SecurityHeaders:
    """ASGI middleware adding the headers, and refusing cross-origin unsafe requests."""

    def __init__(self, app: ASGIApp, https: bool = False) -> None:
        self.app = app
        self.https = https
        """Served as https (behind a TLS proxy): an Origin must say https."""

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        if cross_site(scope, self.https):
            await _refuse_cross_site(send)
            return
        path = scope["path"]
        added = added_headers(path)
        researchers = path.startswith(RESEARCHER_PREFIXES)

        async def send_with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                own = message.get("headers") or []
                if researchers:
                    own = [*(h for h in own if h[0].lower() != b"cache-control"), NO_STORE]
                message["headers"] = [*own, *added]
            await send(message)

        await self.app(scope, receive, send_with_headers)


async def _refuse_cross_site(send: Send) -> None:
    body = b'{"detail":"origin: cross-site request refused"}'
    await send({"type": "http.response.start", "status": 403,
                "headers": [(b"content-type", b"application/json"),
                            (b"content-length", str(len(body)).encode()), *COMMON_HEADERS]})
    await send({"type": "http.response.body", "body": body})
