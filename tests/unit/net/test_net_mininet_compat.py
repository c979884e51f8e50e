"""Mininet-WiFi compatibility mode: integer-truncated RSSI and ranges (reference §3.2-3.5), exactly."""

import numpy as np
import pytest

from skyemu.net.channel import mininet_range_m, mininet_rssi_dbm, mininet_txpower_for_range
from skyemu.net.linkbudget import link_budget

D = np.array([1, 10, 50, 100, 200, 300, 350], dtype=float)

TABLE_3_5 = {
    ("logDistance", 3.0): ([-16, -46, -66, -76, -85, -90, -92], 313.9),
    ("logDistance", 2.0): ([-16, -36, -49, -56, -62, -65, -66], 5562.0),
    ("logDistance", 4.0): ([-16, -56, -83, -96, -108, -115, -117], 74.6),
    ("logDistance", 4.5): ([-16, -61, -92, -106, -119, -127, -130], 46.2),
    ("friis", None): ([-16, -36, -50, -56, -62, -65, -66], 5562.0),
    ("ITU", None): ([-15, -43, -80, -91, -103, -109, -112], 491.0),
}


@pytest.mark.parametrize(("model", "exp"), list(TABLE_3_5))
def test_table_3_5_exact(model, exp):
    rssi_ref, range_ref = TABLE_3_5[(model, exp)]
    kw = {} if exp is None else {"exp": exp}
    rssi = mininet_rssi_dbm(model, D, 14, 5, 5, 2.412, **kw)
    assert rssi.tolist() == rssi_ref
    assert mininet_range_m(model, 14, 5, 2.412, -91, **kw) == pytest.approx(range_ref, abs=0.1)


def test_brief_vector_via_link_budget():
    out = link_budget(
        "logDistance", [1, 10, 50, 100, 200, 300], exp=3, txpower_dbm=14, gain_dbi=5, compat="mininet-wifi"
    )
    assert [row["rssi_dbm"] for row in out["rows"]] == [-16, -46, -66, -76, -85, -90]
    assert out["range_m"] == 314
    assert [row["snr_db"] for row in out["rows"]] == [75, 45, 25, 15, 6, 1]


def test_itu_exponent_switch_and_range_inverse():
    assert mininet_rssi_dbm("ITU", np.array([16.0, 17.0])).tolist() == [-49, -62]
    # the range inverse always uses N = 28 although the RSSI already reaches -91 dBm at 100 m
    assert mininet_range_m("ITU") == pytest.approx(491.1, abs=0.1)
    assert mininet_rssi_dbm("ITU", np.array([100.0]))[0] == -91


def test_unetyemu_vectors():
    d = np.array([50, 100, 200, 300, 350, 400], dtype=float)
    assert mininet_rssi_dbm("logDistance", d, 22, 2, 2).tolist() == [-64, -74, -83, -88, -90, -92]
    assert mininet_rssi_dbm("logDistance", d, 16.93, 2, 2).tolist() == pytest.approx(
        [-69, -79, -88, -93, -95, -97], abs=0.1
    )


def test_txpower_given_range():
    assert mininet_txpower_for_range("logDistance", 350, gain_dbi=2) == 22
    assert mininet_txpower_for_range("logDistance", 1, gain_dbi=5) == 1  # "cannot be satisfied" -> 1 dBm
    # inverse consistency for friis and ITU: the power found gives back the range
    for model, rng in (("friis", 10_000.0), ("ITU", 2_000.0)):
        tx = mininet_txpower_for_range(model, rng, gain_dbi=5)
        assert tx > 1
        assert mininet_range_m(model, tx, 5) == pytest.approx(rng, rel=0.15)  # int(txpower) in the range


def test_log_normal_shadowing_sign_conventions():
    # RSSI adds gRandom to the path loss (inside the truncation); the range subtracts it
    rssi = mininet_rssi_dbm("logNormalShadowing", np.array([100.0]), gRandom=1.37)
    assert rssi[0] == 24 - (40 + int(60 + 1.37))
    assert mininet_range_m("logNormalShadowing", gRandom=3.0) > mininet_range_m("logDistance")


def test_two_ray_defects_only_in_compat():
    # Mininet-WiFi's two-ray: f = 20 MHz channel width and d_cross / 1000 -> about 838 m with 1 m antennas
    d = np.array([837.0, 839.0])
    rssi = mininet_rssi_dbm("twoRayGround", d)
    friis_rssi = mininet_rssi_dbm("friis", d)
    assert rssi[0] == friis_rssi[0]
    assert rssi[1] == 24  # the linear "loss" pt*gt*gr/d^4 truncates to 0 dB
    out = link_budget("twoRayGround", [839.0])
    assert out["rows"][0]["rssi_dbm"] < -60  # the native model is a real two-ray loss


def test_compat_rejects_models_and_modes():
    with pytest.raises(ValueError):
        mininet_rssi_dbm("airToGround", np.array([1.0]))
    with pytest.raises(ValueError):
        link_budget("airToGround", [10.0], compat="mininet-wifi")
    with pytest.raises(ValueError, match="compat"):
        link_budget("logDistance", [10.0], compat="ns-3")
