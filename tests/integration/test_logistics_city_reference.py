"""A small city logistics run (20 delivery drones of ``scenarios/city.json`` on a 7 × 7-block corner of its
city, network off) gives the mission timeline, events and final positions recorded from the code before the
logistics tick was made cheap (``logistics_city_reference.json``, written by running this file with
``--write``).

The mission drones tick only when they have something to do and step a float-only target mover; this pins
that nothing observable changed: which drone flies which mission, when it is assigned, delivered and done,
every logistics event, and where each drone ends up.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from skyemu.sim import Simulation

ROOT = Path(__file__).resolve().parents[2]
REFERENCE = Path(__file__).with_name("logistics_city_reference.json")
SECONDS = 300.0
N_DRONES = 20


def mini_city() -> dict[str, Any]:
    """``scenarios/city.json`` cut down: 7 × 7 blocks, the first ``N_DRONES`` hubs, the pads inside."""
    d = json.loads((ROOT / "scenarios" / "city.json").read_text())
    d["world"]["city"].update(blocksX=7, blocksY=7)
    d["world"]["size"] = [900.0, 900.0]
    pads = d["world"]["pads"]
    hubs = [p for p in pads if p["kind"] == "hub"][:N_DRONES]
    inner = [p for p in pads if p["kind"] != "hub" and max(p["pos"][0], p["pos"][1]) < 700]
    d["world"]["pads"] = hubs + inner
    d["world"]["baseStations"] = [
        b for b in d["world"].get("baseStations", []) if max(b["pos"][0], b["pos"][1]) < 700
    ]
    d["spawn"][0]["pads"] = [p["name"] for p in hubs]
    d["logistics"]["packagePool"] = 40
    d["duration"] = SECONDS
    return d


def outcome() -> dict[str, Any]:
    """Mission records, logistics events and final drone positions (m) of the mini city run."""
    sim = Simulation(mini_city(), record=False, options={"network": "off"})
    sim.run(SECONDS - 1.0)  # before the end: the summary of an open run
    lg = next(e for e in sim.extensions if e.name == "logistics").summary()
    assert lg is not None
    events = [e for e in sim.events if e["event"] not in ("run_start", "run_end")]
    out = {
        "missions": lg["missions"],
        "counts": {k: lg[k] for k in ("missions_generated", "missions_delivered", "missions_completed")},
        "events": events,
        "pos": sim.state.pos_w[: sim.model.n_drones].tolist(),
    }
    sim.close()
    return json.loads(json.dumps(out, default=str))


@pytest.mark.slow
def test_city_logistics_outcome_equals_the_reference() -> None:
    ref = json.loads(REFERENCE.read_text())
    got = outcome()
    assert got["counts"] == ref["counts"]
    assert ref["counts"]["missions_delivered"] > 0  # the run exercises the whole mission
    assert got["missions"] == ref["missions"]
    assert len(got["events"]) == len(ref["events"])
    for e, r in zip(got["events"], ref["events"], strict=True):
        if "pos" in r:  # positions printed with the event: equal within float noise
            assert np.allclose(e.pop("pos"), r.pop("pos"), atol=1e-6)
        assert e == r
    assert np.allclose(got["pos"], ref["pos"], atol=1e-6, rtol=0)


if __name__ == "__main__" and "--write" in sys.argv:
    REFERENCE.write_text(json.dumps(outcome(), indent=None) + "\n")
