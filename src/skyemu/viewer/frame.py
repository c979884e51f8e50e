"""One display snapshot of every vehicle (live: copied from the run's state; replay: read from telemetry).

The live viewer copies what it draws into a :class:`Frame` on the simulation thread (a few small array
copies) and hands it to its publisher thread, so drawing never touches arrays the simulation is writing.

Optional data from other extensions is read defensively (their absence leaves NaN / −1 / empty):

- network (an extension named ``network``, or ``sim.network``): ``rssi_dbm`` (N,) dBm, ``serving`` (N,)
  base-station index or −1, ``coverage_radius_m`` (B,) or a scalar, m.
- sensors (an extension named ``sensors``): ``lidar_points_w(i) -> (M, 3)`` world-frame hits of vehicle i's
  latest scan and ``depth_image(i) -> (H, W)`` array (uint8 grey or uint16 / float metres) or None.
- logistics (an extension named ``logistics``): ``package_of(i) -> str | None``, ``mission_status(i) -> str``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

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
        w, x, y, z = (float(c) for c in self.wxyz[i])
        roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
        pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
        yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        return math.degrees(roll), math.degrees(pitch), math.degrees(yaw)


def rssi_bars(rssi_dbm: float) -> int:
    """Signal bars 0–4 from RSSI (dBm): ≥ −67 → 4, ≥ −75 → 3, ≥ −82 → 2, ≥ −90 → 1, else (or unknown) 0."""
    if rssi_dbm is None or not math.isfinite(rssi_dbm):
        return 0
    for bars, floor in ((4, -67.0), (3, -75.0), (2, -82.0), (1, -90.0)):
        if rssi_dbm >= floor:
            return bars
    return 0


def extension(sim: Simulation, *names: str) -> Any:
    """The first extension of ``sim`` whose ``name`` is one of ``names`` (or a ``sim.<name>`` attribute)."""
    for ext in getattr(sim, "extensions", []):
        if getattr(ext, "name", None) in names:
            return ext
    for name in names:
        obj = getattr(sim, name, None)
        if obj is not None:
            return obj
    return None


def _vector(obj: Any, attr: str, n: int, fill: float) -> np.ndarray:
    """``obj.attr`` as a float (n,) array (padded with ``fill``), or all ``fill`` when absent/unreadable."""
    out = np.full(n, fill, dtype=float)
    if obj is None:
        return out
    try:
        val = getattr(obj, attr, None)
        if callable(val):
            val = val()
        if val is None:
            return out
        a = np.asarray(val, dtype=float).ravel()
        m = min(n, a.size)
        out[:m] = a[:m]
    except Exception:  # another engineer's extension: never let it break the view
        pass
    return out


def _call(obj: Any, attr: str, *args: Any) -> Any:
    fn = getattr(obj, attr, None) if obj is not None else None
    if fn is None:
        return None
    try:
        return fn(*args) if callable(fn) else fn
    except Exception:
        return None


def coverage_radii(sim: Simulation, n_bs: int) -> np.ndarray:
    """(B,) coverage radius of each base station, m (NaN where the network does not say)."""
    net = extension(sim, "network", "simnet", "net")
    return _vector(net, "coverage_radius_m", n_bs, math.nan) if net is not None else np.full(n_bs, math.nan)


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
    net = extension(sim, "network", "simnet", "net")
    sensors = extension(sim, "sensors")
    logistics = extension(sim, "logistics")
    status = [""] * n
    package = [""] * n
    if logistics is not None:
        for i in range(n):  # low rate (display), per vehicle by nature (strings)
            s = _call(logistics, "mission_status", i)
            p = _call(logistics, "package_of", i)
            status[i] = "" if s is None else str(s)
            package[i] = "" if p is None else str(p)
    lidar = depth = None
    if sensors is not None and 0 <= selected < n:
        pts = _call(sensors, "lidar_points_w", selected)
        if pts is not None:
            try:
                lidar = np.asarray(pts, dtype=np.float32).reshape(-1, 3)
            except ValueError:
                lidar = None
        img = _call(sensors, "depth_image", selected)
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
        rssi_dbm=_vector(net, "rssi_dbm", n, math.nan),
        serving=_vector(net, "serving", n, -1.0).astype(np.int64),
        payload_kg=payload,
        status=status,
        package=package,
        lidar_w=lidar,
        depth=depth,
    )
