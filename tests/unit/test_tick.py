"""The tick is one declared list: the stage list of every shipped scenario is pinned, and the order follows
:data:`skyemu.sim.tick.TICK`; filling and adding stages fail with clear messages."""

from __future__ import annotations

import pytest
from tests.conftest import SCENARIOS

import skyemu
from skyemu.sim import Simulation
from skyemu.sim.tick import TICK, slot

CORE = [
    "contacts",
    "behaviors",
    "arming",
    "ledger",
    "wind",
    "control",
    "rotors",
    "physics",
    "battery",
    "guard",
]
EXPECTED = {
    "first": [*CORE, "sensors", "pacing"],
    "second": [*CORE, "sensors", "pacing"],
    "listing2": [*CORE[:2], "logistics", *CORE[2:], "sensors", "missions_log", "pacing"],
    "third": [*CORE[:2], "logistics", *CORE[2:], "network", "missions_log", "pacing"],
    "city": [*CORE[:2], "logistics", *CORE[2:], "network", "missions_log", "pacing"],
    "mavlink": [*CORE, "navigation", "mavlink", "pacing"],
    "fourth": [
        "contacts", "behaviors", "logistics", "arming", "ledger", "wind", "control", "ground_control",
        "rotors", "ground_vehicles", "physics", "battery", "guard", "network", "missions_log", "pacing",
    ],
}  # fmt: skip


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_stage_list_of_each_shipped_scenario(name):
    scn = skyemu.load(SCENARIOS / f"{name}.json")
    with Simulation(scn, record=False, duration=0.1) as sim:
        assert sim.stage_names == EXPECTED[name]
        order = [s.name for s in TICK]
        assert [order.index(n) for n in sim.stage_names] == sorted(order.index(n) for n in sim.stage_names)
        for st in sim.stages:
            assert st.slot is slot(st.name)


def test_every_shipped_scenario_is_pinned():
    assert {p.stem for p in SCENARIOS.glob("*.json")} == set(EXPECTED)


def test_rates_come_from_the_declaration():
    scn = skyemu.load(SCENARIOS / "first.json")
    with Simulation(scn, record=True, duration=0.1, out_dir=None) as sim:
        every = {s.name: s.every for s in sim.stages}
        ph = scn.physics
        assert every["behaviors"] == round(1 / (ph.behaviorRate * ph.timestep))
        assert every["control"] == every["wind"] == round(1 / (ph.controlRate * ph.timestep))
        assert every["telemetry"] == round(1 / (ph.telemetryRate * ph.timestep))
        assert every["physics"] == every["rotors"] == 1
        assert sim.stage_names[0] == "telemetry"  # rows hold the state at t = k·dt


def test_fill_and_add_stage_errors_name_the_problem():
    scn = skyemu.load(SCENARIOS / "first.json")
    with Simulation(scn, record=False, duration=0.1) as sim:
        with pytest.raises(ValueError, match=r"no tick slot 'sensor'.*sensors"):
            sim.fill("sensor", lambda: None)
        with pytest.raises(ValueError, match="already filled"):
            sim.fill("physics", lambda: None)
        with pytest.raises(ValueError, match="do not pass rate_hz"):
            sim.fill("telemetry", lambda: None, rate_hz=5)
        with pytest.warns(DeprecationWarning), pytest.raises(ValueError, match=r"no stage 'batery'.*battery"):
            sim.add_stage("x", lambda: None, after="batery")
        ran = []
        with pytest.warns(DeprecationWarning):
            sim.add_stage("probe", lambda: ran.append(sim.t), after="physics")
        assert sim.stage_names[sim.stage_names.index("physics") + 1] == "probe"
        sim.step(3)
        assert ran == pytest.approx([sim.dt, 2 * sim.dt, 3 * sim.dt])  # after physics: sees t + dt


def test_architecture_doc_shows_the_declared_tick():
    from pathlib import Path

    from skyemu.sim.tick import table

    doc = (Path(__file__).resolve().parents[2] / "docs" / "architecture.md").read_text()
    assert table() in doc, "regenerate the tick table in docs/architecture.md from skyemu.sim.tick.table()"


def test_simulation_docstring_lists_the_slots_in_order():
    import skyemu.sim.simulation as m

    names = {s.name for s in TICK}
    listed = [ln.split()[0] for ln in (m.__doc__ or "").splitlines() if ln.strip() and ln.split()[0] in names]
    assert listed == [s.name for s in TICK]
