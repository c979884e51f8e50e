"""The fused tick (:mod:`skyemu.sim.fused`) gives exactly the state of the unfused one, stage by stage, for
the shipped scenarios, with turbulence, with a replaced ``control`` slot, across ``step(n)`` chunk
boundaries, and with the per-drone kernels on one or all cores."""

from __future__ import annotations

import numba
import numpy as np
import pytest
from tests.conftest import SCENARIOS, make_scenario

import skyemu
from skyemu.scenario import from_dict
from skyemu.sim import Simulation, fused


def _state(sim: Simulation) -> list[np.ndarray]:
    st = sim.state
    return [
        st.data.qpos.copy(),
        st.data.qvel.copy(),
        st.soc.copy(),
        st.energy_used_j.copy(),
        st.thrust.copy(),
        st.omega_rotor.copy(),
        st.vel_int.copy(),
        st.armed.copy(),
        st.target.copy(),
        sim.ledger.distance_m.copy(),
        sim.ledger.max_speed.copy(),
        np.array([sim.t, sim.k]),
    ]


def _run(scn, steps: list[int], fuse: bool, setup=None) -> tuple[list[np.ndarray], list[str]]:
    sim = Simulation(scn, record=False)
    sim.fuse = fuse
    if setup is not None:
        setup(sim)
    for n in steps:
        sim.step(n)
    out = _state(sim), [e["event"] for e in sim.events]
    sim.close()
    return out


def _assert_same(a, b) -> None:
    for x, y in zip(a[0], b[0], strict=True):
        np.testing.assert_array_equal(x, y)
    assert a[1] == b[1]


@pytest.mark.parametrize("name", ["first", "fourth"])
def test_shipped_scenarios_fused_equal_unfused(name):
    scn = skyemu.load(SCENARIOS / f"{name}.json")
    steps = [1, 7, 250, 3, 139]  # chunks cut at odd places
    _assert_same(_run(scn, steps, True), _run(scn, steps, False))


def test_turbulence_and_takeoff_fused_equal_unfused():
    scn = make_scenario(
        player={"algorithmScripts": ["DronePIDControlled", "CircleTarget"]},
        physics={"wind": {"velocity": [2, 1, 0], "turbulence": {"intensity": 1.0, "timeScale": 2.0}}},
    )
    _assert_same(_run(scn, [500, 1, 1, 98], True), _run(scn, [500, 1, 1, 98], False))


def test_replaced_control_slot_splits_the_block():
    scn = make_scenario(player={"algorithmScripts": ["DronePIDControlled", "CircleTarget"]})

    def setup(sim: Simulation) -> None:
        core = sim._stage_control
        calls = []

        def mine() -> None:
            calls.append(sim.k)
            core()

        sim.fill("control", mine, replace=True)
        sim.calls = calls  # type: ignore[attr-defined]

    a = _run(scn, [300], True, setup)
    _assert_same(a, _run(scn, [300], False, setup))
    sim = Simulation(scn, record=False)
    setup(sim)
    sim.step(10)
    assert sim.calls == list(range(0, 10, sim.control_every))  # type: ignore[attr-defined]
    blocks = [it for it in sim._plan_items if isinstance(it, fused.Block)]
    assert [b.names for b in blocks] == [["arming", "ledger"], ["rotors", "physics", "battery", "guard"]]
    assert sim.stage_names == [s.name for s in sim.stages]  # the tick's stage list is unchanged
    sim.close()


def _grid(n: int) -> dict:
    side = int(np.ceil(np.sqrt(n)))
    pads = [
        {"name": f"p{k}", "kind": "hub", "pos": [6.0 * (k % side), 6.0 * (k // side), 0]} for k in range(n)
    ]
    return {
        "name": "grid",
        "duration": 60,
        "players": [
            {
                "prefabName": "prefabDrone1CameraLidar",
                "group": "A",
                "algorithmScripts": ["DronePIDControlled", "CircleTarget"],
                "behaviorParams": {"CircleTarget": {"radius": 5, "speed": 3, "altitude": 5}},
            }
        ],
        "world": {"size": [400, 400], "origin": [-10, -10], "pads": pads},
        "spawn": [{"group": "A", "pads": [p["name"] for p in pads]}],
    }


def test_parallel_kernels_are_deterministic(monkeypatch):
    """From PARALLEL_MIN drones the per-drone kernels run on all cores: same state with 1 or 2 threads,
    and the same as the unfused, serial tick (the threshold lowered to 256 drones to keep the test small)."""
    monkeypatch.setattr(fused, "PARALLEL_MIN", 256)
    scn, _ = from_dict(_grid(fused.PARALLEL_MIN))
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = _run(scn, [200], True)
        numba.set_num_threads(threads)  # all cores unless NUMBA_NUM_THREADS says otherwise
        many = _run(scn, [200], True)
    finally:
        numba.set_num_threads(threads)
    serial = _run(scn, [200], False)
    _assert_same(one, many)
    _assert_same(one, serial)
    assert np.abs(one[0][1]).max() > 0.1  # the drones fly
