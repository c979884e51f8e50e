# pyright: reportCallIssue=false
# (pymavlink's generated ``*_encode`` methods are called with *-unpacked tuples: pyright cannot count them)
"""The MAVLink endpoints of a run: one PX4-like vehicle per chosen drone with an API link and a GCS link.

Each tick of the ``mavlink`` stage (``mavlink.rate``, default 50 Hz of simulated time) the server
1. drains every link's socket and handles the messages (commands → ``COMMAND_ACK``, mission and parameter
   protocols, offboard set-points, ``TIMESYNC``, heartbeats for the data-link-loss failsafe);
2. updates each vehicle (landed detection, failsafes, the flight mode moving the drone's target);
3. sends the streams that are due on each link, built from one batched snapshot of the state (geodetic
   position, NED velocities, attitude, navigation-sensor outputs).

Times in messages: ``time_boot_ms`` / ``time_usec`` are simulated time since the run started;
``SYSTEM_TIME.time_unix_usec`` is the wall-clock time of the run start plus simulated time.
"""

from __future__ import annotations

import math
import struct
import time
from typing import TYPE_CHECKING, Any

import numpy as np
from pymavlink.dialects.v20 import common as m2

from skyemu.interop.config import Mavlink
from skyemu.interop.geodetic import enu_to_ned, frame_of, ned_to_enu
from skyemu.interop.mavlink import px4
from skyemu.interop.mavlink.link import Link
from skyemu.interop.mavlink.vehicle import MissionItem, Setpoint, Vehicle
from skyemu.model.arrays import MAX_THRUST

if TYPE_CHECKING:
    from skyemu.sim.simulation import Simulation

MAV_RESULT_ACCEPTED = m2.MAV_RESULT_ACCEPTED
MAV_RESULT_DENIED = m2.MAV_RESULT_DENIED
MAV_RESULT_UNSUPPORTED = m2.MAV_RESULT_UNSUPPORTED
MAV_RESULT_FAILED = m2.MAV_RESULT_FAILED
#: SYS_STATUS sensor bits reported present / enabled / healthy (gyro, accel, mag, baro, GPS, position
#: control, motors, AHRS, battery, pre-arm check)
SENSORS = (
    m2.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | m2.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | m2.MAV_SYS_STATUS_SENSOR_3D_MAG
    | m2.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | m2.MAV_SYS_STATUS_SENSOR_GPS
    | m2.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | m2.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | m2.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | m2.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | m2.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | m2.MAV_SYS_STATUS_AHRS
    | m2.MAV_SYS_STATUS_SENSOR_BATTERY
    | m2.MAV_SYS_STATUS_PREARM_CHECK
)
CAPABILITIES = (
    m2.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | m2.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    | m2.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | m2.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | m2.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | m2.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | m2.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | m2.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)
MSG_NAMES: dict[int, str] = {
    0: "HEARTBEAT",
    1: "SYS_STATUS",
    2: "SYSTEM_TIME",
    24: "GPS_RAW_INT",
    29: "SCALED_PRESSURE",
    30: "ATTITUDE",
    31: "ATTITUDE_QUATERNION",
    32: "LOCAL_POSITION_NED",
    33: "GLOBAL_POSITION_INT",
    42: "MISSION_CURRENT",
    49: "GPS_GLOBAL_ORIGIN",
    74: "VFR_HUD",
    105: "HIGHRES_IMU",
    111: "TIMESYNC",
    141: "ALTITUDE",
    147: "BATTERY_STATUS",
    148: "AUTOPILOT_VERSION",
    242: "HOME_POSITION",
    245: "EXTENDED_SYS_STATE",
}
MSG_IDS = {v: k for k, v in MSG_NAMES.items()}
FLIGHT_CMDS = (20, 21, 22, 176, 192, 300, 400)  # commands that take the vehicle over from the scenario


class _Upload:
    """An upload in progress (MISSION_COUNT received): the items so far, the next seq, retries."""

    def __init__(self, count: int, mission_type: int, link: Link, t: float) -> None:
        self.count = count
        self.mission_type = mission_type
        self.link = link
        self.items: list[MissionItem] = []
        self.t_req = t
        self.tries = 0


class MavlinkServer:
    """Every MAVLink vehicle of a run (see the module docstring). :attr:`vehicles` in system-id order."""

    def __init__(self, sim: Simulation, cfg: Mavlink) -> None:
        self.sim = sim
        self.cfg = cfg
        self.frame = frame_of(sim.scenario)
        model = sim.model
        self.drones = self._choose(cfg, model)
        self.vehicles: list[Vehicle] = []
        self.links: list[list[Link]] = []
        self.unix0 = time.time()
        self.uploads: dict[int, _Upload] = {}
        self.nav: Any = None
        self.stats = {"rx": 0, "tx": 0, "commands": 0, "acks": {}}
        self._gnss_t = np.full(len(self.drones), -1.0)
        self._bad: set[str] = set()
        self.radio: Any = None  # SimRadio when the datagrams cross the simulated network
        self.ports: list[list[int]] = []
        for k, i in enumerate(self.drones):
            v = Vehicle(sim, i, cfg.systemIdBase + k, self.frame, self._emitter(i))
            v.reached_cb = lambda seq, k=k: self._broadcast(k, "mission_item_reached", seq)
            v.current_cb = lambda seq, k=k: self._send_current(k)
            self.vehicles.append(v)

    def open_links(self) -> None:
        """Open every vehicle's links: host sockets, or sockets in the drones' namespaces in emulated mode
        (called from :meth:`start`, once every extension of the run exists)."""
        sim, cfg = self.sim, self.cfg
        emu = self._emu_addresses(sim, cfg)
        try:
            for k, i in enumerate(self.drones):
                sysid = cfg.systemIdBase + k
                lp, gp = _port(cfg.localPort, k), _port(cfg.gcsLocalPort, k)
                if emu is None:
                    links = [Link("api", sysid, cfg.bind, lp, cfg.basePort + k, px4.ONBOARD_RATES)]
                    if cfg.gcs:
                        links.append(Link("gcs", sysid, cfg.bind, gp, cfg.gcsPort, px4.NORMAL_RATES))
                else:  # sockets inside the drone's namespace, on its wlan0 address
                    ns, ip, ground_ip, gcs_ip = emu(i)
                    from skyemu.interop.mavlink.link import open_socket
                    from skyemu.net.emu.nsexec import in_netns

                    socks = in_netns(
                        [ns], lambda _ns, ip=ip, lp=lp, gp=gp: [open_socket(ip, lp), open_socket(ip, gp)]
                    )[ns]
                    links = [
                        Link(
                            "api",
                            sysid,
                            ip,
                            lp,
                            cfg.basePort + k,
                            px4.ONBOARD_RATES,
                            remote_ip=ground_ip,
                            sock=socks[0],
                        )
                    ]
                    if cfg.gcs:
                        links.append(
                            Link(
                                "gcs",
                                sysid,
                                ip,
                                gp,
                                cfg.gcsPort,
                                px4.NORMAL_RATES,
                                remote_ip=gcs_ip,
                                sock=socks[1],
                            )
                        )
                    else:
                        socks[1].close()
                self.links.append(links)
                self.ports.append([ln.local_port for ln in links])
        except OSError:
            self.close()
            raise

    @staticmethod
    def _emu_addresses(sim: Simulation, cfg: Mavlink) -> Any:
        """In emulated mode (``--network emu``, transport ``auto``): ``f(i) -> (netns, wlan0 ip, ground ip,
        GCS ip)`` of drone i; the ground station is ``mavlink.station`` (default the centre station); the GCS
        link goes to the host (``10.254.0.1``) when ``network.emulation.uplink`` is on. None otherwise."""
        from skyemu.net.simnet.extension import NetworkExtension

        network = sim.extension(NetworkExtension)
        emu = None if network is None else network.emu
        if network is None or emu is None or cfg.transport != "auto" or emu.fleet is None:
            return None
        names = list(network.station_names)
        if not names:
            raise ValueError("MAVLink in emulated mode needs a base station for the ground station")
        station = cfg.station or network.cfg.centre or names[0]
        if station not in names:
            raise ValueError(
                f"mavlink.station {station!r} is not a base station (stations: {', '.join(names)})"
            )
        nodes = emu.fleet.nodes
        ground = nodes[emu.n_vehicles + names.index(station)]
        host = next((u.host_ip for u in emu.fleet.uplinks), None)
        return lambda i: (nodes[i].netns, nodes[i].ip, ground.ip, host or ground.ip)

    @staticmethod
    def _choose(cfg: Mavlink, model: Any) -> list[int]:
        nd = model.n_drones
        if cfg.drones is None:
            return list(range(nd))
        names = model.names
        out = []
        for key in cfg.drones:
            hits = [i for i in range(nd) if names[i] == key or model.player(i).group == key]
            if not hits:
                raise ValueError(
                    f"mavlink.drones: no drone or group named {key!r} (drones: {', '.join(names[:nd])})"
                )
            out += [i for i in hits if i not in out]
        return out

    def _emitter(self, i: int) -> Any:
        name = self.sim.model.names[i]
        return lambda kind, **f: self.sim.emit(kind, vehicle=name, **f)

    def start(self) -> None:
        from skyemu.sensors.navigation import navigation_of

        nav = navigation_of(self.sim)
        self.nav = nav.sensors if nav is not None else None
        self.open_links()
        self.radio = self._radio()

    def _radio(self) -> Any:
        """The simulated-radio carrier when the datagrams must cross the simulated network."""
        from skyemu.interop.mavlink.radio import SimRadio
        from skyemu.net.simnet.extension import NetworkExtension

        network = self.sim.extension(NetworkExtension)
        mode = None if network is None else network.mode
        want = self.cfg.transport
        if want == "udp" or (want == "auto" and mode != "sim"):
            return None
        if network is None or mode != "sim":
            raise ValueError("mavlink.transport 'sim' needs the simulated network (skyemu run --network sim)")
        return SimRadio(self, network, self.cfg.station)
        self.sim.emit(
            "mavlink_start",
            vehicles={
                self.sim.model.names[v.i]: {"sysid": v.sysid, "ports": ports}
                for v, ports in zip(self.vehicles, self.ports, strict=True)
            },
            api_ports=[self.cfg.basePort + k for k in range(len(self.vehicles))],
            gcs_port=self.cfg.gcsPort,
        )

    def endpoint(self, k: int) -> dict[str, Any]:
        """Ports of vehicle ``k``: ``{"sysid", "api_local", "api_remote", "gcs_local"}``."""
        links = self.links[k]
        out = {
            "sysid": self.vehicles[k].sysid,
            "api_local": links[0].local_port,
            "api_remote": links[0].remote,
        }
        if len(links) > 1:
            out["gcs_local"] = links[1].local_port
        return out

    # ------------------------------------------------------------------------------------- the tick
    def step(self) -> None:
        """The ``mavlink`` stage (see the module docstring)."""
        sim = self.sim
        t = sim.t
        dt = sim.every(min(self.cfg.rate, 1.0 / sim.dt)) * sim.dt
        radio = self.radio
        for k, links in enumerate(self.links):
            for link in links:
                for data, addr in link.receive():
                    if radio is not None:  # over the simulated radio: the vehicle gets it later, or never
                        link.remote = (addr[0], addr[1])
                        radio.downlink(k, link, data)
                        continue
                    for msg in link.parse(data, addr):
                        self.stats["rx"] += 1
                        self._handle(k, link, msg, t)
        self._check_uploads(t)
        contact = sim.contacts.in_contact
        for v in self.vehicles:
            v.update_landed(t, bool(contact[v.i]))
            v.update(t, dt)
        self._stream(t)
        for links in self.links:
            for link in links:
                link.flush()

    def deliver_in(self, k: int, link: Link, data: bytes) -> None:
        """Handle a datagram that reached vehicle ``k`` by another path (the simulated radio); replies go
        out with the next tick's flush."""
        for msg in link.parse(data, None):
            self.stats["rx"] += 1
            self._handle(k, link, msg, self.sim.t)

    # ---------------------------------------------------------------------------------- receiving
    def _handle(self, k: int, link: Link, msg: Any, t: float) -> None:
        v = self.vehicles[k]
        typ = msg.get_type()
        tgt = getattr(msg, "target_system", 0)
        if typ != "HEARTBEAT" and tgt not in (0, v.sysid):
            return
        if msg.get_srcSystem() != v.sysid:
            v.last_rx_t = t
        fn = getattr(self, f"_on_{typ.lower()}", None)
        if fn is not None:
            fn(k, link, msg, t)

    def _on_command_long(self, k: int, link: Link, msg: Any, t: float) -> None:
        p = [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7]
        alt = None if not math.isfinite(p[6]) else p[6]
        lat = p[4] if math.isfinite(p[4]) else None
        lon = p[5] if math.isfinite(p[5]) else None
        self._command(k, link, msg, t, msg.command, p, lat, lon, alt, frame=m2.MAV_FRAME_GLOBAL)

    def _on_command_int(self, k: int, link: Link, msg: Any, t: float) -> None:
        p = [msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z]
        has_xy = msg.x != 0 or msg.y != 0
        lat = msg.x * 1e-7 if has_xy and msg.x != 0x7FFFFFFF else None
        lon = msg.y * 1e-7 if has_xy and msg.y != 0x7FFFFFFF else None
        alt = msg.z if math.isfinite(msg.z) else None
        self._command(k, link, msg, t, msg.command, p, lat, lon, alt, frame=msg.frame)

    def _ack(self, link: Link, msg: Any, command: int, result: int, param2: int = 0) -> None:
        link.mav.send(
            link.mav.command_ack_encode(
                command, result, 0, param2, msg.get_srcSystem(), msg.get_srcComponent()
            )
        )
        self.stats["acks"][result] = self.stats["acks"].get(result, 0) + 1

    def _goal_alt(self, v: Vehicle, alt: float | None, frame: int) -> float | None:
        """ENU z of a command altitude (MSL for GLOBAL frames, relative to home otherwise)."""
        if alt is None:
            return None
        if frame in (m2.MAV_FRAME_GLOBAL, m2.MAV_FRAME_GLOBAL_INT):
            return alt - self.frame.alt0
        return v.home[2] + alt

    def _command(
        self,
        k: int,
        link: Link,
        msg: Any,
        t: float,
        cmd: int,
        p: list[float],
        lat: float | None,
        lon: float | None,
        alt: float | None,
        frame: int,
    ) -> None:
        v = self.vehicles[k]
        self.stats["commands"] += 1
        ok, res = True, MAV_RESULT_ACCEPTED
        if cmd == m2.MAV_CMD_COMPONENT_ARM_DISARM:
            ok, _ = v.arm(t) if p[0] > 0.5 else v.disarm(force=abs(p[1] - 21196.0) < 0.5)
            res = MAV_RESULT_ACCEPTED if ok else MAV_RESULT_DENIED
        elif cmd == m2.MAV_CMD_NAV_TAKEOFF:
            z = self._goal_alt(v, alt, frame)
            ok, _ = v.takeoff(t, z)
            res = MAV_RESULT_ACCEPTED if ok else MAV_RESULT_DENIED
        elif cmd == m2.MAV_CMD_NAV_LAND:
            v.set_mode("LAND", t)
        elif cmd == m2.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            v.set_mode("RTL", t)
        elif cmd == m2.MAV_CMD_DO_REPOSITION:
            p0 = v.pos
            z = self._goal_alt(v, alt, frame)
            if lat is not None and lon is not None:
                goal = self.frame.to_enu(lat, lon, self.frame.alt0)[0]
                goal[2] = p0[2] if z is None else z
            else:
                goal = np.array([p0[0], p0[1], p0[2] if z is None else z])
            yaw = math.pi / 2 - math.radians(p[3]) if math.isfinite(p[3]) else None
            ok, _ = v.reposition(t, goal, p[0] if p[0] > 0 else None, yaw)
            res = MAV_RESULT_ACCEPTED if ok else MAV_RESULT_DENIED
        elif cmd == m2.MAV_CMD_DO_SET_MODE:
            name = (
                px4.mode_name(int(p[1]), int(p[2]))
                if int(p[0]) & m2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                else None
            )
            if name is None:
                res = MAV_RESULT_UNSUPPORTED
            else:
                ok, _ = v.set_mode(name, t)
                res = MAV_RESULT_ACCEPTED if ok else MAV_RESULT_DENIED
        elif cmd == m2.MAV_CMD_DO_CHANGE_SPEED:
            if p[1] > 0:
                v.change_speed(p[1])
            else:
                res = MAV_RESULT_DENIED if p[1] != -1 else MAV_RESULT_ACCEPTED
        elif cmd == m2.MAV_CMD_MISSION_START:
            if int(p[0]) > 0:
                v.mission_seq = int(p[0])
            ok, _ = v.set_mode("MISSION", t)
            res = MAV_RESULT_ACCEPTED if ok else MAV_RESULT_DENIED
        elif cmd == m2.MAV_CMD_DO_SET_MISSION_CURRENT:
            res = MAV_RESULT_ACCEPTED if self._set_current(k, int(p[0])) else MAV_RESULT_DENIED
        elif cmd == m2.MAV_CMD_DO_PAUSE_CONTINUE:
            ok, _ = v.set_mode("MISSION" if p[0] > 0.5 else "HOLD", t)
            res = MAV_RESULT_ACCEPTED if ok else MAV_RESULT_DENIED
        elif cmd == m2.MAV_CMD_SET_MESSAGE_INTERVAL:
            name = MSG_NAMES.get(int(p[0]))
            if name is None:
                res = MAV_RESULT_UNSUPPORTED
            else:
                link.set_interval(name, None if p[1] == 0 else (-1.0 if p[1] < 0 else p[1] * 1e-6))
        elif cmd == m2.MAV_CMD_GET_MESSAGE_INTERVAL:
            name = MSG_NAMES.get(int(p[0]))
            iv = link.intervals.get(name, 0.0) if name else 0.0
            self._ack(link, msg, cmd, res)
            link.mav.send(link.mav.message_interval_encode(int(p[0]), int(iv * 1e6) if iv > 0 else -1))
            return
        elif cmd == m2.MAV_CMD_REQUEST_MESSAGE:
            name = MSG_NAMES.get(int(p[0]))
            if name is None:
                res = MAV_RESULT_UNSUPPORTED
            else:
                self._ack(link, msg, cmd, res)
                self._send_stream(k, link, name, t, self._snapshot())
                return
        elif cmd == m2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._ack(link, msg, cmd, res)
            self._send_stream(k, link, "AUTOPILOT_VERSION", t, None)
            return
        else:
            res = MAV_RESULT_UNSUPPORTED
        self._ack(link, msg, cmd, res)

    def _on_set_mode(self, k: int, link: Link, msg: Any, t: float) -> None:
        cm = int(msg.custom_mode)
        name = px4.mode_name((cm >> 16) & 0xFF, (cm >> 24) & 0xFF)
        if name is not None:
            self.vehicles[k].set_mode(name, t)

    def _on_timesync(self, k: int, link: Link, msg: Any, t: float) -> None:
        if msg.tc1 == 0:
            link.mav.send(link.mav.timesync_encode(int(t * 1e9), msg.ts1))

    # --------------------------------------------------------------------------------- offboard
    def _on_set_position_target_local_ned(self, k: int, link: Link, msg: Any, t: float) -> None:
        v = self.vehicles[k]
        m = msg.type_mask
        yaw_ned = v.sim.state.target[v.i, 6]
        fr = msg.coordinate_frame
        body = fr in (m2.MAV_FRAME_BODY_NED, m2.MAV_FRAME_BODY_OFFSET_NED, m2.MAV_FRAME_BODY_FRD)
        psi = math.pi / 2 - float(yaw_ned)  # NED heading of the vehicle target

        def rot(vec: np.ndarray) -> np.ndarray:  # body-yaw-aligned (forward, right, down) -> NED
            if not body:
                return vec
            c, s = math.cos(psi), math.sin(psi)
            return np.array([c * vec[0] - s * vec[1], s * vec[0] + c * vec[1], vec[2]])

        sp = Setpoint(t=t)
        if not m & 0b111:
            ned = rot(np.array([msg.x, msg.y, msg.z], dtype=float))
            if fr in (
                m2.MAV_FRAME_LOCAL_OFFSET_NED,
                m2.MAV_FRAME_BODY_OFFSET_NED,
                m2.MAV_FRAME_BODY_NED,
                m2.MAV_FRAME_BODY_FRD,
            ):
                sp.pos = v.pos + ned_to_enu(ned)
            else:
                sp.pos = v.origin + ned_to_enu(ned)
        if not m & 0b111000:
            sp.vel = ned_to_enu(rot(np.array([msg.vx, msg.vy, msg.vz], dtype=float)))
        if not m & 0b111000000:
            sp.acc = ned_to_enu(rot(np.array([msg.afx, msg.afy, msg.afz], dtype=float)))
        self._yaw(sp, m, msg.yaw, msg.yaw_rate)
        v.offboard(sp)

    def _on_set_position_target_global_int(self, k: int, link: Link, msg: Any, t: float) -> None:
        v = self.vehicles[k]
        m = msg.type_mask
        sp = Setpoint(t=t)
        if not m & 0b111:
            alt = (
                msg.alt
                if msg.coordinate_frame in (m2.MAV_FRAME_GLOBAL, m2.MAV_FRAME_GLOBAL_INT)
                else (self.frame.alt0 + v.home[2] + msg.alt)
            )
            sp.pos = self.frame.to_enu(msg.lat_int * 1e-7, msg.lon_int * 1e-7, alt)[0]
        if not m & 0b111000:
            sp.vel = ned_to_enu(np.array([msg.vx, msg.vy, msg.vz], dtype=float))
        if not m & 0b111000000:
            sp.acc = ned_to_enu(np.array([msg.afx, msg.afy, msg.afz], dtype=float))
        self._yaw(sp, m, msg.yaw, msg.yaw_rate)
        v.offboard(sp)

    @staticmethod
    def _yaw(sp: Setpoint, mask: int, yaw: float, yaw_rate: float) -> None:
        if not mask & 1024 and math.isfinite(yaw):
            sp.yaw = math.pi / 2 - yaw
        elif not mask & 2048 and math.isfinite(yaw_rate):
            sp.yaw_rate = -yaw_rate

    def _on_set_attitude_target(self, k: int, link: Link, msg: Any, t: float) -> None:
        v = self.vehicles[k]
        m = msg.type_mask
        if m & 128:  # attitude ignored: nothing skyemu can fly
            return
        q = np.array(msg.q, dtype=float)
        thrust = None if m & 64 else float(msg.thrust)
        sp = Setpoint(t=t, acc=v.attitude_acceleration(q, thrust))
        w, x, y, z = q
        sp.yaw = math.pi / 2 - math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        v.offboard(sp)

    # ------------------------------------------------------------------------------ parameters
    def _param_value(self, k: int, link: Link, idx: int) -> None:
        spec = px4.PARAMS[idx]
        val = self.vehicles[k].params[spec.name]
        link.mav.send(
            link.mav.param_value_encode(
                spec.name.encode(), px4.encode_param(val, spec.kind), spec.kind, len(px4.PARAMS), idx
            )
        )

    def _on_param_request_list(self, k: int, link: Link, msg: Any, t: float) -> None:
        for idx in range(len(px4.PARAMS)):
            self._param_value(k, link, idx)

    def _on_param_request_read(self, k: int, link: Link, msg: Any, t: float) -> None:
        pid = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode(errors="ignore")
        pid = pid.rstrip("\x00")
        idx = msg.param_index if msg.param_index >= 0 else px4.PARAM_INDEX.get(pid, -1)
        if 0 <= idx < len(px4.PARAMS):
            self._param_value(k, link, idx)

    def _on_param_set(self, k: int, link: Link, msg: Any, t: float) -> None:
        pid = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode(errors="ignore")
        pid = pid.rstrip("\x00")
        idx = px4.PARAM_INDEX.get(pid)
        if idx is None:
            return  # PX4 ignores unknown names (the client times out)
        spec = px4.PARAMS[idx]
        self.vehicles[k].set_param(pid, px4.decode_param(msg.param_value, spec.kind))
        self._param_value(k, link, idx)

    # -------------------------------------------------------------------------------- missions
    def _mission_items(self, k: int, mission_type: int) -> list[MissionItem]:
        return [m for m in self.vehicles[k].mission if m.mission_type == mission_type]

    def _on_mission_count(self, k: int, link: Link, msg: Any, t: float) -> None:
        mt = getattr(msg, "mission_type", 0)
        if msg.count == 0:
            self._replace_mission(k, mt, [])
            link.mav.send(
                link.mav.mission_ack_encode(
                    msg.get_srcSystem(), msg.get_srcComponent(), m2.MAV_MISSION_ACCEPTED, mt
                )
            )
            return
        up = _Upload(msg.count, mt, link, t)
        up.src = (msg.get_srcSystem(), msg.get_srcComponent())  # type: ignore[attr-defined]
        self.uploads[k] = up
        link.mav.send(link.mav.mission_request_int_encode(*up.src, 0, mt))  # type: ignore[attr-defined]

    def _on_mission_item_int(self, k: int, link: Link, msg: Any, t: float) -> None:
        self._item_in(k, link, msg, t, int(msg.x), int(msg.y))

    def _on_mission_item(self, k: int, link: Link, msg: Any, t: float) -> None:
        glob = msg.frame not in (m2.MAV_FRAME_LOCAL_NED, m2.MAV_FRAME_LOCAL_ENU, m2.MAV_FRAME_MISSION)
        x, y = (round(msg.x * 1e7), round(msg.y * 1e7)) if glob else (int(msg.x), int(msg.y))
        self._item_in(k, link, msg, t, x, y)

    def _item_in(self, k: int, link: Link, msg: Any, t: float, x: int, y: int) -> None:
        up = self.uploads.get(k)
        if up is None or msg.seq != len(up.items):
            return
        up.items.append(
            MissionItem(
                msg.seq,
                msg.frame,
                msg.command,
                msg.current,
                msg.autocontinue,
                (msg.param1, msg.param2, msg.param3, msg.param4),
                x,
                y,
                float(msg.z),
                getattr(msg, "mission_type", 0),
            )
        )
        up.t_req, up.tries = t, 0
        src = up.src  # type: ignore[attr-defined]
        if len(up.items) < up.count:
            link.mav.send(link.mav.mission_request_int_encode(*src, len(up.items), up.mission_type))
            return
        del self.uploads[k]
        self._replace_mission(k, up.mission_type, up.items)
        link.mav.send(link.mav.mission_ack_encode(*src, m2.MAV_MISSION_ACCEPTED, up.mission_type))

    def _check_uploads(self, t: float) -> None:
        for k, up in list(self.uploads.items()):
            if t - up.t_req > 0.5:
                up.tries += 1
                up.t_req = t
                src = up.src  # type: ignore[attr-defined]
                if up.tries > 10:
                    del self.uploads[k]
                    up.link.mav.send(
                        up.link.mav.mission_ack_encode(
                            *src, m2.MAV_MISSION_OPERATION_CANCELLED, up.mission_type
                        )
                    )
                else:
                    up.link.mav.send(
                        up.link.mav.mission_request_int_encode(*src, len(up.items), up.mission_type)
                    )

    def _replace_mission(self, k: int, mission_type: int, items: list[MissionItem]) -> None:
        v = self.vehicles[k]
        v.mission = [m for m in v.mission if m.mission_type != mission_type] + list(items)
        if mission_type == 0:
            v.mission_seq = 0
            v.mission_done = False
            if v.mode == "MISSION":
                v.set_mode("HOLD", self.sim.t, "mission replaced")
            v.emit("mavlink_mission", items=len(items))
            self._send_current(k)

    def _on_mission_request_list(self, k: int, link: Link, msg: Any, t: float) -> None:
        mt = getattr(msg, "mission_type", 0)
        n = len(self._mission_items(k, mt))
        link.mav.send(link.mav.mission_count_encode(msg.get_srcSystem(), msg.get_srcComponent(), n, mt))

    def _send_item(self, k: int, link: Link, msg: Any, as_int: bool) -> None:
        mt = getattr(msg, "mission_type", 0)
        items = self._mission_items(k, mt)
        if not 0 <= msg.seq < len(items):
            link.mav.send(
                link.mav.mission_ack_encode(
                    msg.get_srcSystem(), msg.get_srcComponent(), m2.MAV_MISSION_INVALID_SEQUENCE, mt
                )
            )
            return
        it = items[msg.seq]
        cur = int(msg.seq == self.vehicles[k].mission_seq) if mt == 0 else 0
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if as_int:
            link.mav.send(
                link.mav.mission_item_int_encode(
                    *src, it.seq, it.frame, it.command, cur, it.autocontinue, *it.params, it.x, it.y, it.z, mt
                )
            )
        else:
            glob = it.frame not in (m2.MAV_FRAME_LOCAL_NED, m2.MAV_FRAME_LOCAL_ENU, m2.MAV_FRAME_MISSION)
            x, y = (it.x * 1e-7, it.y * 1e-7) if glob else (float(it.x), float(it.y))
            link.mav.send(
                link.mav.mission_item_encode(
                    *src, it.seq, it.frame, it.command, cur, it.autocontinue, *it.params, x, y, it.z, mt
                )
            )

    def _on_mission_request_int(self, k: int, link: Link, msg: Any, t: float) -> None:
        self._send_item(k, link, msg, True)

    def _on_mission_request(self, k: int, link: Link, msg: Any, t: float) -> None:
        self._send_item(k, link, msg, False)

    def _on_mission_clear_all(self, k: int, link: Link, msg: Any, t: float) -> None:
        mt = getattr(msg, "mission_type", 0)
        if mt == m2.MAV_MISSION_TYPE_ALL:
            for typ in (0, 1, 2):
                self._replace_mission(k, typ, [])
        else:
            self._replace_mission(k, mt, [])
        link.mav.send(
            link.mav.mission_ack_encode(
                msg.get_srcSystem(), msg.get_srcComponent(), m2.MAV_MISSION_ACCEPTED, mt
            )
        )

    def _on_mission_set_current(self, k: int, link: Link, msg: Any, t: float) -> None:
        self._set_current(k, msg.seq)

    def _set_current(self, k: int, seq: int) -> bool:
        v = self.vehicles[k]
        if not 0 <= seq < len(self._mission_items(k, 0)):
            return False
        v.mission_seq = seq
        v.mission_done = False
        if v.mode == "MISSION":
            v.set_mode("MISSION", self.sim.t, "set current")
        self._send_current(k)
        return True

    def _send_current(self, k: int) -> None:
        for link in self.links[k]:
            self._send_stream(k, link, "MISSION_CURRENT", self.sim.t, None)

    def _broadcast(self, k: int, what: str, *args: Any) -> None:
        for link in self.links[k]:
            link.mav.send(getattr(link.mav, f"{what}_encode")(*args))

    # ---------------------------------------------------------------------------------- streaming
    def _snapshot(self) -> dict[str, Any]:
        """Batched values every stream needs (rows = vehicles in system-id order)."""
        st = self.sim.state
        idx = np.array([v.i for v in self.vehicles], dtype=np.int64)
        pos = st.pos_w[idx]
        vel = st.vel_w[idx]
        quat = st.quat_w[idx]
        lat, lon, alt = self.frame.to_geodetic(pos)
        home = np.array([v.home for v in self.vehicles]).reshape(-1, 3)
        origin = np.array([v.origin for v in self.vehicles]).reshape(-1, 3)
        w, x, y, z = quat.T
        # ENU/FLU -> NED/FRD attitude: q_ned = q_(ENU->NED) ⊗ q ⊗ q_(FLU->FRD)
        q_ned = _quat_enu_to_ned(quat)
        roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
        pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1, 1))
        yaw_enu = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        om = st.omega_b[idx]
        snap = {
            "lat": lat,
            "lon": lon,
            "alt": alt,
            "rel": pos[:, 2] - home[:, 2],
            "vel_ned": enu_to_ned(vel),
            "loc_ned": enu_to_ned(pos - origin),
            "roll": roll,
            "pitch": -pitch,
            "yaw": np.pi - np.mod(np.pi - (np.pi / 2 - yaw_enu), 2 * np.pi),
            "rates": np.stack([om[:, 0], -om[:, 1], -om[:, 2]], 1),
            "q_ned": q_ned,
            "home": home,
            "origin": origin,
            "soc": st.soc[idx],
            "volt": st.voltage_v[idx],
            "power": st.power_w[idx],
            "thrust": st.thrust[idx].sum(axis=1) / np.maximum(st.P[idx, MAX_THRUST], 1e-9),
        }
        return {k: v.tolist() for k, v in snap.items()}  # Python floats: cheaper to index per message

    def _stream(self, t: float) -> None:
        snap: dict[str, np.ndarray] | None = None
        gnss_new = np.zeros(len(self.vehicles), dtype=np.bool_)
        if self.nav is not None:
            gt = self.nav.gnss_time[[v.i for v in self.vehicles]]
            gnss_new = gt != self._gnss_t
            self._gnss_t = gt.copy()
        for k, links in enumerate(self.links):
            for link in links:
                due = link.due(t, bool(gnss_new[k]))
                if not due:
                    continue
                if snap is None:
                    snap = self._snapshot()
                for name in due:
                    self._send_stream(k, link, name, t, snap)

    def _send_stream(self, k: int, link: Link, name: str, t: float, s: dict[str, np.ndarray] | None) -> None:
        if s is None and name not in ("AUTOPILOT_VERSION", "MISSION_CURRENT"):
            s = self._snapshot()
        msg = self._build(k, link, name, t, s)
        if msg is None:
            return
        try:
            link.mav.send(msg)
        except struct.error as e:  # a field out of its wire range: report once per message, keep flying
            if name not in self._bad:
                self._bad.add(name)
                self.sim.emit("mavlink_error", message=name, error=str(e))
            return
        self.stats["tx"] += 1

    def _build(self, k: int, link: Link, name: str, t: float, s: dict[str, Any] | None) -> Any:
        v = self.vehicles[k]
        mav = link.mav
        ms = int(t * 1000)
        us = int(t * 1e6)
        if name == "HEARTBEAT":
            base = m2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | m2.MAV_MODE_FLAG_STABILIZE_ENABLED
            base |= m2.MAV_MODE_FLAG_GUIDED_ENABLED | (
                m2.MAV_MODE_FLAG_AUTO_ENABLED
                if v.mode in ("MISSION", "RTL", "LAND", "TAKEOFF", "HOLD")
                else 0
            )
            if v.armed:
                base |= m2.MAV_MODE_FLAG_SAFETY_ARMED
            state = m2.MAV_STATE_ACTIVE if v.armed else m2.MAV_STATE_STANDBY
            if v.dll_triggered or v.battery_action:
                state = m2.MAV_STATE_CRITICAL
            return mav.heartbeat_encode(
                m2.MAV_TYPE_QUADROTOR, m2.MAV_AUTOPILOT_PX4, base, px4.custom_mode(v.mode), state, 3
            )
        if name == "AUTOPILOT_VERSION":
            return mav.autopilot_version_encode(
                CAPABILITIES,
                (1 << 24) | (15 << 16) | (0 << 8) | 255,
                0,
                0,
                0,
                b"skyemu\0\0",
                b"\0" * 8,
                b"\0" * 8,
                0,
                0,
                1000 + v.sysid,
            )
        if name == "MISSION_CURRENT":
            items = self._mission_items(k, 0)
            n = len(items)
            state = (
                m2.MISSION_STATE_NO_MISSION
                if not n
                else m2.MISSION_STATE_COMPLETE
                if v.mission_done
                else m2.MISSION_STATE_ACTIVE
                if v.mode == "MISSION"
                else m2.MISSION_STATE_NOT_STARTED
            )
            return mav.mission_current_encode(
                min(v.mission_seq, max(n - 1, 0)), n, state, int(v.mode == "MISSION")
            )
        assert s is not None
        nav = self.nav
        i = v.i
        if name == "SYS_STATUS":
            soc = float(s["soc"][k])
            return mav.sys_status_encode(
                SENSORS,
                SENSORS,
                SENSORS if self._gnss_ok(i) else SENSORS & ~m2.MAV_SYS_STATUS_SENSOR_GPS,
                200,
                int(s["volt"][k] * 1000),
                int(self._current(s, k) * 100),
                round(soc * 100),
                0,
                0,
                0,
                0,
                0,
                0,
            )
        if name == "BATTERY_STATUS":
            volt = float(s["volt"][k])
            cells = [65535] * 10
            cells[0] = min(int(volt * 1000), 65534)
            used_j = float(self.sim.state.energy_used_j[i])
            return mav.battery_status_encode(
                0,
                m2.MAV_BATTERY_FUNCTION_ALL,
                m2.MAV_BATTERY_TYPE_LIPO,
                2500,
                cells,
                int(self._current(s, k) * 100),
                int(used_j / max(volt, 1e-3) / 3.6),
                int(used_j / 100),
                round(float(s["soc"][k]) * 100),
            )
        if name == "GPS_RAW_INT":
            if nav is None:
                return None
            vel = nav.gnss_vel_w[i]
            gs = math.hypot(vel[0], vel[1])
            cog = (math.degrees(math.atan2(vel[0], vel[1])) % 360) * 100
            h = nav.gnss_h[i]
            if nav.gnss_time[i] < 0:
                return None
            return mav.gps_raw_int_encode(
                int(nav.gnss_time[i] * 1e6),
                int(nav.gnss_fix[i]),
                int(nav.gnss_lat[i] * 1e7),
                int(nav.gnss_lon[i] * 1e7),
                int(nav.gnss_alt[i] * 1000),
                80,
                120,
                int(gs * 100),
                int(cog) if gs > 0.2 else 65535,
                int(nav.gnss_sats[i]),
                int(nav.gnss_alt[i] * 1000),
                int(h * 1000),
                int(nav.gnss_v[i] * 1000),
                int(nav.gnss_vel[i] * 1000),
                0,
                0,
            )
        if name == "GLOBAL_POSITION_INT":
            vn = s["vel_ned"][k]
            hdg = int((math.degrees(float(s["yaw"][k])) % 360) * 100)
            return mav.global_position_int_encode(
                ms,
                int(s["lat"][k] * 1e7),
                int(s["lon"][k] * 1e7),
                int(s["alt"][k] * 1000),
                int(s["rel"][k] * 1000),
                int(vn[0] * 100),
                int(vn[1] * 100),
                int(vn[2] * 100),
                hdg,
            )
        if name == "LOCAL_POSITION_NED":
            p, vn = s["loc_ned"][k], s["vel_ned"][k]
            return mav.local_position_ned_encode(ms, *map(float, p), *map(float, vn))
        if name == "ATTITUDE":
            r = s["rates"][k]
            return mav.attitude_encode(
                ms, float(s["roll"][k]), float(s["pitch"][k]), float(s["yaw"][k]), *map(float, r)
            )
        if name == "ATTITUDE_QUATERNION":
            r = s["rates"][k]
            return mav.attitude_quaternion_encode(ms, *map(float, s["q_ned"][k]), *map(float, r), [0.0] * 4)
        if name == "HIGHRES_IMU":
            if nav is None:
                return None
            a, g, mg = nav.accel_b[i], nav.gyro_b[i], nav.mag_b[i]
            return mav.highres_imu_encode(
                us,
                a[0],
                -a[1],
                -a[2],
                g[0],
                -g[1],
                -g[2],
                mg[0],
                -mg[1],
                -mg[2],
                nav.baro_pa[i] / 100.0,
                0.0,
                nav.baro_alt[i],
                nav.baro_temp_c[i],
                0x1FFF,
                0,
            )
        if name == "SCALED_PRESSURE":
            if nav is None:
                return None
            return mav.scaled_pressure_encode(
                ms, nav.baro_pa[i] / 100.0, 0.0, int(nav.baro_temp_c[i] * 100), 0
            )
        if name == "VFR_HUD":
            vn = s["vel_ned"][k]
            gs = math.hypot(vn[0], vn[1])
            hdg = int(math.degrees(float(s["yaw"][k])) % 360)
            return mav.vfr_hud_encode(
                gs, gs, hdg, int(min(max(s["thrust"][k], 0), 1) * 100), float(s["alt"][k]), float(-vn[2])
            )
        if name == "ALTITUDE":
            amsl = float(s["alt"][k])
            return mav.altitude_encode(
                us,
                amsl,
                amsl,
                float(-s["loc_ned"][k][2]),
                float(s["rel"][k]),
                float("nan"),
                float(self.sim.state.pos_w[i, 2] - 0.0),
            )
        if name == "EXTENDED_SYS_STATE":
            return mav.extended_sys_state_encode(m2.MAV_VTOL_STATE_UNDEFINED, v.landed_state)
        if name == "HOME_POSITION":
            la, lo, al = self.frame.to_geodetic(v.home)
            hl = enu_to_ned(v.home - v.origin)
            return mav.home_position_encode(
                int(la[0] * 1e7),
                int(lo[0] * 1e7),
                int(al[0] * 1000),
                *map(float, hl),
                [1.0, 0.0, 0.0, 0.0],
                0.0,
                0.0,
                0.0,
                us,
            )
        if name == "GPS_GLOBAL_ORIGIN":
            la, lo, al = self.frame.to_geodetic(v.origin)
            return mav.gps_global_origin_encode(int(la[0] * 1e7), int(lo[0] * 1e7), int(al[0] * 1000), us)
        if name == "SYSTEM_TIME":
            return mav.system_time_encode(int((self.unix0 + t) * 1e6), ms)
        if name == "TIMESYNC":
            return mav.timesync_encode(0, int(t * 1e9))
        return None

    def _gnss_ok(self, i: int) -> bool:
        return self.nav is None or bool(self.nav.gnss_fix[i] >= 3)

    @staticmethod
    def _current(s: dict[str, Any], k: int) -> float:
        return float(s["power"][k]) / max(float(s["volt"][k]), 1e-3)

    # --------------------------------------------------------------------------------- outputs
    def telemetry_columns(self) -> dict[str, np.ndarray]:
        """``mavlink_mode`` (PX4 custom mode; 0: no endpoint or not taken over) and ``mavlink_armed``."""
        n = self.sim.model.n
        mode = np.zeros(n, dtype=np.int64)
        armed = np.zeros(n, dtype=np.bool_)
        for v in self.vehicles:
            mode[v.i] = px4.custom_mode(v.mode) if v.controlled else 0
            armed[v.i] = v.armed
        return {"mavlink_mode": mode, "mavlink_armed": armed}

    def summary(self) -> dict[str, Any]:
        return {
            "vehicles": {
                self.sim.model.names[v.i]: {
                    "sysid": v.sysid,
                    "mode": v.mode,
                    "armed": v.armed,
                    "controlled": v.controlled,
                    "ports": ports,
                }
                for v, ports in zip(self.vehicles, self.ports, strict=True)
            },
            "messages_received": self.stats["rx"],
            "messages_sent": sum(ln.sent for ls in self.links for ln in ls),
            "commands": self.stats["commands"],
            "acks": {str(k): v for k, v in self.stats["acks"].items()},
        }

    def close(self) -> None:
        for links in self.links:
            for ln in links:
                ln.close()


def _port(base: int, k: int) -> int:
    return 0 if base == 0 else base + k


def _quat_enu_to_ned(q: np.ndarray) -> np.ndarray:
    """(D, 4) scalar-first body(FLU)→ENU quaternions → body(FRD)→NED quaternions."""
    a = np.array([0.0, math.sqrt(0.5), math.sqrt(0.5), 0.0])  # rotation ENU -> NED (x<->y, z flip)
    b = np.array([0.0, 1.0, 0.0, 0.0])  # FRD -> FLU (180° about x)
    return _qmul(_qmul(np.broadcast_to(a, q.shape), q), np.broadcast_to(b, q.shape))


def _qmul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = p.T
    w2, x2, y2, z2 = q.T
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=1,
    )
