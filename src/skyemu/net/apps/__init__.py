"""Applications on the transport interface (:mod:`skyemu.net.transport`), the same in both network modes.

* :mod:`.status` — each vehicle's status report (the original ``DroneInfo``) every ``statusInterval`` s to
  its serving base station, and on events;
* :mod:`.missions` — :class:`~.missions.NetworkMissionLink`: missions from the logistics centre at a base
  station to drones over the network, with acknowledgements and retransmission; event status reports back;
* :mod:`.coverage` — per-vehicle online flags and callbacks when coverage is lost / regained (the fourth
  scenario's reaction hook).

Imports the transport and the standard library only; the simulation is reached through callables.
"""

from skyemu.net.apps.coverage import CoverageMonitor
from skyemu.net.apps.missions import PORT_ACK, PORT_MISSION, PORT_STATUS, NetworkMissionLink
from skyemu.net.apps.status import StatusReporter

__all__ = [
    "PORT_ACK",
    "PORT_MISSION",
    "PORT_STATUS",
    "CoverageMonitor",
    "NetworkMissionLink",
    "StatusReporter",
]
