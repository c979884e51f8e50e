"""Scenario keys of the interop package: ``world.geoOrigin`` and the ``mavlink`` section (pydantic v2).

Imports pydantic and the standard library only. The models live in the scenario package (which owns the
schema and sits below the interop package); :mod:`skyemu.interop.config` re-exports them.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, model_validator

#: PX4 SITL's default home (``PX4_HOME_LAT/LON/ALT``: Irchel park, Zurich), so that ground stations show a
#: skyemu world where they show PX4 SITL's.
DEFAULT_LAT = 47.397742
DEFAULT_LON = 8.545594
DEFAULT_ALT = 488.0

Port = Annotated[int, Field(ge=1, le=65535)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True, populate_by_name=True)


class GeoOrigin(_Strict):
    """WGS84 position of the ENU origin (x = y = z = 0): latitude and longitude in degrees, altitude in metres
    above mean sea level (the ground plane of the world lies at this altitude)."""

    lat: Annotated[float, Field(ge=-89.9, le=89.9)] = DEFAULT_LAT
    lon: Annotated[float, Field(ge=-180.0, le=180.0)] = DEFAULT_LON
    alt: Annotated[float, Field(ge=-500.0, le=9000.0)] = DEFAULT_ALT


class Mavlink(_Strict):
    """The ``mavlink`` section: a PX4-compatible MAVLink 2 endpoint per drone (see docs/mavlink.md).

    Vehicle i (0-based among the chosen drones) has system id ``systemIdBase + i`` and sends its API link to
    ``bind:basePort + i`` from local port ``localPort + i`` and its GCS link to ``bind:gcsPort`` from local
    port ``gcsLocalPort + i`` (PX4 SITL's 14540 + i / 14580 + i and 14550 / 18570 + i); it answers on the
    address a client last sent from. A local port of 0 lets the system choose (tests, parallel runs).
    """

    enabled: bool = True
    bind: str = "127.0.0.1"  #: address the endpoints bind to and send to (the host; wlan0 in emulation)
    basePort: Port = 14540
    gcsPort: Port = 14550
    localPort: Annotated[int, Field(ge=0, le=65535)] = 14580
    gcsLocalPort: Annotated[int, Field(ge=0, le=65535)] = 18570
    gcs: bool = True  #: also stream to the shared GCS port
    systemIdBase: Annotated[int, Field(ge=1, le=250)] = 1
    drones: list[str] | None = None  #: vehicle names or group letters; None = every drone
    rate: Annotated[float, Field(gt=0, le=1000)] = 50.0  #: Hz of the endpoint stage (caps stream rates)
    transport: str = "auto"  #: auto (the run's network mode), udp (host sockets), sim (simulated radio)
    station: str | None = None  #: base station of the ground station (sim transport); default the centre

    @model_validator(mode="after")
    def _ports(self) -> Mavlink:
        if self.transport not in ("auto", "udp", "sim"):
            raise ValueError(f"transport must be auto, udp or sim (got {self.transport!r})")
        return self


def mavlink_requested(options: dict, scenario: object) -> bool:
    """Whether a run has MAVLink endpoints: the run option ``mavlink`` (``skyemu run --mavlink``) when given,
    else the scenario's ``mavlink`` section (present and enabled)."""
    opt = options.get("mavlink")
    if opt is not None:
        return bool(opt)
    cfg = getattr(scenario, "mavlink", None)
    return cfg is not None and cfg.enabled
