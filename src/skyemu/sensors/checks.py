"""Scenario rules about sensors (registered with :func:`skyemu.scenario.checks.register_check`; imported by
:mod:`skyemu.behaviors.route`, hence whenever a scenario is validated)."""

from __future__ import annotations

from skyemu.scenario.checks import register_check
from skyemu.scenario.errors import Problem
from skyemu.scenario.schema import Scenario

MM_MAX = (
    65535  #: largest 16-bit depth value, mm (as skyemu.sensors.camera.MM_MAX; not imported: no numba here)
)


def check_sensors(scn: Scenario) -> tuple[list[Problem], list[Problem]]:
    """Warnings: LiDAR scans rarer than the run, depth beyond the 16-bit PNG range."""
    warnings: list[Problem] = []
    for k, p in enumerate(scn.players):
        f = p.lidarFeatures
        if f is not None and p.has_lidar():
            period = f.numRaysHorizontal * f.numRaysVertical / f.pointsPerSecond
            if period > scn.duration:
                warnings.append(
                    Problem(
                        f"players[{k}].lidarFeatures.pointsPerSecond",
                        f"{f.pointsPerSecond:g} rays/s for {f.numRaysHorizontal}×{f.numRaysVertical} rays "
                        f"is one scan every {period:g} s, longer than the run ({scn.duration:g} s); the "
                        "original used "
                        "7000–10000",
                    )
                )
        c = p.depthCameraFeatures
        if c is not None and p.has_depth_camera() and c.farClipPlane * 1000 > MM_MAX:
            warnings.append(
                Problem(
                    f"players[{k}].depthCameraFeatures.farClipPlane",
                    f"{c.farClipPlane:g} m exceeds the 16-bit millimetre PNG range (65.535 m): farther "
                    "depths "
                    "saturate there (the preview keeps the full range)",
                )
            )
    return [], warnings


register_check(check_sensors)
