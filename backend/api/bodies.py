"""Request bodies: bounded in size and, for JSON, in shape, before a route
parses them.

The body is read here in full (it is at most ``max_body_bytes``), whether
it comes with a Content-Length or chunked, so an oversized one is a 413
wherever it is detected (a limit that only counted as the route read used
to surface as FastAPI's 400 "error parsing the body"). A JSON body is then
held to the bounds of :mod:`backend.petri.limits` (nesting depth, integer
digits, Unicode scalar values) and refused with 422 naming the element;
what is not JSON at all is left to the route's own parser and message.
"""

from __future__ import annotations

from fastapi.responses import JSONResponse
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from backend.api.errors import error_body
from backend.petri.errors import NetError
from backend.petri.limits import JsonSyntaxError, loads_json


class BoundedBody:
    """Refuse bodies over ``limit`` bytes (413) and JSON bodies beyond the
    input bounds (422); replay the rest to the app unchanged."""

    def __init__(self, app: ASGIApp, limit: int) -> None:
        self.app = app
        self.limit = limit

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = dict(scope.get("headers") or [])
        declared = headers.get(b"content-length")
        if declared is not None and declared.isdigit() and int(declared) > self.limit:
            await self._too_large(scope, receive, send)
            return
        chunks: list[bytes] = []
        seen = 0
        while True:
            message = await receive()
            if message["type"] != "http.request":  # the client went away
                return
            chunk = message.get("body", b"")
            seen += len(chunk)
            if seen > self.limit:
                await self._too_large(scope, receive, send)
                return
            chunks.append(chunk)
            if not message.get("more_body", False):
                break
        body = b"".join(chunks)
        if body and b"json" in headers.get(b"content-type", b"").lower():
            try:
                loads_json(body, "body")
            except JsonSyntaxError:
                pass  # the route's parser names the syntax error itself
            except NetError as err:
                response = JSONResponse(
                    status_code=422,
                    content=error_body(
                        "invalid_request", str(err), element=err.element, problem=err.problem
                    ),
                )
                await response(scope, receive, send)
                return
        replayed = False

        async def replay() -> Message:
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()  # http.disconnect, when it comes

        await self.app(scope, replay, send)

    async def _too_large(self, scope: Scope, receive: Receive, send: Send) -> None:
        response = JSONResponse(
            status_code=413,
            content=error_body(
                "too_large", f"request body over the limit of {self.limit} bytes", element="body"
            ),
        )
        await response(scope, receive, send)
