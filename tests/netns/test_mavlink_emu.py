"""MAVLink over the emulated radio (root): the drone's endpoint lives in its namespace on its wlan0 address,
a GCS in the base station's namespace flies it out of coverage, the data-link-loss failsafe brings it back,
and the medium's pcap holds the MAVLink frames."""

from __future__ import annotations

import math
import socket
import threading
import time

import numpy as np
import pytest
from tests.netns.conftest import needs_netns

pytest.importorskip("pymavlink")
from pymavlink.dialects.v20 import common as m2

pytestmark = [needs_netns, pytest.mark.netns, pytest.mark.slow]


def test_gcs_in_the_base_station_flies_a_drone_out_of_coverage_and_rtl_brings_it_back(tmp_path):
    import skyemu
    from skyemu.interop.extension import mavlink_of
    from skyemu.interop.geodetic import frame_of
    from skyemu.net.emu.nsexec import in_netns
    from skyemu.net.emu.pcap import read_pcap

    scn = skyemu.load("scenarios/mavlink.json")
    from skyemu.net.config import Network

    scn = scn.model_copy(
        update={"network": Network.model_validate({"mode": "emu", "emulation": {"pcap": True}})}
    )
    sim = skyemu.Simulation(scn, out_dir=tmp_path / "run", realtime=True, duration=400,
                            options={"network": "emu", "mavlink": {"drones": ["A"]}})  # fmt: skip
    stop = threading.Event()

    def loop() -> None:
        try:
            while not stop.is_set() and sim.t < 400:
                sim.step(25)
        finally:
            sim.close()

    from skyemu.net.simnet.extension import NetworkExtension

    network = sim.extension(NetworkExtension)
    assert network is not None and network.emu is not None and network.emu.fleet is not None
    emu = network.emu
    bs = emu.fleet.nodes[emu.n_vehicles + network.station_names.index("BaseStation")]

    def make(_ns: str) -> socket.socket:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("0.0.0.0", 14540))
        s.settimeout(0.05)
        return s

    sock = in_netns([bs.netns], make)[bs.netns]
    mav = m2.MAVLink(None, srcSystem=250, srcComponent=190)
    mav.robust_parsing = True
    remote: list = []
    th = threading.Thread(target=loop, daemon=True)
    th.start()
    v = mavlink_of(sim).vehicles[0]

    def pump(seconds: float, until=None):
        end = time.monotonic() + seconds
        next_hb = 0.0
        while time.monotonic() < end:
            now = time.monotonic()
            if remote and now >= next_hb:
                sock.sendto(mav.heartbeat_encode(6, 8, 0, 0, 0).pack(mav), remote[0])
                next_hb = now + 1.0
            try:
                data, addr = sock.recvfrom(65535)
                if not remote:
                    remote.append(addr)
                mav.parse_buffer(data)
            except TimeoutError:
                pass
            if until is not None and until():
                return True
        return False

    def command(cmd: int, *p: float) -> None:
        p = list(p) + [0.0] * (7 - len(p))
        sock.sendto(mav.command_long_encode(1, 1, cmd, 0, *p).pack(mav), remote[0])

    def param(name: str, value: float) -> None:
        sock.sendto(mav.param_set_encode(1, 1, name.encode(), value, 9).pack(mav), remote[0])

    try:
        assert pump(30, lambda: bool(remote)), "no MAVLink from the drone's namespace"
        assert remote[0][0] == emu.fleet.nodes[0].ip  # the endpoint is on the drone's wlan0 address
        for name, value in (("COM_DL_LOSS_T", 4), ("MPC_XY_CRUISE", 12.0), ("RTL_RETURN_ALT", 20.0)):
            param(name, value)
            pump(0.3)
        assert v.params["COM_DL_LOSS_T"] == 4.0 and v.params["MPC_XY_CRUISE"] == 12.0
        command(m2.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        pump(0.5)
        command(m2.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 488.0 + 20.0)
        assert pump(40, lambda: sim.state.pos_w[0, 2] > 19.0)
        far = sim.state.pos_w[0] + np.array([500.0, 0.0, 0.0])
        la, lo, al = frame_of(sim.scenario).to_geodetic(far)
        command(m2.MAV_CMD_DO_REPOSITION, -1, 0, 0, math.nan, la[0], lo[0], al[0])
        assert pump(90, lambda: v.mode == "RTL"), "the data-link-loss failsafe did not trigger"
        turned_at = float(sim.state.pos_w[0, 0] - sim.model.spawn_pos_w[0, 0])
        assert pump(150, lambda: not v.armed), "did not come back and land"
    finally:
        stop.set()
        th.join(60)
        sock.close()
    # out of the station's range when the link timed out (under load the 500 m goal may be reached first)
    assert 150.0 < turned_at < 505.0
    assert np.linalg.norm(sim.state.pos_w[0, 0:2] - sim.model.spawn_pos_w[0, 0:2]) < 1.0
    fs = [e for e in sim.events if e["event"] == "failsafe"]
    assert fs and fs[0]["cause"] == "datalink_lost" and fs[0]["action"] == "rtl"
    # the medium saw the MAVLink frames: UDP to/from port 14540 carrying MAVLink 2 (0xFD) frames
    from scapy.layers.dot11 import RadioTap
    from scapy.layers.inet import UDP

    _, frames = read_pcap(str(tmp_path / "run" / "medium.pcap"))
    codec = m2.MAVLink(None)
    codec.robust_parsing = True
    heartbeats = 0
    for _t, raw in frames:
        pkt = RadioTap(raw)
        if UDP in pkt and 14540 in (pkt[UDP].sport, pkt[UDP].dport):
            payload = bytes(pkt[UDP].payload)
            assert payload[:1] == b"\xfd"
            heartbeats += sum(m.get_type() == "HEARTBEAT" for m in codec.parse_buffer(payload) or [])
    assert heartbeats > 20
