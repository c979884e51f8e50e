"""The ``navigation`` scenario section (re-exported from :mod:`skyemu.scenario.navigation`, where the
scenario schema, which sits below the sensors, defines it)."""

from skyemu.scenario.navigation import Barometer, Gnss, Imu, Magnetometer, NavGroup, Navigation

__all__ = ["Barometer", "Gnss", "Imu", "Magnetometer", "NavGroup", "Navigation"]
