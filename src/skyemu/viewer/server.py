"""Start a viser server on exactly the asked host and port (viser alone would take the next free one), with
its WebSocket guarded against cross-site and DNS-rebinding use.

The guard (:func:`handshake_allowed`, installed around viser's ``process_request`` hook): a WebSocket
handshake is refused with 403 unless its ``Host`` header names the address the server was asked to listen
on (for a loopback address: ``127.0.0.1``, ``localhost`` or ``[::1]``, so a rebinding domain that resolves to
127.0.0.1 is refused) and its ``Origin`` — sent by every browser — is that same host and port, i.e. the page
the server itself served. Clients that send no ``Origin`` (scripts, not browsers) are accepted. With
``--host 0.0.0.0`` (remote use; a warning is printed) any ``Host`` is accepted, but ``Origin`` must still
equal it.
"""

from __future__ import annotations

import contextlib
import io
import ipaddress
import socket
import sys
import threading
from typing import Any
from urllib.parse import urlsplit

from skyemu.ext.errors import SetupError


def import_viser() -> Any:
    """The ``viser`` module, or a :class:`SetupError` saying how to install it."""
    try:
        import viser
    except ImportError:
        raise SetupError(
            "the viewer needs viser: pip install 'skyemu[viewer]' (or .venv/bin/pip install viser)"
        ) from None
    return viser


def check_port(host: str, port: int) -> None:
    """Raise :class:`SetupError` unless ``host:port`` can be bound now."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except socket.gaierror as e:
            raise SetupError(
                f"viewer host {host!r} is not a valid address ({e}); pass --host 127.0.0.1"
            ) from None
        except OSError as e:
            raise SetupError(
                f"viewer port {port} on {host} in use or not allowed ({e.strerror}); pass --port <free port>"
            ) from None


LOOPBACK_NAMES = ("127.0.0.1", "localhost", "::1")
_PATCH_LOCK = threading.Lock()


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    with contextlib.suppress(ValueError):
        return ipaddress.ip_address(host).is_loopback
    return False


def _is_wildcard(host: str) -> bool:
    return host in ("", "0.0.0.0", "::")


def _split_host(value: str) -> tuple[str, int | None] | None:
    """``(hostname, port)`` of a ``Host`` header value (``[::1]:8080`` form for IPv6)."""
    try:
        u = urlsplit("//" + value.strip())
        return (u.hostname or "").lower(), u.port
    except ValueError:
        return None


def handshake_allowed(headers: Any, bind_host: str, port: int) -> bool:
    """True if a WebSocket handshake with these request ``headers`` may reach a viewer bound to
    ``bind_host:port`` (see the module docstring)."""
    host = _split_host(headers.get("Host", ""))
    if host is None or not host[0] or (host[1] or 80) != port:
        return False
    name = host[0]
    if not _is_wildcard(bind_host):
        allowed = {bind_host.lower().strip("[]")}
        if _is_loopback(bind_host):
            allowed.update(LOOPBACK_NAMES)
        if name not in allowed:
            return False
    origin = headers.get("Origin")
    if origin is None:
        return True  # not a browser
    try:
        o = urlsplit(origin)
        o_port = o.port or {"http": 80, "https": 443}.get(o.scheme)
    except ValueError:
        return False
    return o.scheme in ("http", "https") and (o.hostname or "").lower() == name and o_port == port


def remote_warning(host: str) -> str | None:
    """The warning printed when the viewer listens beyond loopback (None on loopback)."""
    if _is_loopback(host):
        return None
    return (
        f"warning: the viewer listens on {host}: anyone who can reach that address can watch the run "
        "(the page's WebSocket only accepts pages it served itself); use --host 127.0.0.1 unless you need it"
    )


@contextlib.contextmanager
def _guarded_websocket(bind_host: str, port_of: list[int]) -> Any:
    """While active, ``websockets.asyncio.server.serve`` (what viser calls to listen) wraps its
    ``process_request`` hook with :func:`handshake_allowed`."""
    import http

    import websockets.asyncio.server as wss
    from websockets.datastructures import Headers
    from websockets.http11 import Response

    original = wss.serve

    def serve(handler: Any, host: Any = None, port: Any = None, *args: Any, **kw: Any) -> Any:
        inner = kw.get("process_request")
        asked = int(port) if port is not None else 0

        def guarded(connection: Any, request: Any) -> Any:
            if request.headers.get("Upgrade", "").lower() == "websocket":
                actual = connection.local_address[1] if connection.local_address else asked
                if not handshake_allowed(request.headers, bind_host, actual):
                    return Response(
                        http.HTTPStatus.FORBIDDEN, "Forbidden", Headers(), b"origin not allowed\n"
                    )
            return inner(connection, request) if inner is not None else None

        kw["process_request"] = guarded
        port_of[0] = asked
        return original(handler, host, port, *args, **kw)

    with _PATCH_LOCK:
        wss.serve = serve  # type: ignore[assignment]
        try:
            yield
        finally:
            wss.serve = original  # type: ignore[assignment]


def start_server(host: str, port: int) -> Any:
    """A running ``viser.ViserServer`` bound to ``host:port`` (raises :class:`SetupError` if it cannot be),
    its WebSocket guarded by :func:`handshake_allowed`; warns on stderr when ``host`` is not loopback."""
    viser = import_viser()
    check_port(host, port)
    with contextlib.redirect_stdout(io.StringIO()), _guarded_websocket(host, [port]):
        server = viser.ViserServer(host=host, port=port, verbose=False)
    warning = remote_warning(host)
    if warning is not None:
        print(warning, file=sys.stderr)
    if port != 0 and server.get_port() != port:  # lost a race for the port: viser moved on; undo it
        with contextlib.suppress(Exception):
            server.stop()
        raise SetupError(f"viewer port {port} in use; pass --port <free port>")
    return server


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port that is free now (for tests and benchmarks)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


#: Debian's Chromium and the flags that let it render the viewer headless here (software WebGL, no network
#: chatter): used by the browser tests and the viewer benchmark.
CHROMIUM = "/usr/bin/chromium"
HEADLESS_CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--use-gl=angle",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
