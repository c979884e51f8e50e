"""The transport interface applications are written against: datagrams, broadcast, receive callbacks, timers.

Nodes are numbered: vehicles ``0 .. N-1`` (state order), then base stations ``N .. N+M-1``; they can also be
addressed by name (``"DRO001A"``, ``"bs1"``). Two special destinations: :data:`BROADCAST` (every node in
radio range) and :data:`GATEWAY` (the sender's serving base station — "the default route").

Applications take an :class:`Endpoint` (one node's view of a :class:`Transport`) and use only
``send(dst, payload)``, ``broadcast(payload)``, ``on_receive(callback)``, ``call_later`` / ``call_every`` and
``now()``. The simulated mode (:class:`skyemu.net.simnet.SimNetwork`) delivers datagrams as events in
simulation time; the emulated mode can back the same interface with UDP sockets inside network namespaces
(ports map to UDP ports, names to the node's IP address, timers to the run clock), so an application runs
unchanged in both.

Payloads are ``bytes``, ``str`` or JSON-able objects (dict, list, numbers); the size on the air is the
encoded length plus the per-frame header bytes of the network. In the simulated mode the receiver gets the
sender's object itself (no copy): applications must not mutate what they sent or received.

Pure standard library + NumPy; imports nothing from sim, viewer or cli.
"""

from __future__ import annotations

import json
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

BROADCAST = -1
"""Destination: every node in range (one transmission, no acknowledgement, no retry)."""
GATEWAY = -2
"""Destination: the sender's serving base station (a vehicle's uplink)."""

Address = int | str


@dataclass(frozen=True)
class Datagram:
    """A received message: source and destination node indices (dst = :data:`BROADCAST` for broadcasts),
    port, payload, size on the air (bytes), send and receive times (s), message id and MAC attempts."""

    src: int
    dst: int
    port: int
    payload: Any
    size_bytes: int
    sent_t: float
    recv_t: float
    msg_id: int
    attempts: int = 1


Callback = Callable[[Datagram], None]


def encode(payload: Any) -> bytes:
    """Bytes on the wire: bytes as is, str as UTF-8, anything else as compact JSON (NumPy scalars allowed)."""
    if isinstance(payload, bytes | bytearray | memoryview):
        return bytes(payload)
    if isinstance(payload, str):
        return payload.encode("utf-8")
    return json.dumps(payload, separators=(",", ":"), default=_json_default).encode("utf-8")


def payload_size(payload: Any) -> int:
    """Encoded payload length (bytes)."""
    return len(encode(payload))


def _json_default(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)


class Timer:
    """Handle of a scheduled call; :meth:`cancel` stops it (and a periodic timer's future calls)."""

    __slots__ = ("cancelled", "interval")

    def __init__(self, interval: float | None = None) -> None:
        self.cancelled = False
        self.interval = interval

    def cancel(self) -> None:
        """Do not run the call (any more)."""
        self.cancelled = True


class Transport(ABC):
    """A datagram network between named nodes, with timers on the network's clock."""

    #: node names: vehicles first (state order), then base stations
    names: list[str]
    n_vehicles: int

    # ---- addressing ---------------------------------------------------------------------------------
    @property
    def n_nodes(self) -> int:
        """Number of nodes (vehicles + base stations)."""
        return len(self.names)

    def index(self, node: Address) -> int:
        """Node index of a name or index (special destinations pass through); ValueError if unknown."""
        if isinstance(node, int | np.integer):
            k = int(node)
            if k in (BROADCAST, GATEWAY) or 0 <= k < self.n_nodes:
                return k
            raise ValueError(f"no node {k}; nodes are 0..{self.n_nodes - 1}")
        if node == "*":
            return BROADCAST
        try:
            return self._name_index[node]
        except (AttributeError, KeyError):
            self._name_index = {n: i for i, n in enumerate(self.names)}
            if node not in self._name_index:
                raise ValueError(f"no node named {node!r}; nodes: {', '.join(self.names)}") from None
            return self._name_index[node]

    def endpoints(self, src: Address, dst: Address) -> tuple[int, int]:
        """Node indices of a datagram's source and destination; ValueError for a non-node source or a
        datagram to itself (what every implementation of :meth:`send` checks first)."""
        s, d = self.index(src), self.index(dst)
        if s < 0:
            raise ValueError("the source must be a node")
        if d == s:
            raise ValueError(f"{self.names[s]} cannot send to itself")
        return s, d

    def is_station(self, node: int) -> bool:
        """Whether node index ``node`` is a base station."""
        return node >= self.n_vehicles

    # ---- what implementations provide ---------------------------------------------------------------
    @abstractmethod
    def now(self) -> float:
        """Current time of the network clock (s)."""

    @abstractmethod
    def send(
        self, src: Address, dst: Address, payload: Any, *, port: int = 0, size_bytes: int | None = None
    ) -> int:
        """Send a datagram from ``src`` to ``dst`` (a node, :data:`GATEWAY` or :data:`BROADCAST`); returns
        its message id. Delivery (or loss) happens later; nothing is returned to the sender."""

    @abstractmethod
    def on_receive(self, node: Address, callback: Callback, port: int | None = None) -> None:
        """Call ``callback(datagram)`` for every datagram ``node`` receives (on ``port``, or any port)."""

    @abstractmethod
    def call_later(self, delay_s: float, fn: Callable[[], None]) -> Timer:
        """Run ``fn()`` after ``delay_s`` seconds of network time."""

    # ---- derived -------------------------------------------------------------------------------------
    def broadcast(self, src: Address, payload: Any, *, port: int = 0, size_bytes: int | None = None) -> int:
        """Send to every node in range of ``src`` (one transmission, no retry)."""
        return self.send(src, BROADCAST, payload, port=port, size_bytes=size_bytes)

    def call_every(self, interval_s: float, fn: Callable[[], None], first_in_s: float | None = None) -> Timer:
        """Run ``fn()`` every ``interval_s`` seconds, the first time after ``first_in_s`` (default: one
        interval). Cancel with the returned timer."""
        if interval_s <= 0:
            raise ValueError(f"interval_s must be > 0, got {interval_s}")
        handle = Timer(interval_s)

        def tick() -> None:
            if handle.cancelled:
                return
            fn()
            if not handle.cancelled:
                self.call_later(interval_s, tick)

        self.call_later(interval_s if first_in_s is None else first_in_s, tick)
        return handle

    def endpoint(self, node: Address) -> Endpoint:
        """The view of one node (what an application holds)."""
        return Endpoint(self, self.index(node))


class Endpoint:
    """One node's handle on a :class:`Transport`: what applications use."""

    def __init__(self, transport: Transport, node: int) -> None:
        self.transport = transport
        self.node = node
        self.name = transport.names[node]

    def now(self) -> float:
        """Network clock (s)."""
        return self.transport.now()

    def send(self, dst: Address, payload: Any, *, port: int = 0, size_bytes: int | None = None) -> int:
        """Send a datagram to ``dst`` (name, index, :data:`GATEWAY` or :data:`BROADCAST`)."""
        return self.transport.send(self.node, dst, payload, port=port, size_bytes=size_bytes)

    def broadcast(self, payload: Any, *, port: int = 0, size_bytes: int | None = None) -> int:
        """Broadcast a datagram to every node in range."""
        return self.transport.broadcast(self.node, payload, port=port, size_bytes=size_bytes)

    def on_receive(self, callback: Callback, port: int | None = None) -> None:
        """Register a receive callback for this node (``port`` None: every port)."""
        self.transport.on_receive(self.node, callback, port)

    def call_later(self, delay_s: float, fn: Callable[[], None]) -> Timer:
        """Run ``fn()`` after ``delay_s`` s."""
        return self.transport.call_later(delay_s, fn)

    def call_every(self, interval_s: float, fn: Callable[[], None], first_in_s: float | None = None) -> Timer:
        """Run ``fn()`` periodically."""
        return self.transport.call_every(interval_s, fn, first_in_s)


__all__ = [
    "BROADCAST",
    "GATEWAY",
    "Address",
    "Callback",
    "Datagram",
    "Endpoint",
    "Timer",
    "Transport",
    "encode",
    "payload_size",
]
