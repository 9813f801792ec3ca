"""The survey's busiest requests answered beneath FastAPI, when they are plain.

An answer's own work (its one statement, its checks, its reply) costs less CPU than FastAPI's
layers around it: routing, the body parsed and validated through the dependency machinery, the
reply validated again against its model and encoded twice, and a wrapper per middleware
(tests/bench/answer_cpu.py). On a 2-core server that CPU is the survey's throughput. So the
busiest routes each have a *hot handler*, run by this middleware before any other layer: it
reads the body, and either answers the request itself or hands it on, body replayed, to the
app, which then answers it exactly as it would have without this middleware.

A handler only answers what it is sure of (a valid body, a valid cookie, the statement done);
everything else (a malformed answer, a missing session, an answer out of turn) reaches the
routes, with whatever the handler already learned from the database in ``scope`` so that no
statement runs twice. What the layers it skips would have done, it does: a cross-site request
or a body over ``MAX_BODY_BYTES`` always goes on to them (they refuse it), and its replies carry
the same security headers (``backend.security``).
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable, Mapping
from dataclasses import dataclass

from starlette.types import ASGIApp, Message, Receive, Scope, Send

from backend.security import added_headers, cross_site

JSON_TYPE = b"application/json"


@dataclass(frozen=True)
class HotReply:
    """What a hot handler answers: a JSON body, its status, any headers of its own."""

    status: int
    body: bytes
    headers: tuple[tuple[bytes, bytes], ...] = ()


HotHandler = Callable[[Scope, bytes], Awaitable[HotReply | None]]
"""Answers the request (``scope``, its whole body), or returns None to hand it to the app."""


class HotPath:
    """ASGI middleware, outermost: ``handlers`` by (method, path) answer their requests when
    they can; every other request passes straight through."""

    def __init__(self, app: ASGIApp, handlers: Mapping[tuple[str, str], HotHandler],
                 max_body: int, https: bool) -> None:
        self.app = app
        self.handlers = dict(handlers)
        self.max_body = max_body
        self.https = https

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        handler = (self.handlers.get((scope["method"], scope["path"]))
                   if scope["type"] == "http" else None)
        if handler is None or not self._plain(scope):
            await self.app(scope, receive, send)
            return
        body, messages = await self._read_body(receive)
        reply = await handler(scope, body) if body is not None else None
        if reply is None:
            await self.app(scope, _replaying(messages, receive), send)
            return
        await send({"type": "http.response.start", "status": reply.status, "headers": [
            (b"content-type", JSON_TYPE), (b"content-length", str(len(reply.body)).encode()),
            *reply.headers, *added_headers(scope["path"])]})
        await send({"type": "http.response.body", "body": reply.body})

    def _plain(self, scope: Scope) -> bool:
        """A same-site JSON request that says it is within the size limit."""
        content_type = length = None
        for name, value in scope["headers"]:
            if name == b"content-type":
                content_type = value
            elif name == b"content-length":
                length = value
        return (content_type == JSON_TYPE and length is not None and length.isdigit()
                and int(length) <= self.max_body and not cross_site(scope, self.https))

    async def _read_body(self, receive: Receive) -> tuple[bytes | None, list[Message]]:
        """The whole body (None if it grew past the limit or the client left) and the
        messages it came in, for the app to read again."""
        messages: list[Message] = []
        chunks: list[bytes] = []
        size = 0
        while True:
            message = await receive()
            messages.append(message)
            if message["type"] != "http.request":
                return None, messages
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > self.max_body:
                return None, messages
            chunks.append(chunk)
            if not message.get("more_body", False):
                return b"".join(chunks), messages


def _replaying(messages: list[Message], receive: Receive) -> Receive:
    """``receive`` that first gives back the messages already read."""
    pending = list(messages)

    async def replay() -> Message:
        return pending.pop(0) if pending else await receive()

    return replay
