"""The service's trust boundary at the ASGI level: Host, Origin and token.

The model is Jupyter Server's. A page the user opens in a browser can send
requests to the loopback service, and two things stop it from driving a
robot through it:

* **Host check (DNS rebinding).** A rebinding page is served from a name it
  controls (``evil.example``) that later resolves to 127.0.0.1, so its
  requests reach the service as same-origin ones, but with ``Host:
  evil.example``. Every request (HTTP and websocket) must name the service
  by one of its own names: a loopback address, ``localhost`` (RFC 6761), the
  configured host or one of ``allowed_hosts``. Refused with 421 Misdirected
  Request. Bound to a wildcard address (0.0.0.0, ::) the service has no
  list of its own names; there the token, mandatory off loopback, is the
  guard (as Jupyter's ``allow_remote_access``).
* **Origin check (cross-site requests).** A body-less POST needs no CORS
  preflight, so any page can send one. A request that changes state (any
  method but GET, HEAD, OPTIONS) and every websocket handshake must come
  from the service's own origin or one of ``cors_origins`` when the client
  says where it comes from (``Origin``, else ``Referer``). Scripts (httpx,
  curl) send neither and pass. Refused with 403.

The token (``api_token``) is compared in constant time on bytes
(:func:`hmac.compare_digest`) and never logged. On loopback it guards
changes and websockets; off loopback every request, reads included.
"""

from __future__ import annotations

import hmac
import ipaddress
import re
from collections.abc import Iterable
from urllib.parse import parse_qs, urlsplit

from fastapi.responses import JSONResponse
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from backend.api.errors import error_body

SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
WILDCARD_HOSTS = frozenset({"", "0.0.0.0", "::", "[::]"})
DEFAULT_PORTS = {"http": 80, "ws": 80, "https": 443, "wss": 443}
TOKEN_COOKIE = "rtm_token"
# a token that is a valid cookie value as it is (generated ones are)
_COOKIE_SAFE = re.compile(rb"[A-Za-z0-9._~-]+")
CLOSE_UNAUTHORIZED = 4401
CLOSE_FORBIDDEN = 4403


def split_host(value: str) -> tuple[str, int | None]:
    """``(name, port)`` of a Host header or an origin's netloc, the name
    lower-cased, without IPv6 brackets and without a trailing dot.

    >>> split_host("[::1]:8000")
    ('::1', 8000)
    >>> split_host("LocalHost.")
    ('localhost', None)
    """
    value = value.strip().lower()
    port: int | None = None
    if value.startswith("["):
        name, _, rest = value[1:].partition("]")
        if rest.startswith(":") and rest[1:].isdigit():
            port = int(rest[1:])
    elif value.count(":") == 1:
        name, _, raw = value.partition(":")
        port = int(raw) if raw.isdigit() else None
    else:
        name = value
    return name.rstrip("."), port


def is_loopback_name(name: str) -> bool:
    """A loopback address or ``localhost`` and its subdomains, which RFC 6761
    reserves for the loopback interface (no public DNS can rebind them)."""
    if name == "localhost" or name.endswith(".localhost"):
        return True
    try:
        return ipaddress.ip_address(name).is_loopback
    except ValueError:
        return False


class HostNames:
    """The names a request's Host may give: this service's own."""

    def __init__(self, host: str, allowed: Iterable[str] = ()) -> None:
        own = split_host(host)[0] if host not in WILDCARD_HOSTS else ""
        self.any = host in WILDCARD_HOSTS
        self.names = frozenset({n for n in (own, *(split_host(a)[0] for a in allowed)) if n})

    def allows(self, host_header: str) -> bool:
        if self.any:
            return True
        name, _ = split_host(host_header)
        return is_loopback_name(name) or name in self.names


class OriginPolicy:
    """Which browser origins may change state: the service's own (the
    request's Host, already checked) and ``cors_origins``."""

    def __init__(self, cors_origins: Iterable[str] = ()) -> None:
        origins = {_normal_origin(o) for o in cors_origins}
        self.any = "*" in cors_origins
        self.origins = frozenset(o for o in origins if o)

    def allows(self, origin: str, host_header: str | None) -> bool:
        normal = _normal_origin(origin)
        if not normal:  # "null" (sandboxed frames, file://) or garbage
            return False
        if self.any or normal in self.origins:
            return True
        if host_header is None:
            return False
        scheme, netloc = normal.split("://", 1)
        name, port = split_host(netloc)
        own_name, own_port = split_host(host_header)
        default = DEFAULT_PORTS.get(scheme)
        return name == own_name and (port or default) == (own_port or default)


def _normal_origin(origin: str) -> str:
    """``scheme://netloc`` of an origin or a URL (a Referer), lower-cased;
    ``""`` when it has none."""
    try:
        parts = urlsplit(origin.strip())
    except ValueError:
        return ""
    if not parts.scheme or not parts.netloc:
        return ""
    return f"{parts.scheme.lower()}://{parts.netloc.lower()}"


def _header(scope: Scope, name: bytes) -> str | None:
    for key, value in scope.get("headers") or ():
        if key == name:
            return value.decode("latin-1")
    return None


class HostOriginGuard:
    """Refuse requests whose Host is not one of the service's names (421)
    and browser requests from foreign origins that change state or open a
    websocket (403), naming what was refused."""

    def __init__(
        self,
        app: ASGIApp,
        host: str,
        allowed_hosts: Iterable[str] = (),
        cors_origins: Iterable[str] = (),
    ) -> None:
        self.app = app
        self.hosts = HostNames(host, allowed_hosts)
        self.origins = OriginPolicy(tuple(cors_origins))

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        host = _header(scope, b"host")
        # No Host at all (HTTP/1.0 clients): no browser sends that, so no
        # rebinding page can either.
        if host is not None and not self.hosts.allows(host):
            await refuse(
                scope,
                receive,
                send,
                421,
                "misdirected_host",
                f"Host {host!r} is not one of this service's names "
                "(loopback, the configured host, allowed_hosts)",
                element="Host",
            )
            return
        if scope["type"] == "websocket" or scope["method"] not in SAFE_METHODS:
            origin = _header(scope, b"origin")
            source = "Origin"
            if origin is None:
                origin, source = _header(scope, b"referer"), "Referer"
            if origin is not None and not self.origins.allows(origin, host):
                await refuse(
                    scope,
                    receive,
                    send,
                    403,
                    "forbidden_origin",
                    f"{source} {origin!r} is neither this service's origin nor one of cors_origins",
                    element=source,
                )
                return
        await self.app(scope, receive, send)


class TokenGuard:
    """When an API token is configured, requests must carry it as
    ``Authorization: Bearer <token>``, ``?token=`` or the cookie set when a
    browser first came with ``?token=`` (HttpOnly, SameSite=Strict, as
    Jupyter does, so the editor works behind a token). Which requests:
    changes and websockets always, reads too when ``reads`` (off loopback).
    """

    def __init__(self, app: ASGIApp, token: str | None, reads: bool = False) -> None:
        self.app = app
        self.token = token.encode() if token else None
        self.reads = reads

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if self.token is None or scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        if scope["type"] == "http" and (
            scope["method"] == "OPTIONS"  # CORS preflights carry no credentials
            or (scope["method"] in SAFE_METHODS and not self.reads)
        ):
            await self.app(scope, receive, send)
            return
        given, from_query = _given_token(scope)
        # bytes on both sides: a header that is not UTF-8 is just a wrong token
        if given is not None and hmac.compare_digest(given, self.token):
            if from_query and scope["type"] == "http" and _COOKIE_SAFE.fullmatch(self.token):
                send = _with_cookie(send, self.token)
            await self.app(scope, receive, send)
            return
        if scope["type"] == "websocket":
            await send({"type": "websocket.close", "code": CLOSE_UNAUTHORIZED})
            return
        await refuse(
            scope,
            receive,
            send,
            401,
            "unauthorized",
            "a valid API token is required (Authorization: Bearer <token> or ?token=)",
            element="token",
        )


def _given_token(scope: Scope) -> tuple[bytes | None, bool]:
    """The token a request carries and whether it came in the query."""
    for key, value in scope.get("headers") or ():
        if key == b"authorization":
            scheme, _, rest = value.partition(b" ")
            if scheme.lower() == b"bearer" and rest.strip():
                return rest.strip(), False
    query = scope.get("query_string", b"")
    if b"token=" in query:
        values = parse_qs(query.decode("latin-1")).get("token")
        if values:
            return values[0].encode("latin-1"), True
    for key, value in scope.get("headers") or ():
        if key == b"cookie":
            for part in value.split(b";"):
                name, _, cookie = part.strip().partition(b"=")
                if name == TOKEN_COOKIE.encode():
                    return cookie, False
    return None, False


def _with_cookie(send: Send, token: bytes) -> Send:
    cookie = TOKEN_COOKIE.encode() + b"=" + token + b"; HttpOnly; SameSite=Strict; Path=/"

    async def sending(message: Message) -> None:
        if message["type"] == "http.response.start":
            message = {**message, "headers": [*message.get("headers", ()), (b"set-cookie", cookie)]}
        await send(message)

    return sending


async def refuse(
    scope: Scope, receive: Receive, send: Send, status: int, code: str, message: str, **extra: str
) -> None:
    """Answer with the JSON error shape; a websocket handshake gets it as an
    HTTP denial response where the server supports one, else a close code."""
    response = JSONResponse(status_code=status, content=error_body(code, message, **extra))
    if scope["type"] == "websocket":
        if "websocket.http.response" in (scope.get("extensions") or {}):
            await response(scope, receive, send)
        else:
            await send({"type": "websocket.close", "code": 4000 + status})
        return
    await response(scope, receive, send)
