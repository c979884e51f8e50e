"""Scenario keys of the interop package (``world.geoOrigin``, the ``mavlink`` section): re-exported from
:mod:`skyemu.scenario.interop`, where the scenario schema, which sits below this package, defines them."""

from skyemu.scenario.interop import (
    DEFAULT_ALT,
    DEFAULT_LAT,
    DEFAULT_LON,
    GeoOrigin,
    Mavlink,
    mavlink_requested,
)

__all__ = ["DEFAULT_ALT", "DEFAULT_LAT", "DEFAULT_LON", "GeoOrigin", "Mavlink", "mavlink_requested"]
