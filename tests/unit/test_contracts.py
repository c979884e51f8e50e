"""Extensions meet by contract: the shipped extensions implement the viewer's protocols, the viewer's frame
shows what they provide (LiDAR hits, depth image, mission status, package), and no attribute is bolted onto
the simulation."""

from __future__ import annotations

import numpy as np
from tests.conftest import SCENARIOS

import skyemu
from skyemu.behaviors.logistics.extension import LogisticsExtension
from skyemu.ext.contracts import (
    CoverageProvider,
    DepthView,
    LidarView,
    MissionLinkProvider,
    MissionView,
    RadioView,
)
from skyemu.net.simnet.extension import NetworkExtension
from skyemu.sensors.extension import Sensors
from skyemu.sim import Simulation
from skyemu.viewer.frame import from_sim


def test_sensors_implement_lidar_and_depth_views_and_the_frame_shows_them():
    scn = skyemu.load(SCENARIOS / "first.json")
    with Simulation(scn, record=False, duration=5.0) as sim:
        ext = sim.extension(Sensors)
        assert isinstance(ext, LidarView) and isinstance(ext, DepthView)
        assert sim.extension(LidarView) is ext
        sim.step(round(1.0 / sim.dt))
        f = from_sim(sim, 0)
        assert f.lidar_w is not None and len(f.lidar_w) > 10  # the ground, at least
        np.testing.assert_allclose(f.lidar_w, ext.lidar_points_w(0), atol=1e-5)
        assert f.depth is None  # no photo yet
        photo = ext.capture(0)
        f = from_sim(sim, 0)
        assert f.depth is not None and f.depth.shape == photo.shape and (f.depth > 0).any()


def test_network_and_logistics_implement_their_contracts_and_the_frame_shows_mission_and_package():
    scn = skyemu.load(SCENARIOS / "third.json")
    with Simulation(scn, record=False, duration=300.0) as sim:
        net = sim.extension(NetworkExtension)
        lg = sim.extension(LogisticsExtension)
        for contract in (RadioView, MissionLinkProvider, CoverageProvider):
            assert sim.extension(contract) is net
        assert sim.extension(MissionView) is lg and lg.link is net.mission_link()
        for name in ("network", "mission_link", "logistics"):
            assert name not in vars(sim)
        seen_status, seen_package = set(), set()
        for _ in range(2900):  # up to 290 s
            sim.step(round(0.1 / sim.dt))
            f = from_sim(sim, 0)
            seen_status |= {s for s in f.status if s}
            seen_package |= {p for p in f.package if p}
            if seen_package and "InProgress" in seen_status:
                break
        assert "InProgress" in seen_status, seen_status
        assert seen_package and all("package" in p.lower() or "(" in p for p in seen_package), seen_package
        assert np.isfinite(f.rssi_dbm[: sim.model.n]).all()  # the radio view reaches the frame
