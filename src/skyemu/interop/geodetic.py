"""The geodetic frame of a run (re-exported from :mod:`skyemu.model.geodetic`, part of the world model)."""

from skyemu.model.geodetic import GeoFrame, enu_to_ned, frame_of, ned_to_enu, yaw_enu_to_ned, yaw_ned_to_enu

__all__ = ["GeoFrame", "enu_to_ned", "frame_of", "ned_to_enu", "yaw_enu_to_ned", "yaw_ned_to_enu"]
