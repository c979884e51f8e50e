"""The emulated mode's root-free parts: preflight refuses cleanly without root, and the scenario rules of
``network`` / ``network.emulation`` (one rule book, :mod:`skyemu.scenario.checks`)."""

from __future__ import annotations

import os

import pytest
from tests.conftest import make_scenario

from skyemu.scenario.checks import check
from skyemu.scenario.errors import ScenarioError
from skyemu.sim import Simulation
from skyemu.sim.errors import SetupError


def scenario(network=None, **top):
    world = {
        "size": [400, 400],
        "origin": [-200, -200],
        "pads": [{"name": "p0", "kind": "hub", "pos": [0, 0, 0]}],
        "baseStations": [{"name": "bs1", "pos": [10.0, 0.0, 0.0], "mastHeight": 2.0}],
    }
    spawn = [{"group": "A", "pads": ["p0"]}]
    return make_scenario(duration=5.0, world=world, spawn=spawn, network=network or {}, **top)


def test_not_root_is_a_setup_error_and_creates_nothing(tmp_path, monkeypatch):
    from skyemu.net.emu import backend as be

    monkeypatch.setattr(be.os, "geteuid", lambda: 1000)
    sim = Simulation(scenario(), out_dir=tmp_path / "r", options={"network": "off"})
    before = sorted(os.listdir("/run/netns")) if os.path.isdir("/run/netns") else []
    with pytest.raises(SetupError, match=r"needs root on Linux.*--network sim"):
        be.EmuBackend(sim)
    after = sorted(os.listdir("/run/netns")) if os.path.isdir("/run/netns") else []
    assert after == before and not (tmp_path / "r" / "manifest.json").exists()
    sim.close()


def _problems(network):
    with pytest.raises(ScenarioError) as e:
        scenario(network=network)
    return {p.path: p.message for p in e.value.problems}


def test_network_and_emulation_rules_name_the_key():
    net = {
        "groups": {"Z": {}},
        "centre": "bsX",
        "emulation": {"apps": [{"node": "nobody", "cmd": ["true"]}], "groups": {"Q": {"cpu": 0.5}}},
    }
    got = _problems(net)
    assert set(got) == {"network.groups.Z", "network.centre", "network.emulation.apps[0].node",
                        "network.emulation.groups.Q"}  # fmt: skip
    assert "nodes: DRO001A, bs1" in got["network.emulation.apps[0].node"]
    got = _problems({"emulation": {"subnet": "10.0.0.0/31"}})
    assert "/30 or shorter" in got["network.emulation"]
    _, warnings = check(scenario(network={"emulation": {"pcap": True}}))
    assert [w.path for w in warnings] == ["network.emulation"]  # only used in emulated mode
