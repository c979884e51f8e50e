"""The city-scale scenario (``scenarios/city.json``): 2000 delivery drones, 10 base stations, 3 × 3 km.

Shortened to 2 simulated seconds (before the first mission): it must compile (arena sized from the fleet,
one carry weld per drone instead of one per drone × package), keep every drone resting on its pad with its
four contacts without overflowing MuJoCo's arena, and run the simulated network over 2010 nodes.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from skyemu import load
from skyemu.sim import Simulation

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]


def test_city_scenario_starts_at_scale(tmp_path: Path) -> None:
    scn = load(ROOT / "scenarios" / "city.json")
    sim = Simulation(scn, out_dir=tmp_path / "run", duration=2.0)
    m = sim.model
    assert m.n_drones == 2000
    assert len(m.base_stations) == 10
    assert m.mj.neq == m.n_drones  # one carry weld per drone (no roof-pad cars: no ride welds)
    assert len(m.packages) == 1000
    summary = sim.run()
    d = sim.state.data
    # every drone rests on its pad: asleep there (MuJoCo computes no contacts for it), in contact either way
    assert sim.state.asleep().all() and sim.contacts.in_contact.all()
    # the arena holds every drone's pad contacts awake too (four corners or more each)
    m.mj.opt.enableflags &= ~int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    sim.step(5)
    for w in (mujoco.mjtWarning.mjWARN_CNSTRFULL, mujoco.mjtWarning.mjWARN_CONTACTFULL):
        assert d.warning[int(w)].number == 0
    assert d.ncon >= 4 * m.n_drones
    pads = np.array([m.pads[v.pad].top_w for v in m.vehicles[: m.n_drones]])
    bottom = sim.state.pos_w[: m.n_drones, 2] - np.array([af.half_size[2] for af in m.airframes])
    np.testing.assert_allclose(bottom, pads[:, 2], atol=0.01)
    np.testing.assert_allclose(sim.state.pos_w[: m.n_drones, :2], pads[:, :2], atol=0.01)
    assert summary["logistics"]["collisions"] == 0
    assert summary["network"]["mode"] == "sim"
