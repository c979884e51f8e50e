"""MAVLink protocol behaviour with a pymavlink client in the loop: the test steps the simulation itself
(no real-time pacing) and reads the vehicle's datagrams between steps, so outcomes are deterministic."""

from __future__ import annotations

import math
import socket

import numpy as np
import pytest

pytest.importorskip("pymavlink")
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as m2

import skyemu
from skyemu.interop.extension import mavlink_of
from skyemu.interop.geodetic import frame_of
from skyemu.sim.errors import SetupError

from .test_mavlink_clients import free_ports


class Client:
    """A pymavlink GCS on the API port of vehicle ``k``, stepping ``sim`` while it waits."""

    def __init__(self, sim: skyemu.Simulation, port: int) -> None:
        self.sim = sim
        self.m = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=250, source_component=190
        )
        self.heartbeats = True
        self.seen: list = []
        msg = self.wait("HEARTBEAT", 5.0)
        assert msg is not None
        self.sysid = msg.get_srcSystem()

    def pump(self, seconds: float, stop=None) -> None:
        """Advance ``seconds`` of simulated time, sending a GCS heartbeat every simulated second."""
        end = self.sim.t + seconds
        next_hb = self.sim.t
        while self.sim.t < end - 1e-9:
            if self.heartbeats and self.sim.t >= next_hb:
                self.m.mav.heartbeat_send(m2.MAV_TYPE_GCS, m2.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                next_hb += 1.0
            self.sim.step(5)
            while (msg := self.m.recv_msg()) is not None:
                self.seen.append(msg)
            if stop is not None and stop():
                return

    def wait(self, typ: str, seconds: float, cond=None):
        """Step until a message of ``typ`` (matching ``cond``) arrives; None after ``seconds``."""
        start = len(self.seen)
        hit = []

        def found() -> bool:
            for msg in self.seen[start:]:
                if msg.get_type() == typ and (cond is None or cond(msg)):
                    hit.append(msg)
                    return True
            return False

        self.pump(seconds, found)
        return hit[0] if hit else None

    def command(self, cmd: int, *params: float, seconds: float = 2.0) -> int:
        p = list(params) + [0.0] * (7 - len(params))
        self.m.mav.command_long_send(self.sysid, 1, cmd, 0, *p)
        ack = self.wait("COMMAND_ACK", seconds, lambda a: a.command == cmd)
        assert ack is not None, cmd
        return ack.result

    def mode(self, main: int, sub: int = 0) -> int:
        return self.command(m2.MAV_CMD_DO_SET_MODE, 1, main, sub)

    def set_param(self, name: str, value: float) -> None:
        self.m.mav.param_set_send(self.sysid, 1, name.encode(), value, m2.MAV_PARAM_TYPE_REAL32)
        assert self.wait("PARAM_VALUE", 2.0, lambda p: p.param_id == name) is not None


@pytest.fixture
def run(tmp_path):
    made = []

    def make(network: str | None = None, **mav):
        scn = skyemu.load("scenarios/mavlink.json")
        ports = free_ports(4)
        cfg = {"basePort": ports[0], "gcsPort": ports[3], "localPort": 0, "gcsLocalPort": 0, **mav}
        opts = {"mavlink": cfg}
        if network:
            opts["network"] = network
        sim = skyemu.Simulation(scn, out_dir=tmp_path / f"run{len(made)}", options=opts, duration=900)
        made.append(sim)
        return sim, ports

    yield make
    for sim in made:
        sim.close()


def test_heartbeat_identity_and_streams(run):
    sim, ports = run()
    c = Client(sim, ports[2])
    hb = c.wait("HEARTBEAT", 2.0)
    assert c.sysid == 3 and hb.autopilot == m2.MAV_AUTOPILOT_PX4 and hb.type == m2.MAV_TYPE_QUADROTOR
    assert (hb.custom_mode >> 16) & 0xFF == 4 and (hb.custom_mode >> 24) == 3  # AUTO.LOITER
    n0 = len(c.seen)
    c.pump(2.0)
    counts: dict[str, int] = {}
    for msg in c.seen[n0:]:
        counts[msg.get_type()] = counts.get(msg.get_type(), 0) + 1
    # PX4 onboard-link rates over 2 s (the stage runs at 50 Hz, so 100 Hz ATTITUDE is capped at 50 Hz)
    assert counts["HEARTBEAT"] == pytest.approx(2, abs=1)
    assert counts["GLOBAL_POSITION_INT"] == pytest.approx(100, abs=3)
    assert counts["ATTITUDE"] == pytest.approx(100, abs=3)
    assert counts["LOCAL_POSITION_NED"] == pytest.approx(60, abs=3)
    assert counts["HIGHRES_IMU"] == pytest.approx(100, abs=3)
    assert counts["GPS_RAW_INT"] == pytest.approx(10, abs=2)  # every GNSS solution (5 Hz)
    assert counts["SYS_STATUS"] == pytest.approx(10, abs=2)
    for typ in (
        "SYSTEM_TIME",
        "EXTENDED_SYS_STATE",
        "VFR_HUD",
        "ALTITUDE",
        "ATTITUDE_QUATERNION",
        "TIMESYNC",
    ):
        assert counts.get(typ, 0) > 0, typ
    assert "SCALED_PRESSURE" not in counts  # off by default, as PX4
    # SET_MESSAGE_INTERVAL: SCALED_PRESSURE at 20 Hz, GLOBAL_POSITION_INT off
    assert c.command(m2.MAV_CMD_SET_MESSAGE_INTERVAL, 29, 50_000) == 0
    assert c.command(m2.MAV_CMD_SET_MESSAGE_INTERVAL, 33, -1) == 0
    n0 = len(c.seen)
    c.pump(2.0)
    types = [msg.get_type() for msg in c.seen[n0:]]
    assert types.count("SCALED_PRESSURE") == pytest.approx(40, abs=3)
    assert types.count("GLOBAL_POSITION_INT") == 0
    sp = next(msg for msg in c.seen[n0:] if msg.get_type() == "SCALED_PRESSURE")
    assert sp.press_abs == pytest.approx(955.9, abs=0.5)  # ISA at 488 m MSL
    # REQUEST_MESSAGE: HOME_POSITION once, where the pad is
    assert c.command(m2.MAV_CMD_REQUEST_MESSAGE, 242) == 0
    home = c.wait("HOME_POSITION", 1.0)
    la, lo, _ = frame_of(sim.scenario).to_geodetic(sim.model.spawn_pos_w[2])
    assert home.latitude == pytest.approx(la[0] * 1e7, abs=2) and home.longitude == pytest.approx(
        lo[0] * 1e7, abs=2
    )
    # TIMESYNC answers with the simulation clock; unknown commands are UNSUPPORTED
    c.m.mav.timesync_send(0, 12345)
    ts = c.wait("TIMESYNC", 1.0, lambda m: m.ts1 == 12345)
    assert abs(ts.tc1 * 1e-9 - sim.t) < 0.1
    assert c.command(31000) == m2.MAV_RESULT_UNSUPPORTED
    # SYSTEM_TIME: boot time = simulated time, unix time = run start + simulated time
    st = c.wait("SYSTEM_TIME", 1.5)
    srv = mavlink_of(sim)
    assert st.time_unix_usec * 1e-6 - srv.unix0 == pytest.approx(st.time_boot_ms * 1e-3, abs=1e-3)


def test_mission_protocol_upload_download_clear_and_flight(run):
    sim, ports = run()
    c = Client(sim, ports[0])
    v = mavlink_of(sim).vehicles[0]
    f = frame_of(sim.scenario)
    h = sim.model.spawn_pos_w[0]
    pts = [h + np.array([0.0, 0.0, 8.0]), h + np.array([15.0, 0.0, 8.0]), h + np.array([15.0, 10.0, 8.0])]
    lat, lon, _ = f.to_geodetic(np.array(pts))
    rel = m2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    items = [
        (m2.MAV_CMD_NAV_TAKEOFF, rel, (0, 0, 0, math.nan), int(lat[0] * 1e7), int(lon[0] * 1e7), 8.0),
        (m2.MAV_CMD_DO_CHANGE_SPEED, m2.MAV_FRAME_MISSION, (1, 3.0, -1, 0), 0, 0, 0.0),
        (m2.MAV_CMD_NAV_WAYPOINT, rel, (0, 0.5, 0, math.nan), int(lat[1] * 1e7), int(lon[1] * 1e7), 8.0),
        (m2.MAV_CMD_NAV_LOITER_TIME, rel, (3.0, 0, 0, math.nan), int(lat[2] * 1e7), int(lon[2] * 1e7), 8.0),
        (m2.MAV_CMD_NAV_LAND, rel, (0, 0, 0, math.nan), int(lat[2] * 1e7), int(lon[2] * 1e7), 0.0),
    ]
    c.m.mav.mission_count_send(c.sysid, 1, len(items), 0)
    for _ in items:
        req = c.wait("MISSION_REQUEST_INT", 2.0)
        cmd, frame, p, x, y, z = items[req.seq]
        c.m.mav.mission_item_int_send(c.sysid, 1, req.seq, frame, cmd, 0, 1, *p, x, y, z, 0)
    assert c.wait("MISSION_ACK", 2.0).type == m2.MAV_MISSION_ACCEPTED
    # download it back, item by item
    c.m.mav.mission_request_list_send(c.sysid, 1, 0)
    assert c.wait("MISSION_COUNT", 2.0).count == len(items)
    for seq in range(len(items)):
        c.m.mav.mission_request_int_send(c.sysid, 1, seq, 0)
        it = c.wait("MISSION_ITEM_INT", 2.0, lambda m, s=seq: m.seq == s)
        assert (it.command, it.x, it.y) == (items[seq][0], items[seq][3], items[seq][4])
    # set current, then back to 0; fly it
    c.m.mav.mission_set_current_send(c.sysid, 1, 2)
    assert c.wait("MISSION_CURRENT", 1.0, lambda m: m.seq == 2) is not None
    assert c.command(m2.MAV_CMD_DO_SET_MISSION_CURRENT, 0) == 0
    assert c.command(m2.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0
    assert c.mode(4, 4) == 0  # AUTO.MISSION
    speeds = []
    n0 = len(c.seen)

    def done() -> bool:
        speeds.append(float(np.hypot(*sim.state.vel_w[0, 0:2])))
        return not v.armed and sim.t > 5

    c.pump(120.0, done)
    reached = {msg.seq for msg in c.seen[n0:] if msg.get_type() == "MISSION_ITEM_REACHED"}
    assert reached >= {0, 2, 3, 4}
    assert max(speeds) == pytest.approx(3.0, abs=0.35)  # DO_CHANGE_SPEED item
    end = sim.state.pos_w[0]
    assert np.linalg.norm(end[0:2] - pts[2][0:2]) < 0.5 and end[2] < h[2] + 0.3  # landed at the land item
    # clear
    c.m.mav.mission_clear_all_send(c.sysid, 1, 0)
    assert c.wait("MISSION_ACK", 1.0).type == 0
    assert c.mode(4, 4) == m2.MAV_RESULT_DENIED  # no mission any more


def test_offboard_needs_setpoints_and_falls_back_to_hold(run):
    sim, ports = run()
    c = Client(sim, ports[0])
    assert c.mode(6) == m2.MAV_RESULT_DENIED  # no set-point yet (PX4 refuses)
    assert c.command(m2.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0
    mask = 0b0000_1111_1111_1000  # position only
    pos_ned = (3.0, 4.0, -6.0)  # 3 m north, 4 m east, 6 m up of the local origin
    for _ in range(5):
        c.m.mav.set_position_target_local_ned_send(0, c.sysid, 1, 1, mask, *pos_ned, 0, 0, 0, 0, 0, 0, 0, 0)
        c.pump(0.1)
    assert c.mode(6) == 0
    for _ in range(80):
        c.m.mav.set_position_target_local_ned_send(0, c.sysid, 1, 1, mask, *pos_ned, 0, 0, 0, 0, 0, 0, 0, 0)
        c.pump(0.1)
    o = sim.model.spawn_pos_w[0]
    assert np.linalg.norm(sim.state.pos_w[0] - (o + np.array([4.0, 3.0, 6.0]))) < 0.3
    v = mavlink_of(sim).vehicles[0]
    c.pump(2.0)  # set-points stop: PX4 falls back to hold after COM_OF_LOSS_T
    assert v.mode == "HOLD"
    assert any(e["event"] == "failsafe" and e["cause"] == "offboard_lost" for e in sim.events)
    local = c.wait("LOCAL_POSITION_NED", 1.0)
    assert (local.x, local.y, local.z) == pytest.approx((3.0, 4.0, -6.0), abs=0.3)


def test_datalink_loss_and_low_battery_failsafes(run):
    sim, ports = run()
    c = Client(sim, ports[0])
    v = mavlink_of(sim).vehicles[0]
    c.set_param("COM_DL_LOSS_T", 3)
    c.set_param("RTL_RETURN_ALT", 12.0)
    assert v.params["COM_DL_LOSS_T"] == 3.0  # sent as a float (C cast), understood as the integer
    assert c.command(m2.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0
    assert c.command(m2.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 488.0 + 10.0) == 0
    c.pump(10.0)
    goal = sim.state.pos_w[0] + np.array([30.0, 0.0, 0.0])
    la, lo, al = frame_of(sim.scenario).to_geodetic(goal)
    assert c.command(m2.MAV_CMD_DO_REPOSITION, -1, 0, 0, math.nan, la[0], lo[0], al[0]) == 0
    c.pump(12.0)
    assert np.linalg.norm(sim.state.pos_w[0] - goal) < 1.0 and v.mode == "HOLD"
    c.heartbeats = False  # the GCS goes silent (its last heartbeat is at most 1 s old)
    c.pump(1.9)
    assert v.mode == "HOLD"
    c.pump(1.2)
    assert v.mode == "RTL"
    c.pump(60.0, lambda: not v.armed)
    home = sim.model.spawn_pos_w[0]
    assert np.linalg.norm(sim.state.pos_w[0, 0:2] - home[0:2]) < 0.5 and not v.armed
    fs = [e for e in sim.events if e["event"] == "failsafe"]
    assert fs and fs[0]["cause"] == "datalink_lost" and fs[0]["action"] == "rtl"
    # low battery: RTL; critical: land
    c.heartbeats = True
    c.pump(1.0)
    assert c.command(m2.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0
    assert c.command(m2.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 488.0 + 8.0) == 0
    c.pump(8.0)
    st = sim.state
    drain = lambda soc: st.energy_used_j.__setitem__(0, (st.B[0, 1] - soc) * st.B[0, 0])  # noqa: E731
    drain(0.14)  # the battery model gives state of charge = start - energy used / capacity
    c.pump(0.5)
    assert v.mode == "RTL"
    drain(0.06)
    c.pump(0.5)
    assert v.mode == "LAND"
    causes = [e["cause"] for e in sim.events if e["event"] == "failsafe"]
    assert causes[-2:] == ["battery_low", "battery_critical"]


def test_over_the_simulated_radio_out_of_coverage_triggers_rtl(run):
    """--network sim: MAVLink crosses the simulated channel; flying out of the base station's range loses
    the link, the data-link-loss failsafe brings the drone back, and the network log shows the datagrams."""
    sim, ports = run(network="sim")
    c = Client(sim, ports[0])
    v = mavlink_of(sim).vehicles[0]
    c.set_param("COM_DL_LOSS_T", 4)
    c.set_param("MPC_XY_CRUISE", 12.0)
    c.set_param("RTL_RETURN_ALT", 20.0)
    assert c.command(m2.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0
    assert c.command(m2.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 488.0 + 20.0) == 0
    c.pump(15.0)
    far = sim.state.pos_w[0] + np.array([500.0, 0.0, 0.0])  # the station covers about 310 m
    la, lo, al = frame_of(sim.scenario).to_geodetic(far)
    assert c.command(m2.MAV_CMD_DO_REPOSITION, -1, 0, 0, math.nan, la[0], lo[0], al[0], seconds=3.0) == 0
    c.pump(90.0, lambda: v.mode == "RTL")
    assert v.mode == "RTL"
    x_turn = float(sim.state.pos_w[0, 0])
    # the failsafe fires COM_DL_LOSS_T after the last datagram that got through, out of coverage and short
    # of the 500 m goal
    assert 4.0 <= sim.t - v.last_rx_t <= 4.0 + 0.2
    assert 250.0 < x_turn - sim.model.spawn_pos_w[0, 0] < 480.0
    c.pump(120.0, lambda: not v.armed)
    assert not v.armed and np.linalg.norm(sim.state.pos_w[0, 0:2] - sim.model.spawn_pos_w[0, 0:2]) < 0.5
    from skyemu.net.simnet.extension import NetworkExtension

    network = sim.extension(NetworkExtension)
    assert network is not None
    net = network.net.stats()
    log = network.net.message_log()
    mav = [k for k, p in enumerate(log["port"]) if p == 14540]
    lost = [k for k in mav if log["lost_reason"][k]]
    delays = [log["recv_t"][k] - log["sent_t"][k] for k in mav if not log["lost_reason"][k]]
    assert len(mav) > 1000 and len(lost) > 50 and min(delays) > 0
    assert net is not None
    # lost MAVLink datagrams stay in the message log: not one event each (~100/s per vehicle otherwise)
    events = [e for e in sim.events if e["event"] == "message_lost"]
    assert not [e for e in events if e.get("port") in (14540, 14550)]


def test_bad_mavlink_settings_fail_clearly(run):
    with pytest.raises(SetupError, match="no drone or group"):
        run(drones=["Z"])
    with pytest.raises(SetupError, match="needs the simulated network"):
        run(transport="sim")


def _cli_scenario(tmp_path, **mav) -> str:
    import json
    from pathlib import Path

    d = json.loads(Path("scenarios/mavlink.json").read_text())
    ports = free_ports(4)
    d["mavlink"] = {"basePort": ports[0], "gcsPort": ports[3], "localPort": 0, "gcsLocalPort": 0, **mav}
    path = tmp_path / "mav.json"
    path.write_text(json.dumps(d))
    return str(path)


def test_cli_mavlink_runs_in_real_time_and_reports(tmp_path):
    import json
    import subprocess
    import sys

    out = tmp_path / "out"
    cmd = [
        sys.executable,
        "-m",
        "skyemu",
        "run",
        _cli_scenario(tmp_path),
        "--mavlink",
        "--speed",
        "4",
        "--duration",
        "2",
        "--out",
        str(out),
        "-q",
        "--no-plots",
    ]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["mavlink"]["messages_sent"] > 1000 and len(summary["mavlink"]["vehicles"]) == 3
    assert summary["realtime"]["ticks"] >= 90  # --mavlink implied --realtime: 2 s paced at 50 Hz
    assert (out / "imu.parquet").is_file() and (out / "gnss.parquet").is_file()


def test_cli_port_in_use_is_one_clear_error(tmp_path):
    import subprocess
    import sys

    blocker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    blocker.bind(("127.0.0.1", 0))
    busy = blocker.getsockname()[1]
    try:
        out = tmp_path / "out"
        cmd = [
            sys.executable,
            "-m",
            "skyemu",
            "run",
            _cli_scenario(tmp_path, localPort=busy),
            "--mavlink",
            "--duration",
            "1",
            "--out",
            str(out),
            "-q",
            "--no-plots",
        ]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    finally:
        blocker.close()
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "mavlink: cannot open the endpoints" in r.stderr and "localPort" in r.stderr
    assert not out.exists()
