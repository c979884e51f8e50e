"""One display snapshot of every vehicle (live: copied from the run's state; replay: read from telemetry).

The live viewer copies what it draws into a :class:`Frame` on the simulation thread (a few small array
copies) and hands it to its publisher thread, so drawing never touches arrays the simulation is writing.

Data from other extensions comes through the contracts of :mod:`skyemu.ext.contracts`, looked up with
``sim.extension(Contract)`` (an absent provider leaves NaN / −1 / empty):

- :class:`~skyemu.ext.contracts.RadioView` (the network): ``rssi_dbm`` (N,) dBm, ``serving`` (N,)
  base-station index or −1, ``coverage_radius_m`` (B,) m.
- :class:`~skyemu.ext.contracts.LidarView` / :class:`~skyemu.ext.contracts.DepthView` (the sensors):
  ``lidar_points_w(i) -> (M, 3)`` world-frame hits of vehicle i's latest scan, ``depth_image(i) -> (H, W)``
  metres or None.
- :class:`~skyemu.ext.contracts.MissionView` (logistics): ``mission_status(i) -> str``,
  ``package_of(i) -> str | None``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from skyemu.ext.contracts import DepthView, LidarView, MissionView, RadioView
from skyemu.frames import euler_deg

if TYPE_CHECKING:
    from skyemu.sim.simulation import Simulation


@dataclass
class Frame:
    """Everything the view shows at simulation time ``t`` (N vehicles, drones first).

    Attributes:
        pos (N, 3) m, wxyz (N, 4), vel (N, 3) m/s, target (N, 4) target position m and yaw rad.
        task (N,) task labels; battery_pct / battery_v (N,) (NaN for cars); armed (N,) bool.
        rssi_dbm (N,) (NaN: unknown); serving (N,) base-station index (−1: none); payload_kg (N,).
        status (N,) mission status text ("" when no logistics); package (N,) package name ("" if none).
        lidar_w (M, 3) and depth: the selected vehicle's latest LiDAR hits and depth image, if any.
    """

    t: float
    pos: np.ndarray
    wxyz: np.ndarray
    vel: np.ndarray
    target: np.ndarray
    task: list[str]
    battery_pct: np.ndarray
    battery_v: np.ndarray
    armed: np.ndarray
    rssi_dbm: np.ndarray
    serving: np.ndarray
    payload_kg: np.ndarray
    status: list[str] = field(default_factory=list)
    package: list[str] = field(default_factory=list)
    lidar_w: np.ndarray | None = None
    depth: np.ndarray | None = None

    @property
    def n(self) -> int:
        """Number of vehicles."""
        return len(self.pos)

    def euler_deg(self, i: int) -> tuple[float, float, float]:
        """Roll, pitch, yaw (ZYX, degrees) of vehicle ``i``."""
        roll, pitch, yaw = euler_deg(self.wxyz[i])
        return float(roll[0]), float(pitch[0]), float(yaw[0])


def rssi_bars(rssi_dbm: float) -> int:
    """Signal bars 0–4 from RSSI (dBm): ≥ −67 → 4, ≥ −75 → 3, ≥ −82 → 2, ≥ −90 → 1, else (or unknown) 0."""
    if rssi_dbm is None or not math.isfinite(rssi_dbm):
        return 0
    for bars, floor in ((4, -67.0), (3, -75.0), (2, -82.0), (1, -90.0)):
        if rssi_dbm >= floor:
            return bars
    return 0


def _vector(val: Any, n: int, fill: float) -> np.ndarray:
    """``val`` as a float (n,) array (padded with ``fill``)."""
    out = np.full(n, fill, dtype=float)
    a = np.asarray(val, dtype=float).ravel()
    m = min(n, a.size)
    out[:m] = a[:m]
    return out


def coverage_radii(sim: Simulation, n_bs: int) -> np.ndarray:
    """(B,) coverage radius of each base station, m (NaN without a radio provider)."""
    radio = sim.extension(RadioView)
    return np.full(n_bs, math.nan) if radio is None else _vector(radio.coverage_radius_m, n_bs, math.nan)


def from_sim(sim: Simulation, selected: int) -> Frame:
    """A snapshot of ``sim`` now; the selected vehicle's sensor outputs are included."""
    st = sim.state
    model = sim.model
    n, nd = model.n, model.n_drones
    names = st.task_names
    bat = np.full(n, math.nan)
    volt = np.full(n, math.nan)
    bat[:nd] = st.soc * 100.0
    volt[:nd] = st.voltage_v
    armed = np.zeros(n, dtype=bool)
    armed[:nd] = st.armed
    payload = np.zeros(n)
    payload[:nd] = st.payload_kg
    target = np.empty((n, 4))
    target[:, 0:3] = st.target[:, 0:3]
    target[:, 3] = st.target[:, 6]
    radio = sim.extension(RadioView)
    lidar_view = sim.extension(LidarView)
    depth_view = sim.extension(DepthView)
    missions = sim.extension(MissionView)
    status = [""] * n
    package = [""] * n
    if missions is not None:
        for i in range(n):  # low rate (display), per vehicle by nature (strings)
            status[i] = missions.mission_status(i)
            package[i] = missions.package_of(i) or ""
    lidar = depth = None
    if 0 <= selected < n:
        if lidar_view is not None:
            pts = lidar_view.lidar_points_w(selected)
            lidar = np.asarray(pts, dtype=np.float32).reshape(-1, 3) if len(pts) else None
        if depth_view is not None:
            img = depth_view.depth_image(selected)
            depth = None if img is None else np.asarray(img).copy()
    return Frame(
        t=float(sim.t),
        pos=st.all_pos_w(),
        wxyz=st.all_quat_w(),
        vel=st.all_vel_w(),
        target=target,
        task=np.asarray(names, dtype=object)[st.task].tolist(),
        battery_pct=bat,
        battery_v=volt,
        armed=armed,
        rssi_dbm=np.full(n, math.nan) if radio is None else _vector(radio.rssi_dbm, n, math.nan),
        serving=(np.full(n, -1.0) if radio is None else _vector(radio.serving, n, -1.0)).astype(np.int64),
        payload_kg=payload,
        status=status,
        package=package,
        lidar_w=lidar,
        depth=depth,
    )
