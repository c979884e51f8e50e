"""link_budget(): the function behind `skyemu net link`."""

import pytest

from skyemu.net.channel import per_at_rate
from skyemu.net.linkbudget import link_budget


def test_structure_and_defaults():
    out = link_budget("logDistance", [1.0, 100.0, 300.0, 2000.0])
    assert set(out) == {"range_m", "rows"}
    assert out["range_m"] == pytest.approx(313.92, abs=0.01)  # Mininet-WiFi defaults, exact (native)
    assert [set(r) for r in out["rows"]] == [{"distance_m", "rssi_dbm", "snr_db", "per", "rate_mbit_s"}] * 4
    r1, r100, r300, far = out["rows"]
    assert r1["rssi_dbm"] == pytest.approx(-16.095, abs=1e-3)
    assert r100["snr_db"] == pytest.approx(r100["rssi_dbm"] + 91.0)
    assert r1["rate_mbit_s"] == 54.0 and r1["per"] == 0.0
    assert 0 < r300["rate_mbit_s"] < r100["rate_mbit_s"] <= 54.0
    assert far["rate_mbit_s"] == 0.0 and far["per"] == pytest.approx(1.0)
    assert r100["per"] == pytest.approx(
        per_at_rate(r100["snr_db"], r100["rate_mbit_s"], "g", 1500), abs=1e-12
    )
    assert all(isinstance(v, float) for r in out["rows"] for v in r.values())


def test_parameters():
    base = link_budget("logDistance", [100.0])["rows"][0]["rssi_dbm"]
    assert link_budget("logDistance", [100.0], exp=4.0)["rows"][0]["rssi_dbm"] == pytest.approx(base - 20.0)
    assert link_budget("logDistance", [100.0], txpower_dbm=20.0)["rows"][0]["rssi_dbm"] == pytest.approx(
        base + 6
    )
    assert link_budget("logDistance", [100.0], gain_dbi=2.0)["rows"][0]["rssi_dbm"] == pytest.approx(base - 6)
    five = link_budget("logDistance", [100.0], freq_ghz=5.18)["rows"][0]["rssi_dbm"]
    assert five < base
    noisy = link_budget("logDistance", [100.0], noise_dbm=-80.0)
    assert noisy["rows"][0]["snr_db"] == pytest.approx(base + 80.0)
    assert noisy["range_m"] < 313.0
    assert link_budget("ITU", [10.0], nFloors=2, lF=10.0)["rows"][0]["rssi_dbm"] == pytest.approx(
        link_budget("ITU", [10.0])["rows"][0]["rssi_dbm"] - 20.0
    )
    a2g = link_budget("airToGround", [150.0, 600.0], environment="dense-urban", height_m=120.0)
    assert a2g["range_m"] > 0 and a2g["rows"][0]["rssi_dbm"] > a2g["rows"][1]["rssi_dbm"]
    assert link_budget("logDistance", [50.0], mode="b")["rows"][0]["rate_mbit_s"] == 11.0
    assert link_budget("twoRayGround", [50.0], h_tx_m=30.0)["rows"][0]["rssi_dbm"] > -60


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"model": "young", "distances_m": [1.0]}, "unknown propagation model"),
        ({"model": "logDistance", "distances_m": [-1.0]}, "distances"),
        ({"model": "logDistance", "distances_m": []}, "distance"),
        ({"model": "logDistance", "distances_m": ["x"]}, "distances"),
        ({"model": "logDistance", "distances_m": [1.0], "compat": "wmediumd"}, "compat"),
        ({"model": "friis", "distances_m": [1.0], "exp": 3.0}, "exp"),
        ({"model": "logDistance", "distances_m": [1.0], "exp": -2.0}, "exp"),
        ({"model": "logDistance", "distances_m": [1.0], "freq_ghz": 0.0}, "freq"),
        ({"model": "logDistance", "distances_m": [1.0], "colour": "red"}, "unknown parameter"),
        ({"model": "logDistance", "distances_m": [1.0], "mode": "ac"}, "mode"),
    ],
)
def test_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        link_budget(**kwargs)
