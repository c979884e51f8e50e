"""The link state's caches across ticks (only pairs with an end that moved are computed again) give the
numbers a fresh link state computes at the same positions."""

from __future__ import annotations

import numpy as np

from skyemu.net.channel import PropagationConfig, Radio
from skyemu.net.linkstate import LinkState
from skyemu.net.los import BuildingGrid

K = 40
STATIONS = np.array([[0.0, 0.0, 60.0], [150.0, -120.0, 40.0]])


def _state() -> LinkState:
    centres = np.array([[0.0, 0.0, 20.0], [80.0, -60.0, 15.0], [-90.0, 70.0, 25.0]])
    grid = BuildingGrid(centres, np.array([[30.0, 20.0, 20.0], [15, 25, 15], [20, 20, 25]]), np.zeros(3))
    return LinkState([f"v{i}" for i in range(K)], ["bs0", "bs1"], STATIONS, Radio(n=K), Radio(n=2),
                     PropagationConfig(), grid)  # fmt: skip


def test_cached_link_state_equals_a_fresh_one_after_some_vehicles_move() -> None:
    rng = np.random.default_rng(7)
    pos = np.c_[rng.uniform(-200, 200, (K, 2)), rng.uniform(2, 30, K)]
    cached = _state()
    tx = np.array([0, 5, 17, 39, 40, 41])
    for tick in range(4):
        if tick:
            moved = rng.choice(K, size=6, replace=False)  # the others stand still (the cache's case)
            pos = pos.copy()
            pos[moved] += rng.normal(0.0, 30.0, (6, 3)) * [1, 1, 0.1]
        t = 0.2 * tick
        cached.update(t, pos)
        got = cached.rssi_from(tx, -90.0)
        got_col = cached.rssi_from(np.array([3]), -90.0)  # a column computed later in the tick
        fresh = _state()
        fresh.update(t, pos)
        ref = fresh.rssi_from(tx, -90.0)
        assert np.allclose(np.nan_to_num(got, neginf=-999), np.nan_to_num(ref, neginf=-999), atol=1e-9)
        ref_col = fresh.rssi_from(np.array([3]), -90.0)
        assert np.allclose(
            np.nan_to_num(got_col, neginf=-999), np.nan_to_num(ref_col, neginf=-999), atol=1e-9
        )
        for a, b in ((cached.down_rssi, fresh.down_rssi), (cached.up_snr, fresh.up_snr),
                     (cached.pair_dist, fresh.pair_dist)):  # fmt: skip
            assert np.allclose(a, b, atol=1e-9)
        assert (cached.los == fresh.los).all()
