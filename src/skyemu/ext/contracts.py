"""Contracts between extensions: small ``typing.Protocol`` s that one extension implements and others use.

An extension never reaches another through attributes of the simulation; it asks for what it needs with
:meth:`Simulation.extension(Contract) <skyemu.sim.simulation.Simulation.extension>`, which returns the first
extension that implements the contract (or None). The protocols are ``runtime_checkable`` so that lookup is
an ``isinstance`` test; the implementing classes need not import this module (structural typing), and
``tests/unit/test_contracts.py`` checks that the shipped extensions really implement them.

==================  ==============================  =========================================================
contract            implemented by                  used by
==================  ==============================  =========================================================
:class:`RadioView`  network extension               viewer (RSSI, serving station, coverage rings),
                                                    learning envs (RSSI, SNR, serving station)
:class:`TrafficView` network extension              learning envs (datagrams sent / delivered per vehicle)
:class:`LidarView`  sensors extension               viewer (the selected vehicle's LiDAR hits)
:class:`DepthView`  sensors extension               viewer (the selected vehicle's depth image)
:class:`MissionView` logistics extension            viewer (mission status, carried package)
:class:`MissionLinkProvider` network extension      logistics (missions over the radio)
:class:`CoverageProvider` network extension         logistics drones (react to coverage loss)
==================  ==============================  =========================================================
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class RadioView(Protocol):
    """Per-vehicle radio state: ``rssi_dbm`` (N,) dBm and ``snr_db`` (N,) dB (serving station, or the best
    one when not connected), ``serving`` (N,) station index or −1, ``connected`` (N,) bool,
    ``coverage_radius_m`` (B,) m per base station."""

    @property
    def rssi_dbm(self) -> np.ndarray: ...

    @property
    def snr_db(self) -> np.ndarray: ...

    @property
    def serving(self) -> np.ndarray: ...

    @property
    def connected(self) -> np.ndarray: ...

    @property
    def coverage_radius_m(self) -> np.ndarray: ...


@runtime_checkable
class TrafficView(Protocol):
    """Per-node datagram counters since the start of the run: ``sent`` (N + B,) unicast datagrams sent and
    ``delivered`` (N + B,) of them delivered end to end, by sender (vehicles first, then base stations)."""

    @property
    def sent(self) -> np.ndarray: ...

    @property
    def delivered(self) -> np.ndarray: ...


@runtime_checkable
class LidarView(Protocol):
    """``lidar_points_w(i)`` → (M, 3) world-frame hits of vehicle i's latest scan (m); (0, 3) if none."""

    def lidar_points_w(self, i: int) -> np.ndarray: ...


@runtime_checkable
class DepthView(Protocol):
    """``depth_image(i)`` → (H, W) float32 depth in metres of vehicle i's latest photo, None if none."""

    def depth_image(self, i: int) -> np.ndarray | None: ...


@runtime_checkable
class MissionView(Protocol):
    """``mission_status(i)`` → mission status text of vehicle i ("" without a mission);
    ``package_of(i)`` → name of the package vehicle i carries, None if none."""

    def mission_status(self, i: int) -> str: ...

    def package_of(self, i: int) -> str | None: ...


@runtime_checkable
class MissionLink(Protocol):
    """Mission delivery between the logistics centre and the drones (JSON-able dicts shaped like the
    original's ``MissionInfo.Mission`` and ``DroneInfo``)."""

    def send(self, drone_index: int, mission: dict[str, Any]) -> None: ...

    def on_receive(self, drone_index: int, callback: Callable[[dict[str, Any]], None]) -> None: ...

    def report(self, drone_index: int, status: dict[str, Any]) -> None: ...

    def on_status(self, callback: Callable[[int, dict[str, Any]], None]) -> None: ...


@runtime_checkable
class MissionLinkProvider(Protocol):
    """An extension that carries missions (e.g. over the radio): ``mission_link()`` → its link."""

    def mission_link(self) -> MissionLink: ...


@runtime_checkable
class Coverage(Protocol):
    """Per-vehicle coverage: ``online`` (N,) bool, ``on_change(cb(i, online, t))``."""

    online: np.ndarray

    def on_change(self, callback: Callable[[int, bool, float], None]) -> None: ...


@runtime_checkable
class CoverageProvider(Protocol):
    """An extension that knows which vehicles are in radio coverage: ``coverage_monitor()``."""

    def coverage_monitor(self) -> Coverage: ...


__all__ = [
    "Coverage",
    "CoverageProvider",
    "DepthView",
    "LidarView",
    "MissionLink",
    "MissionLinkProvider",
    "MissionView",
    "RadioView",
    "TrafficView",
]
