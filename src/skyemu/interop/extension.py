"""The adapter between the run loop and the interop package (the only module of it importing ``skyemu.sim``).

* ``geodetic`` (every recorded run): telemetry columns ``lat``, ``lon`` (deg, WGS84) and ``alt_msl`` (m) of
  every vehicle, from ``world.geoOrigin``;
* ``mavlink`` (``skyemu run --mavlink`` or an enabled ``mavlink`` section): the PX4-compatible endpoints of
  :class:`skyemu.interop.mavlink.server.MavlinkServer`, filling the ``mavlink`` slot of the tick at
  ``mavlink.rate`` (after the physics step, the navigation sensors and the LiDARs, before the network).

Kept small on purpose: when the extension mechanism changes, only this file moves.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from skyemu.ext.base import Extension, register_extension
from skyemu.ext.errors import SetupError
from skyemu.interop.config import Mavlink, mavlink_requested
from skyemu.interop.geodetic import frame_of

if TYPE_CHECKING:
    from skyemu.interop.mavlink.server import MavlinkServer
    from skyemu.sim.simulation import Simulation


class GeodeticColumns(Extension):
    """WGS84 telemetry columns of every vehicle."""

    name = "geodetic"

    def __init__(self, sim: Simulation) -> None:
        super().__init__(sim)
        self.frame = frame_of(sim.scenario)

    def telemetry_columns(self) -> dict[str, np.ndarray]:
        lat, lon, alt = self.frame.to_geodetic(self.sim.state.all_pos_w())
        return {"lat": lat, "lon": lon, "alt_msl": alt}

    def summary(self) -> dict[str, Any]:
        f = self.frame
        return {"origin": {"lat": f.lat0, "lon": f.lon0, "alt": f.alt0}}


class MavlinkExtension(Extension):
    """The MAVLink endpoints of a run (:attr:`server`)."""

    name = "mavlink"

    def __init__(self, sim: Simulation, cfg: Mavlink) -> None:
        super().__init__(sim)
        from skyemu.interop.mavlink.server import MavlinkServer

        try:
            self.server: MavlinkServer = MavlinkServer(sim, cfg)
        except ValueError as e:
            raise SetupError(f"mavlink: {e}") from None
        sim.fill("mavlink", self.server.step, min(cfg.rate, 1.0 / sim.dt))

    def start(self) -> None:
        cfg = self.server.cfg
        try:
            self.server.start()
        except OSError as e:
            self.server.close()
            raise SetupError(
                f"mavlink: cannot open the endpoints ({e}); another program (PX4 SITL, another run) may use "
                f"ports {cfg.localPort}+/{cfg.gcsLocalPort}+: set mavlink.localPort / gcsLocalPort (0 = any)"
            ) from None
        except ValueError as e:
            self.server.close()
            raise SetupError(f"mavlink: {e}") from None

    def telemetry_columns(self) -> dict[str, np.ndarray]:
        return self.server.telemetry_columns()

    def summary(self) -> dict[str, Any]:
        return self.server.summary()

    def close(self) -> None:
        self.server.close()


def mavlink_of(sim: Simulation) -> MavlinkServer | None:
    """The MAVLink server of ``sim`` (None when the run has none)."""
    ext = sim.extension(MavlinkExtension)
    return None if ext is None else ext.server


@register_extension
def _geodetic(sim: Simulation) -> GeodeticColumns | None:
    return GeodeticColumns(sim) if sim.recorder is not None else None  # columns only matter when recording


@register_extension
def _mavlink(sim: Simulation) -> MavlinkExtension | None:
    if not mavlink_requested(sim.options, sim.scenario):
        return None
    cfg = getattr(sim.scenario, "mavlink", None) or Mavlink()
    if not cfg.enabled:
        cfg = cfg.model_copy(update={"enabled": True})
    opt = sim.options.get("mavlink")
    if isinstance(opt, dict):  # API callers may override keys: options={"mavlink": {"basePort": 24540}}
        cfg = Mavlink.model_validate({**cfg.model_dump(), **opt})
    return MavlinkExtension(sim, cfg)
