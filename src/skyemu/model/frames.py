"""Frame helpers (re-exported from :mod:`skyemu.frames`, the one place they live)."""

from skyemu.frames import compass_deg, euler_deg, yaw_of

__all__ = ["compass_deg", "euler_deg", "yaw_of"]
