"""Interoperability with the drone software world: the geodetic frame and PX4-compatible MAVLink endpoints.

* :mod:`.geodetic` — the WGS84 frame of a run (``world.geoOrigin``): ENU metres ↔ latitude, longitude,
  altitude above mean sea level, and ENU ↔ NED helpers (pymap3d does the geodesy);
* :mod:`.config` — the ``mavlink`` scenario section and ``world.geoOrigin`` (pydantic);
* :mod:`.mavlink` — one MAVLink 2 vehicle per drone behaving as PX4 SITL presents itself (ports, ids,
  modes, streams, commands, missions, parameters, failsafes), over UDP or the simulated network;
* :mod:`.extension` — the one adapter that plugs both into a run (telemetry ``lat``/``lon``/``alt_msl``
  columns, the ``mavlink`` stage).

May import numpy, pymap3d, pydantic, pymavlink (only :mod:`.mavlink`), :mod:`skyemu.scenario`,
:mod:`skyemu.model`, :mod:`skyemu.sensors.navigation`; only :mod:`.extension` imports :mod:`skyemu.sim`.
The scenario keys (:mod:`.config`) are defined in :mod:`skyemu.scenario.interop` and the geodetic frame
(:mod:`.geodetic`) in :mod:`skyemu.model.geodetic`, both below the packages that use them.

Layer: may import control, ext, frames, model, net, scenario, sensors.
"""
