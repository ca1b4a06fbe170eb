"""Request guards that run before routing: the Host header and the origin of writes.

`RequestGuard` is a plain ASGI middleware:

- **Host**: on a loopback bind (the default 127.0.0.1) the Host header must name
  loopback (`localhost`, `127.0.0.1`, `[::1]`, ...) or one of `allowed_hosts`;
  anything else is 400. A web page on another name that resolves to 127.0.0.1
  (DNS rebinding) cannot read or write through the victim's browser. On any
  other bind the check applies when `allowed_hosts` is set.
- **Origin**: a POST, PUT, PATCH or DELETE that carries an `Origin` header (every
  browser sends one on a cross-origin write) is refused with 403 unless the
  origin is the service's own (scheme and Host of the request) or listed in
  `cors_origins`; so is one marked `Sec-Fetch-Site: cross-site` without an Origin.
  Clients that are not browsers (curl, httpx) send no Origin and pass.

The JSON `Content-Type` of writes is checked where the body is read
(`service.api.deps.json_body`), after the bearer token.
"""

from __future__ import annotations

import json
from urllib.parse import urlsplit

from service.core.config import Settings, is_loopback

UNSAFE_METHODS = frozenset({"POST", "PUT", "PATCH", "DELETE"})


def host_name(host_header: str) -> str | None:
    """The host part of a Host header ('[::1]:8000' -> '::1', 'Example:80' -> 'example'); None if malformed."""
    h = host_header.strip().lower()
    if not h or any(c.isspace() for c in h) or "/" in h or "@" in h:
        return None
    if h.startswith("["):
        end = h.find("]")
        if end < 0 or (h[end + 1:] and not h[end + 1:].startswith(":")):
            return None
        return h[1:end]
    if h.count(":") > 1:  # a bare IPv6 address is not a valid Host header
        return None
    name, _, port = h.partition(":")
    if port and not port.isdigit():
        return None
    return name or None


class RequestGuard:
    def __init__(self, app, settings: Settings):
        self.app = app
        self.allowed_hosts = {h.strip().lower() for h in settings.allowed_hosts if h.strip()}
        self.check_host = is_loopback(settings.host) or bool(self.allowed_hosts)
        self.cors_origins = {o.rstrip("/").lower() for o in settings.cors_origins}

    def _host_ok(self, host_header: str) -> bool:
        name = host_name(host_header)
        if name is None:
            return False
        return name in self.allowed_hosts or is_loopback(name) or name.endswith(".localhost")

    def _origin_ok(self, origin: str, scheme: str, host_header: str) -> bool:
        origin = origin.strip().rstrip("/").lower()
        if "*" in self.cors_origins or origin in self.cors_origins:
            return True
        try:
            parts = urlsplit(origin)
        except ValueError:
            return False
        return parts.scheme == scheme and bool(parts.netloc) and parts.netloc == host_header.strip().lower() \
            and not parts.path

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        headers = {}
        for k, v in scope.get("headers") or ():
            headers.setdefault(k.decode("latin-1").lower(), v.decode("latin-1"))
        host = headers.get("host", "")
        if self.check_host and not self._host_ok(host):
            return await _refuse(send, 400, "this service answers only to a loopback Host header "
                                            "(localhost, 127.0.0.1, [::1]) or WAVETANK_ALLOWED_HOSTS")
        if scope.get("method", "GET").upper() in UNSAFE_METHODS:
            origin = headers.get("origin")
            if origin is not None and not self._origin_ok(origin, scope.get("scheme", "http"), host):
                return await _refuse(send, 403, "cross-origin write refused: the Origin is neither this service "
                                                "nor one of WAVETANK_CORS_ORIGINS")
            if origin is None and headers.get("sec-fetch-site", "").lower() == "cross-site":
                return await _refuse(send, 403, "cross-origin write refused (Sec-Fetch-Site: cross-site)")
        return await self.app(scope, receive, send)


async def _refuse(send, status: int, detail: str) -> None:
    body = json.dumps({"detail": detail}).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                            (b"x-content-type-options", b"nosniff")]})
    await send({"type": "http.response.body", "body": body})
