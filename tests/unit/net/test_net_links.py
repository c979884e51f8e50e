"""Link table, SINR and association with hysteresis."""

import numpy as np
import pytest

from skyemu.net.channel import (
    Associator,
    PropagationConfig,
    Radio,
    ShadowingField,
    associate,
    compute_links,
    db_to_mw,
    friis,
    logDistance,
    mw_to_db,
    per_at_rate,
    sinr_db,
    twoRayGround,
)

F24 = 2.412e9


def test_link_table_by_hand():
    a = np.array([[0.0, 0.0, 0.0], [0.0, 300.0, 0.0]])
    b = np.array([[100.0, 0.0, 0.0], [0.0, 0.0, 30.0], [1000.0, 0.0, 0.0]])
    ra = Radio(n=2, gain_dbi=[2.0, 3.0], noise_dbm=-95.0)
    rb = Radio(n=3, tx_power_dbm=[20.0, 10.0, 14.0], gain_dbi=5.0)
    t = compute_links(a, b, ra, rb)
    d = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=-1)
    np.testing.assert_allclose(t.distance_m, d, rtol=1e-12, atol=1e-9)
    rssi = rb.tx_power_dbm[None, :] + 5.0 + ra.gain_dbi[:, None] - logDistance(d, F24)
    np.testing.assert_allclose(t.rssi_dbm, rssi)
    np.testing.assert_allclose(t.snr_db, rssi + 95.0)
    assert t.los.all() and not t.walls.any()
    assert t.rate_mbit_s[0, 0] == 54.0  # short, strong link
    assert t.rate_mbit_s[1, 2] == 0.0 and t.rate_index[1, 2] == -1  # too far for any rate
    ok = t.rate_index >= 0
    exact = np.array(
        [per_at_rate(s, r, "g", 1500) for s, r in zip(t.snr_db[ok], t.rate_mbit_s[ok], strict=True)]
    )
    np.testing.assert_allclose(t.per[ok], exact, atol=0.02)


def test_all_pairs_table():
    rng = np.random.default_rng(0)
    p = rng.uniform(0, 200, (30, 3))
    t = compute_links(p, None, Radio(n=30))
    assert t.rssi_dbm.shape == (30, 30)
    assert np.all(np.isneginf(t.rssi_dbm.diagonal())) and np.all(t.rate_mbit_s.diagonal() == 0)
    assert np.all(t.per.diagonal() == 1.0)
    off = ~np.eye(30, dtype=bool)
    np.testing.assert_allclose(t.rssi_dbm[off], t.rssi_dbm.T[off])


def test_geometry_aware_models():
    a = np.array([[0.0, 0.0, 1.5]])
    b = np.array([[5000.0, 0.0, 30.0]])
    t = compute_links(
        a, b, Radio(n=1), Radio(n=1, height_offset_m=2.0), PropagationConfig(model="twoRayGround")
    )
    d = np.hypot(5000.0, 30.5)
    expected = twoRayGround(d, F24, h_tx_m=32.0, h_rx_m=1.5)
    assert t.path_loss_db[0, 0] == pytest.approx(expected)
    assert expected > friis(d, F24)  # beyond the cross-over two-ray loses more
    a2g = PropagationConfig(model="airToGround", environment="urban")
    drone_high = compute_links(
        np.array([[0.0, 0.0, 300.0]]), np.array([[300.0, 0.0, 0.0]]), Radio(n=1), Radio(n=1), a2g
    )
    drone_low = compute_links(
        np.array([[0.0, 0.0, 20.0]]), np.array([[423.8, 0.0, 0.0]]), Radio(n=1), Radio(n=1), a2g
    )
    assert drone_high.distance_m[0, 0] == pytest.approx(drone_low.distance_m[0, 0], rel=1e-3)
    assert drone_high.rssi_dbm[0, 0] > drone_low.rssi_dbm[0, 0] + 10  # higher elevation, more LoS


def test_shadowing_is_applied_and_required():
    p = np.array([[0.0, 0.0, 10.0], [100.0, 0.0, 10.0]])
    cfg = PropagationConfig(model="logNormalShadowing")
    with pytest.raises(ValueError, match="ShadowingField"):
        compute_links(p, None, Radio(n=2), config=cfg)
    field = ShadowingField(sigma_db=4.0, rng=3)
    t = compute_links(p, None, Radio(n=2), config=cfg, shadowing=field)
    x = field.value_db[0, 1]
    assert t.path_loss_db[0, 1] == pytest.approx(logDistance(100.0, F24) + x)
    assert t.path_loss_db[1, 0] == pytest.approx(t.path_loss_db[0, 1])


def test_sinr_by_hand():
    p = np.array([[-60.0, -70.0, -80.0], [-75.0, -65.0, -90.0]])  # (R=2, T=3)
    active = np.array([True, True, False])
    s = sinr_db(p, active, noise_dbm=-91.0)
    n = db_to_mw(-91.0)
    assert s[0, 0] == pytest.approx(float(mw_to_db(db_to_mw(-60.0) / (n + db_to_mw(-70.0)))))
    assert s[1, 1] == pytest.approx(float(mw_to_db(db_to_mw(-65.0) / (n + db_to_mw(-75.0)))))
    # an inactive transmitter's SINR if it joined: interference of both active ones
    assert s[0, 2] == pytest.approx(
        float(mw_to_db(db_to_mw(-80.0) / (n + db_to_mw(-60.0) + db_to_mw(-70.0))))
    )
    quiet = sinr_db(p, np.array([True, False, False]), noise_dbm=-91.0)
    assert quiet[0, 0] == pytest.approx(31.0)  # no interferer: SINR = SNR
    assert np.all(s <= sinr_db(p, np.zeros(3, dtype=bool), -91.0) + 1e-9)


def test_association_rules():
    rssi = np.array([[-70.0, -68.0], [-70.0, -60.0], [-95.0, -99.0], [-95.0, -80.0], [-80.0, -95.0]])
    cur = np.array([0, 0, -1, 0, -1])
    new = associate(rssi, cur, threshold_dbm=-90.0, hysteresis_db=3.0)
    # within hysteresis: stay; 10 dB better: hand over; nothing above threshold: none;
    # serving fell below threshold - hysteresis: move; unassociated: join the best
    assert new.tolist() == [0, 1, -1, 1, 0]
    # at the edge: -92 dBm serving is kept (threshold -90, hysteresis 3) when nothing better exists
    assert associate(np.array([[-92.0, -99.0]]), np.array([0]), -90.0, 3.0).tolist() == [0]
    # dwell time blocks a handover, not the initial association nor leaving a lost station
    held = associate(rssi, cur, -90.0, 3.0, time_in_state_s=np.zeros(5), min_dwell_s=2.0)
    assert held.tolist() == [0, 0, -1, 1, 0]


def test_no_flapping_between_two_stations():
    # a node flies from station 0 to station 1 and back; noisy RSSI (shadowing-like jitter of +-2 dB)
    stations = np.array([[0.0, 0.0, 10.0], [400.0, 0.0, 10.0]])
    x = np.concatenate([np.linspace(0, 400, 400), np.linspace(400, 0, 400)])
    rng = np.random.default_rng(2)
    assoc = Associator(1, threshold_dbm=-90.0, hysteresis_db=4.0, min_dwell_s=2.0)
    serving = []
    for xi in x:
        d = np.abs(stations[:, 0] - xi) + 1.0
        rssi = 24.0 - logDistance(d, F24, exp=2.5) + rng.uniform(-2, 2, 2)
        s, _ = assoc.step(rssi[None, :], dt_s=0.1)
        serving.append(int(s[0]))
    serving = np.array(serving)
    changes = np.count_nonzero(np.diff(serving))
    assert changes == 2  # one handover each way
    assert serving[0] == 0 and serving[399] == 1 and serving[-1] == 0
    # without hysteresis the same trace flaps
    flappy = Associator(1, threshold_dbm=-90.0, hysteresis_db=0.0, min_dwell_s=0.0)
    rng = np.random.default_rng(2)
    out = [int(flappy.step((24.0 - logDistance(np.abs(stations[:, 0] - xi) + 1.0, F24, exp=2.5)
                            + rng.uniform(-2, 2, 2))[None, :], 0.1)[0][0]) for xi in x]  # fmt: skip
    assert np.count_nonzero(np.diff(out)) > 2


def test_association_validates():
    with pytest.raises(ValueError):
        associate(np.zeros((2, 2)), np.array([0]))
    with pytest.raises(ValueError):
        associate(np.zeros((1, 2)), np.array([5]))
    assert associate(np.zeros((3, 0)), np.full(3, -1)).tolist() == [-1, -1, -1]
