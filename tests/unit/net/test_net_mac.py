"""802.11 airtime, ACK, backoff and retries (reference §4.5, IEEE 802.11-2016 timing)."""

import numpy as np
import pytest

from skyemu.net.mac import (
    DEFAULT_RETRY_LIMIT,
    ack_airtime_s,
    contention_windows,
    exchange_airtime_s,
    expected_delivery,
    frame_airtime_s,
    phy_timing,
    simulate_delivery,
)

US = 1e-6


def test_80211g_airtime_by_hand():
    # 1500 B at 54 Mbit/s (N_DBPS 216): preamble 16 + SIGNAL 4 + 4 * ceil((16 + 12000 + 6) / 216) = 244 us,
    # + 6 us ERP signal extension = 250 us; ACK (14 B) at 24 Mbit/s: 20 + 4 * ceil(134 / 96) + 6 = 34 us
    assert frame_airtime_s(1500, 54.0, "g") == pytest.approx(250 * US)
    assert ack_airtime_s(54.0, "g") == pytest.approx(34 * US)
    timing = phy_timing("g")
    assert timing.slot_s == pytest.approx(9 * US) and timing.sifs_s == pytest.approx(10 * US)
    assert timing.difs_s == pytest.approx(28 * US)
    # DIFS 28 + DATA 250 + SIFS 10 + ACK 34
    assert exchange_airtime_s(1500, 54.0, "g") == pytest.approx(322 * US)
    # 12 Mbit/s: 20 + 4 * ceil(12022 / 48) + 6 = 1030 us, ACK at 12 Mbit/s: 20 + 4 * 3 + 6 = 38 us
    assert frame_airtime_s(1500, 12.0, "g") == pytest.approx(1030 * US)
    assert ack_airtime_s(12.0, "g") == pytest.approx(38 * US)
    # DSSS rates of 802.11g use the DSSS PHY: 192 us long preamble + 8 * 1500 / 11 us
    assert frame_airtime_s(1500, 11.0, "g") == pytest.approx((192 + 1091) * US)


def test_other_modes():
    # reference §4.5 (derived, OFDM without signal extension): 2024 / 1024 / 524 / 244 us, ACK at 6: 44 us
    np.testing.assert_allclose(
        frame_airtime_s(1500, np.array([6.0, 12.0, 24.0, 54.0]), "a") / US, [2024, 1024, 524, 244]
    )
    assert ack_airtime_s(6.0, "a") == pytest.approx(44 * US)
    assert frame_airtime_s(1500, 1.0, "b") == pytest.approx(12192 * US)
    assert frame_airtime_s(1500, 11.0, "b", short_preamble=True) == pytest.approx((96 + 1091) * US)
    # HT MCS7 (65 Mbit/s, N_DBPS 260): 36 + 4 * ceil(12022 / 260) + 6 = 230 us at 2.4 GHz; 224 us at 5 GHz
    assert frame_airtime_s(1500, 65.0, "n") == pytest.approx(230 * US)
    assert frame_airtime_s(1500, 65.0, "n", freq_hz=5.18e9) == pytest.approx(224 * US)
    assert np.all(np.diff(frame_airtime_s(np.array([14, 100, 1500]), 24.0, "a")) > 0)
    with pytest.raises(ValueError):
        frame_airtime_s(1500, 54.0, "b")


def test_contention_window_doubles():
    assert contention_windows(7, "g").tolist() == [15, 31, 63, 127, 255, 511, 1023]
    assert contention_windows(3, "b").tolist() == [31, 63, 127]
    assert DEFAULT_RETRY_LIMIT == 7


def test_expected_delivery_extremes_and_formula():
    stats = expected_delivery(np.array([0.0, 1.0]), 1500, 54.0, "g")
    assert stats.p_delivered.tolist() == [1.0, 0.0]
    assert stats.mean_attempts.tolist() == [1.0, 7.0]
    # success at the first try: DIFS + mean backoff 7.5 slots + exchange
    assert stats.mean_delay_s[0] == pytest.approx(322 * US + 7.5 * 9 * US)
    assert np.isnan(stats.mean_delay_delivered_s[1])
    half = expected_delivery(0.5, 1500, 54.0, "g")
    assert half.p_delivered == pytest.approx(1 - 0.5**7)
    assert half.mean_attempts == pytest.approx(sum(0.5**k for k in range(7)))
    bc = expected_delivery(0.3, 1500, 54.0, "g", broadcast=True)
    assert bc.p_delivered == pytest.approx(0.7) and bc.mean_attempts == pytest.approx(1.0)


def test_simulated_delivery_matches_expectation_and_is_reproducible():
    per = np.full(200_000, 0.4)
    d1, t1, a1 = simulate_delivery(per, np.random.default_rng(5), 1500, 24.0, "g")
    d2, t2, a2 = simulate_delivery(per, np.random.default_rng(5), 1500, 24.0, "g")
    assert np.array_equal(d1, d2) and np.array_equal(t1, t2) and np.array_equal(a1, a2)
    stats = expected_delivery(0.4, 1500, 24.0, "g")
    assert d1.mean() == pytest.approx(stats.p_delivered, abs=2e-3)
    assert a1.mean() == pytest.approx(stats.mean_attempts, rel=0.01)
    assert t1.mean() == pytest.approx(stats.mean_delay_s, rel=0.01)
    assert a1.max() == 7 and a1.min() == 1
    # mean-backoff mode is deterministic given the attempt draws
    _, tm, am = simulate_delivery(np.zeros(3), np.random.default_rng(0), 1500, 54.0, "g", backoff="mean")
    np.testing.assert_allclose(tm, 322 * US + 7.5 * 9 * US)
    assert am.tolist() == [1, 1, 1]


def test_simulated_delivery_edge_cases():
    rng = np.random.default_rng(1)
    delivered, delay, attempts = simulate_delivery(np.ones(4), rng, retry_limit=3)
    assert not delivered.any() and attempts.tolist() == [3, 3, 3, 3] and np.all(delay > 0)
    delivered, _, attempts = simulate_delivery(np.full(1000, 0.5), rng, broadcast=True)
    assert attempts.max() == 1 and 0.4 < delivered.mean() < 0.6
    with pytest.raises(ValueError):
        simulate_delivery(np.zeros(2), rng, retry_limit=0)
    with pytest.raises(ValueError):
        simulate_delivery(np.zeros(2), rng, backoff="none")
