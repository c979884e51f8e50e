"""Runs with the simulated network: outputs, building shadowing in a run, same seed same log, modes."""

from __future__ import annotations

import pyarrow.parquet as pq
import pytest
from tests.conftest import make_scenario

from skyemu.net.simnet.extension import NetworkExtension
from skyemu.sim import Simulation
from skyemu.sim.errors import SetupError

HUB = {"name": "hub", "kind": "hub", "pos": [0, 0, 0]}


def scenario(buildings=(), duration=3.0, network=None, **top):
    world = {
        "size": [400, 400],
        "origin": [-200, -200],
        "pads": [HUB],
        "baseStations": [{"name": "bs1", "pos": [80, 0, 0], "mastHeight": 10}],
        "buildings": list(buildings),
    }
    return make_scenario(
        duration=duration, world=world, network=network if network is not None else {}, **top
    )


def test_run_writes_network_outputs(tmp_path):
    sim = Simulation(scenario(duration=3.0), out_dir=tmp_path / "r")
    summary = sim.run()
    assert sim.extension(NetworkExtension).connected.all()
    net = summary["network"]
    assert net["mode"] == "sim" and net["messages_sent"] >= 1 and net["pdr"] == 1.0
    assert net["coverage_radius_m"]["bs1"] > 100
    t = pq.read_table(tmp_path / "r" / "network.parquet").to_pydict()
    assert set(t["serving_bs"]) == {"bs1"} and len(t["t"]) == 61  # 20 Hz over 3 s, t = 0 included
    rows = (tmp_path / "r" / "rssi" / "DRO001A_rssi.csv").read_text().splitlines()
    assert rows[0] == "PlayerName,RSSI,t" and rows[1].startswith("DRO001A,-") and len(rows) == 5
    assert [float(r.split(",")[2]) for r in rows[1:]] == [0.0, 1.0, 2.0, 3.0]  # the time column
    tel = pq.read_table(tmp_path / "r" / "telemetry.parquet").to_pydict()
    assert "rssi_dbm" in tel and tel["serving_bs"][-1] == "bs1"  # the station's name, not its index
    assert net["messages_lost"] == 0  # nothing lost for want of association at t = 0: attached first
    assert any(e["event"] == "attach" for e in sim.events)
    assert (tmp_path / "r" / "network_links.csv").read_text().startswith("src,dst,sent")


def test_building_between_station_and_drone_lowers_rssi_by_walls():
    def rssi(buildings):
        sim = Simulation(scenario(buildings, duration=0.5), record=False)
        sim.run()
        return float(sim.extension(NetworkExtension).rssi_dbm[0])

    clear = rssi([])
    wall = rssi([{"center": [40, 0], "size": [10, 10, 30]}])  # 2 walls between hub and mast
    assert clear - wall == pytest.approx(2 * 10.0, abs=0.5)  # wallLoss 10 dB per wall, nlosExtraLoss 0
    extra = Simulation(
        scenario([{"center": [40, 0], "size": [10, 10, 30]}], duration=0.5,
                 network={"propagation": {"nlosExtraLoss": 6, "wallLoss": 4}}),
        record=False,
    )  # fmt: skip
    extra.run()
    assert clear - float(extra.extension(NetworkExtension).rssi_dbm[0]) == pytest.approx(6 + 2 * 4, abs=0.5)


def test_same_seed_identical_network_log(tmp_path):
    moves = {
        "ScriptedTarget": {"moves": [{"do": "takeoff", "height": 10}, {"do": "goto", "pos": [150, 0, 10]}]}
    }
    player = {"algorithmScripts": ["DronePIDControlled", "ScriptedTarget"], "behaviorParams": moves}
    net = {"radio": {"txPower": -5}, "baseStationRadio": {"txPower": -5}, "statusInterval": 0.2}
    logs = []
    for k in range(2):
        scn = scenario(duration=12.0, network=net, player=player)
        Simulation(scn, out_dir=tmp_path / f"r{k}").run()
        logs.append(
            (
                pq.read_table(tmp_path / f"r{k}" / "network.parquet").to_pydict(),
                pq.read_table(tmp_path / f"r{k}" / "network_messages.parquet").to_pydict(),
            )
        )
    assert _nan_free(logs[0]) == _nan_free(logs[1])
    msgs = logs[0][1]
    assert len(msgs["msg"]) >= 50 and "" in msgs["lost_reason"]


def _nan_free(x):
    if isinstance(x, dict):
        return {k: _nan_free(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_nan_free(v) for v in x]
    return None if isinstance(x, float) and x != x else x


def test_modes_off_option_and_emu(monkeypatch, tmp_path):
    assert Simulation(scenario(network={"mode": "off"}, duration=0.1), record=False).extensions == []
    sim = Simulation(make_scenario(duration=0.1), record=False, options={"network": "sim"})
    assert sim.extensions[0].name == "network" and sim.extension(NetworkExtension).station_names == []
    assert Simulation(scenario(duration=0.1), record=False, options={"network": "off"}).extensions == []
    # emulated mode needs root: a non-root user gets one clear error and no half-made run folder
    monkeypatch.setattr("os.geteuid", lambda: 1000)
    out = tmp_path / "run"
    with pytest.raises(SetupError, match="needs root"):
        Simulation(scenario(network={"mode": "emu"}, duration=0.1), out_dir=out)
    assert not out.exists()
