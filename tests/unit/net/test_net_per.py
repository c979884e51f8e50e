"""PER from SNR per 802.11 rate and frame length; rate selection (reference §4.4)."""

import numpy as np
import pytest

from skyemu.net.channel import packet_error_rate, per_at_rate, per_table, rates_mbit_s, select_rate
from skyemu.net.per import RATE_TABLES, erfc

SNR = np.arange(-30.0, 60.0, 0.05)


def test_erfc_matches_math():
    import math

    x = np.linspace(-4, 6, 201)
    ref = np.array([math.erfc(v) for v in x])
    np.testing.assert_allclose(erfc(x), ref, rtol=2e-7)


@pytest.mark.parametrize("mode", sorted(RATE_TABLES))
def test_per_monotone_and_extremes(mode):
    per = packet_error_rate(SNR, mode, 1500)
    assert per.shape == (len(SNR), len(RATE_TABLES[mode]))
    assert np.all(np.diff(per, axis=0) <= 1e-15)  # non-increasing in SNR
    assert np.all(per[0] == 1.0) and np.all(per[-1] == 0.0)  # exactly 1 and 0 at the extremes
    lengths = np.array([14, 100, 500, 1500, 4000])
    by_len = packet_error_rate(SNR[:, None], mode, lengths[None, :])  # (S, L, R)
    assert np.all(np.diff(by_len, axis=1) >= -1e-15)  # non-decreasing in frame length
    assert np.all((per >= 0) & (per <= 1))


# reference §4.4 (derived): SNR (dB) where the analytic PER of a 1500-byte frame falls to 0.5 / 0.1
THRESHOLDS = {
    6: (2.5, 3.2), 9: (5.4, 6.0), 12: (5.5, 6.1), 18: (8.4, 9.0),
    24: (11.8, 12.6), 36: (15.1, 15.7), 48: (19.7, 20.4), 54: (21.0, 21.6),
}  # fmt: skip


@pytest.mark.parametrize("rate", sorted(THRESHOLDS))
def test_ofdm_reference_thresholds(rate):
    snr = np.arange(-5, 30, 0.01)
    per = per_at_rate(snr, float(rate), "g", 1500)
    half, tenth = THRESHOLDS[rate]
    assert snr[np.argmax(per <= 0.5)] == pytest.approx(half, abs=0.15)
    assert snr[np.argmax(per <= 0.1)] == pytest.approx(tenth, abs=0.15)


def test_wmediumd_formula_by_hand():
    # 6 Mbit/s: BPSK, rate-1/2 code, union bound over d = 10..19 (a_d = 11, 0, 38, 0, 193, ...)
    import math

    snr_db = 3.0
    rho = 0.5 * math.erfc(math.sqrt(10 ** (snr_db / 10)))
    a_d = (11, 0, 38, 0, 193, 0, 1331, 0, 7275, 0)

    def p_d(d):
        s = sum(math.comb(d, k) * rho**k * (1 - rho) ** (d - k) for k in range(d // 2 + 1, d + 1))
        if d % 2 == 0:
            s += 0.5 * math.comb(d, d // 2) * rho ** (d // 2) * (1 - rho) ** (d // 2)
        return s

    pu = min(1.0, sum(a * p_d(10 + i) for i, a in enumerate(a_d)))
    expected = 1 - (1 - pu) ** (8 * 1500)
    assert per_at_rate(snr_db, 6.0, "g", 1500) == pytest.approx(expected, rel=1e-5)


def test_dsss_rates_work_below_zero_snr():
    # DSSS processing gain: 1 Mbit/s still works around -2 dB (Mininet-WiFi's table: PER 0.04 at -93 dBm)
    assert per_at_rate(-2.0, 1.0, "b", 1500) < 0.5
    assert per_at_rate(-8.0, 1.0, "b", 1500) == pytest.approx(1.0)
    with pytest.raises(ValueError):
        per_at_rate(10.0, 54.0, "b", 1500)


@pytest.mark.parametrize("mode", sorted(RATE_TABLES))
def test_rate_selection_rises_with_snr(mode):
    rates = rates_mbit_s(mode)
    idx, rate, per = select_rate(packet_error_rate(SNR, mode, 1500), rates)
    assert np.all(np.diff(rate) >= 0)  # higher SNR never selects a lower rate
    assert rate[-1] == rates.max() and rate[0] == 0.0 and idx[0] == -1
    assert per[-1] == 0.0
    assert len(np.unique(rate)) >= 4
    # the selected rate maximises goodput
    good = rates * (1 - packet_error_rate(SNR, mode, 1500))
    ok = idx >= 0
    np.testing.assert_allclose(rate[ok] * (1 - per[ok]), good.max(axis=1)[ok])


def test_per_table_matches_analytic():
    table = per_table("g", 1500)
    snr = np.array([-40.0, -3.0, 4.0, 8.77, 15.3, 21.2, 30.0, 80.0])
    _, rate, per = table.lookup(snr)
    _, exact_rate, exact_per = select_rate(packet_error_rate(snr, "g", 1500), rates_mbit_s("g"))
    np.testing.assert_allclose(per, exact_per, atol=0.02)
    assert np.all(np.abs(rate - exact_rate) <= 6)  # only at a switching point can the nearest grid row differ
    assert rate[0] == 0.0 and per[0] == 1.0 and rate[-1] == 54.0 and per[-1] == 0.0
    assert table.lookup(np.full((3, 4), 25.0))[1].shape == (3, 4)
