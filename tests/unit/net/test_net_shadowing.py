"""Seeded, spatially correlated log-normal shadowing (Gudmundson)."""

import numpy as np
import pytest

from skyemu.net.channel import ShadowingField


def positions(n, seed=0):
    return np.random.default_rng(seed).uniform(0, 1000, (n, 3))


def test_reproducible_for_a_seed():
    a, b = positions(50), positions(4, 1)
    f1, f2, f3 = (
        ShadowingField(2.0, 50.0, rng=11),
        ShadowingField(2.0, 50.0, rng=11),
        ShadowingField(2.0, 50.0, rng=12),
    )
    for step in range(3):
        move = np.array([step * 5.0, 0.0, 0.0])
        x1, x2, x3 = f1.update(a + move, b), f2.update(a + move, b), f3.update(a + move, b)
        assert np.array_equal(x1, x2)
        assert not np.allclose(x1, x3)


def test_constant_while_nodes_stand_still():
    a, b = positions(20), positions(3, 1)
    f = ShadowingField(3.0, 30.0, rng=np.random.default_rng(0))
    first = f.update(a, b).copy()
    for _ in range(5):
        assert np.array_equal(f.update(a, b), first)  # never a fresh draw per packet / tick


def test_statistics_and_spatial_correlation():
    n = 20000
    a, b = positions(n), positions(1, 1)
    sigma, dcorr = 4.0, 50.0
    f = ShadowingField(sigma, dcorr, rng=5)
    x0 = f.update(a, b)[:, 0].copy()
    assert x0.std() == pytest.approx(sigma, rel=0.03)
    assert abs(x0.mean()) < 0.1
    step = 10.0  # each node moves 10 m: correlation exp(-10 / 50) = 0.82
    x1 = f.update(a + np.array([step, 0.0, 0.0]), b)[:, 0].copy()
    assert np.corrcoef(x0, x1)[0, 1] == pytest.approx(np.exp(-step / dcorr), abs=0.02)
    assert x1.std() == pytest.approx(sigma, rel=0.03)
    x2 = f.update(a + np.array([step + 500.0, 0.0, 0.0]), b)[:, 0]
    assert abs(np.corrcoef(x1, x2)[0, 1]) < 0.05  # far beyond the decorrelation distance
    # moving the other end counts too
    g = ShadowingField(sigma, dcorr, rng=6)
    y0 = g.update(a, b)[:, 0].copy()
    y1 = g.update(a, b + 25.0)[:, 0]
    moved = np.linalg.norm([25.0, 25.0, 25.0])
    assert np.corrcoef(y0, y1)[0, 1] == pytest.approx(np.exp(-moved / dcorr), abs=0.02)


def test_all_pairs_field_is_reciprocal():
    f = ShadowingField(2.0, 50.0, rng=1)
    p = positions(30)
    x = f.update(p)
    assert np.allclose(x, x.T)
    x = f.update(p + 3.0)
    assert np.allclose(x, x.T)


def test_validation():
    with pytest.raises(ValueError):
        ShadowingField(-1.0)
    with pytest.raises(ValueError):
        ShadowingField(2.0, 0.0)
