"""MAVLink over the simulated radio (``--network sim``): every datagram between a vehicle's endpoint and the
host crosses the run's :class:`~skyemu.net.simnet.SimNetwork` between the drone and the ground station's
base station, so loss, delay, queueing and coverage holes of the channel act on real MAVLink traffic, in
simulation time (no root needed).

The ground station sits at base station ``mavlink.station`` (default: the network's ``centre``, else the
first station). Uplink: vehicle → station over the air, then out of the host socket to the client. Downlink:
client → host socket → station → vehicle over the air. Lost datagrams are lost for good (UDP); the
network's message log (``network_messages.parquet``) and its counters record them with port 14540 (API
link) or 14550 (GCS). They are not ``message_lost`` events: at ~100 datagrams/s per vehicle, one event per
loss would fill ``events.jsonl``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from skyemu.interop.mavlink.link import Link
    from skyemu.interop.mavlink.server import MavlinkServer
    from skyemu.net.simnet.extension import NetworkExtension

PORTS = {"api": 14540, "gcs": 14550}  #: simulated-network port of each link kind


class SimRadio:
    """Carrier of a server's links over ``network`` (the run's network extension)."""

    def __init__(self, server: MavlinkServer, network: NetworkExtension, station: str | None) -> None:
        net = network.net
        names = list(network.station_names)
        if not names:
            raise ValueError("MAVLink over the simulated network needs a base station (world.baseStations)")
        name = station or network.cfg.centre or names[0]
        if name not in names:
            raise ValueError(f"mavlink.station {name!r} is not a base station (stations: {', '.join(names)})")
        self.net = net
        self.server = server
        self.ground = net.n_vehicles + names.index(name)
        self.station = name
        self.by_vehicle: dict[tuple[int, int], tuple[int, Link]] = {}
        for k, (v, links) in enumerate(zip(server.vehicles, server.links, strict=True)):
            for link in links:
                self.by_vehicle[(v.i, PORTS[link.name])] = (k, link)
                link.carrier = self.uplink
            net.on_receive(v.i, self._at_vehicle)
        net.on_receive(self.ground, self._at_ground)
        self.up = 0
        self.down = 0

    def _vehicle(self, link: Link) -> int:
        for (i, _port), (_k, ln) in self.by_vehicle.items():
            if ln is link:
                return i
        raise KeyError(link.name)

    def uplink(self, link: Link, data: bytes) -> bool:
        """Vehicle → ground: over the air (always taken: True)."""
        self.up += 1
        self.net.send(self._vehicle(link), self.ground, data, port=PORTS[link.name], quiet=True)
        return True

    def downlink(self, k: int, link: Link, data: bytes) -> None:
        """Ground → vehicle ``k``: a datagram from a client enters at the ground station."""
        self.down += 1
        self.net.send(self.ground, self.server.vehicles[k].i, data, port=PORTS[link.name], quiet=True)

    def _at_ground(self, dg: Any) -> None:
        hit = self.by_vehicle.get((dg.src, dg.port))
        if hit is not None and isinstance(dg.payload, bytes):
            hit[1].deliver_out(dg.payload)

    def _at_vehicle(self, dg: Any) -> None:
        hit = self.by_vehicle.get((dg.dst, dg.port))
        if hit is not None and isinstance(dg.payload, bytes) and dg.src == self.ground:
            self.server.deliver_in(hit[0], hit[1], dg.payload)
