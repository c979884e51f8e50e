"""Propagation models against reference values (reference/channel-models.md §1, §2)."""

import math

import numpy as np
import pytest

from skyemu.net.channel import (
    ITU,
    NS3_REFERENCE_LOSS_DB,
    PropagationConfig,
    airToGround,
    channel_to_freq_hz,
    coverage_radius_m,
    friis,
    logDistance,
    logNormalShadowing,
    los_probability,
    path_loss_db,
    thermal_noise_dbm,
    two_ray_crossover_m,
    twoRayGround,
)
from skyemu.net.propagation import AIR_TO_GROUND_ENVIRONMENTS, air_to_ground_env, model_parameters
from skyemu.net.radio import Radio, wavelength_m

F24 = 2.412e9


def test_channel_numbers_and_wavelength():
    assert channel_to_freq_hz(1) == pytest.approx(2.412e9)
    assert channel_to_freq_hz(14) == pytest.approx(2.484e9)
    assert channel_to_freq_hz(36) == pytest.approx(5.180e9)
    np.testing.assert_allclose(channel_to_freq_hz([1, 6, 11, 149]), [2.412e9, 2.437e9, 2.462e9, 5.745e9])
    assert wavelength_m(F24) == pytest.approx(0.12429, abs=1e-5)
    for bad in (0, 15, 200):
        with pytest.raises(ValueError):
            channel_to_freq_hz(bad)
    with pytest.raises(ValueError):
        channel_to_freq_hz(36, band="2.4")


def test_thermal_noise():
    assert thermal_noise_dbm(20e6, 7.0) == pytest.approx(-94.0, abs=0.02)
    assert thermal_noise_dbm(20e6, 4.0) == pytest.approx(-97.0, abs=0.02)


def test_radio_broadcasts_and_validates():
    r = Radio(tx_power_dbm=[10.0, 20.0], gain_dbi=2.0)
    assert len(r) == 2
    np.testing.assert_array_equal(r.gain_dbi, [2.0, 2.0])
    assert Radio.from_channel(3, 36).freq_hz[0] == pytest.approx(5.18e9)
    with pytest.raises(ValueError):
        Radio(mode="ac")
    with pytest.raises(ValueError):
        Radio(tx_power_dbm=[1.0, 2.0], gain_dbi=[1.0, 2.0, 3.0])


def test_friis_reference_values():
    assert friis(1.0, F24) == pytest.approx(40.095, abs=1e-3)
    assert friis(1.0, 5.18e9) == pytest.approx(46.734, abs=1e-3)
    # exact c gives 46.684; ns-3's 46.6777 was computed with c = 3e8
    assert friis(1.0, 5.15e9) == pytest.approx(NS3_REFERENCE_LOSS_DB, abs=0.01)
    d = np.array([2.0, 10.0, 123.0])
    np.testing.assert_allclose(friis(d, F24), 20 * np.log10(d) + 20 * np.log10(F24) - 147.55, atol=0.01)
    assert friis(1.0, F24, system_loss=2.0) == pytest.approx(friis(1.0, F24) + 10 * math.log10(2.0))
    assert friis(0.0, F24) == pytest.approx(friis(0.1, F24))  # Mininet-WiFi's d = 0 -> 0.1 m


def test_log_distance_ns3_vector():
    # default reference loss: Friis at d0 (like ns-3), 46.6777 dB at 1 m and 5.15 GHz
    assert logDistance(1.0, 5.15e9) == pytest.approx(46.6777, abs=0.01)
    # with ns-3's literal ReferenceLoss the numbers are ns-3's to the last digit
    ns3 = logDistance(np.array([1.0, 10.0, 100.0]), 5.15e9, ref_loss_db=NS3_REFERENCE_LOSS_DB)
    np.testing.assert_allclose(ns3, [46.6777, 76.6777, 106.6777], atol=1e-9)
    assert logDistance(0.5, F24) == pytest.approx(logDistance(1.0, F24))  # d <= d0 -> PL(d0)
    assert logDistance(20.0, F24, exp=2.0, ref_distance_m=2.0) == pytest.approx(friis(2.0, F24) + 20.0)


# reference §2.7: gains 14 + 5 + 5 = 24 dB, 2.412 GHz, exact (non-truncated) values
TABLE_2_7 = {
    2.0: ([-16.1, -36.1, -50.1, -56.1, -62.1, -65.6, -67.0], 5562.0),
    3.0: ([-16.1, -46.1, -67.1, -76.1, -85.1, -90.4, -92.4], 313.9),
    3.5: ([-16.1, -51.1, -75.6, -86.1, -96.6, -102.8, -105.1], 138.1),
    4.0: ([-16.1, -56.1, -84.1, -96.1, -108.1, -115.2, -117.9], 74.6),
    4.5: ([-16.1, -61.1, -92.5, -106.1, -119.6, -127.6, -130.6], 46.2),
}
DISTANCES = [1, 10, 50, 100, 200, 300, 350]


@pytest.mark.parametrize("n", sorted(TABLE_2_7))
def test_log_distance_table(n):
    rssi_ref, range_ref = TABLE_2_7[n]
    rssi = 24.0 - logDistance(np.array(DISTANCES, dtype=float), F24, exp=n)
    np.testing.assert_allclose(rssi, rssi_ref, atol=0.051)
    assert coverage_radius_m("logDistance", 14, 5, 5, -91, F24, exp=n) == pytest.approx(range_ref, abs=0.051)


def test_log_normal_shadowing_adds_value():
    d = np.array([[10.0, 50.0]])
    x = np.array([[1.5, -2.0]])
    np.testing.assert_allclose(logNormalShadowing(d, F24, shadowing_db=x), logDistance(d, F24) + x)


def test_two_ray_crossover_reference():
    for ht, hr, dc in ((1, 1, 101.1), (1.5, 1.5, 227.5), (30, 1.5, 4550), (100, 1.5, 15166)):
        assert two_ray_crossover_m(F24, ht, hr) == pytest.approx(dc, rel=1e-3)


def test_two_ray_regimes_and_continuity():
    ht, hr = 30.0, 1.5
    dc = float(two_ray_crossover_m(F24, ht, hr))
    near = np.array([10.0, 500.0, 0.99 * dc])
    np.testing.assert_allclose(twoRayGround(near, F24, h_tx_m=ht, h_rx_m=hr), friis(near, F24))
    far = np.array([1.01 * dc, 2 * dc, 10 * dc])
    expected = 40 * np.log10(far) - 20 * np.log10(ht * hr)
    np.testing.assert_allclose(twoRayGround(far, F24, h_tx_m=ht, h_rx_m=hr), expected)
    # continuous at the cross-over, 40 dB/decade beyond, 20 dB/decade before
    lo, hi = twoRayGround(np.array([dc * (1 - 1e-9), dc * (1 + 1e-9)]), F24, h_tx_m=ht, h_rx_m=hr)
    assert hi - lo == pytest.approx(0.0, abs=1e-6)
    slope_far = np.diff(twoRayGround(np.array([2 * dc, 20 * dc]), F24, h_tx_m=ht, h_rx_m=hr))[0]
    assert slope_far == pytest.approx(40.0)
    # the carrier matters (Mininet-WiFi's bug used the 20 MHz channel width): d_c scales with f
    assert two_ray_crossover_m(5.18e9, ht, hr) == pytest.approx(dc * 5.18e9 / F24)
    # per-pair heights broadcast (N, M)
    pl = twoRayGround(
        np.full((2, 3), 5000.0), F24, h_tx_m=np.array([[10.0, 20.0, 30.0]]), h_rx_m=[[1.5], [3.0]]
    )
    assert pl.shape == (2, 3) and pl[0, 0] > pl[1, 2]


def test_itu_hand_computation():
    f_term = 20 * math.log10(2412.0)
    assert ITU(10.0, F24) == pytest.approx(f_term + 28 * 1 - 28)
    assert ITU(50.0, F24) == pytest.approx(f_term + 38 * math.log10(50) - 28)
    assert ITU(16.0, F24) == pytest.approx(f_term + 28 * math.log10(16) - 28)
    assert ITU(17.0, F24) - ITU(16.0, F24) > 12.0  # the original's jump at 16 m
    assert ITU(10.0, F24, n_floors=2, floor_loss_db=15.0) == pytest.approx(ITU(10.0, F24) + 30.0)
    assert ITU(50.0, F24, power_loss_coeff=30.0) == pytest.approx(f_term + 30 * math.log10(50) - 28)
    cont = ITU(np.array([8.0, 16.0, 16.0 + 1e-9, 50.0]), F24, continuous=True)
    assert cont[0] == pytest.approx(ITU(8.0, F24))
    assert cont[2] - cont[1] == pytest.approx(0.0, abs=1e-6)
    assert cont[3] == pytest.approx(f_term + 28 * math.log10(16) + 38 * math.log10(50 / 16) - 28)


def test_air_to_ground_los_probability():
    theta = np.linspace(0, 90, 181)
    for env in AIR_TO_GROUND_ENVIRONMENTS:
        p = los_probability(theta, env)
        assert np.all(np.diff(p) >= 0), env
        assert np.all(np.diff(p)[p[1:] < 0.999] > 0), env
        assert np.all((p > 0) & (p < 1))
        assert p[0] < 0.1
    assert los_probability(90.0, "suburban") > 0.999
    assert los_probability(90.0, "urban") > 0.999
    assert los_probability(0.0, "highrise") < los_probability(0.0, "suburban")
    # denser environments see less LoS at the same elevation
    assert (
        los_probability(30.0, "highrise")
        < los_probability(30.0, "dense-urban")
        < los_probability(30.0, "urban")
    )
    assert air_to_ground_env("Dense_Urban") is AIR_TO_GROUND_ENVIRONMENTS["dense-urban"]
    with pytest.raises(ValueError):
        los_probability(10.0, "moon")


def test_air_to_ground_path_loss():
    d = np.array([200.0, 500.0, 1000.0])
    env = AIR_TO_GROUND_ENVIRONMENTS["urban"]
    fs = friis(d, F24)
    mean = airToGround(d, F24, elevation_deg=30.0)
    p = los_probability(30.0, "urban")
    np.testing.assert_allclose(mean, fs + p * env.eta_los_db + (1 - p) * env.eta_nlos_db)
    np.testing.assert_allclose(airToGround(d, F24, elevation_deg=30.0, los=True), fs + env.eta_los_db)
    np.testing.assert_allclose(airToGround(d, F24, elevation_deg=30.0, los=[False] * 3), fs + env.eta_nlos_db)
    # mean loss falls as the UAV climbs (same distance, higher elevation)
    assert np.all(np.diff(airToGround(500.0, F24, elevation_deg=np.array([5.0, 20.0, 45.0, 80.0]))) < 0)
    np.testing.assert_allclose(
        airToGround(d, F24, height_m=100.0), airToGround(d, F24, elevation_deg=np.degrees(np.arcsin(100 / d)))
    )
    with pytest.raises(ValueError):
        airToGround(d, F24)


def test_dispatch_registry():
    d = np.array([[5.0, 50.0], [500.0, 5000.0]])
    assert np.array_equal(path_loss_db("friis", d, F24), friis(d, F24))
    assert np.array_equal(path_loss_db("logDistance", d, F24, exp=3.5), logDistance(d, F24, exp=3.5))
    assert np.array_equal(path_loss_db("ITU", d, F24), ITU(d, F24))
    assert path_loss_db("airToGround", d, F24, elevation_deg=45.0).shape == (2, 2)
    assert "exp" in model_parameters("logDistance")
    with pytest.raises(ValueError, match="unknown propagation model"):
        path_loss_db("okumura", d, F24)
    with pytest.raises(ValueError, match="does not take"):
        path_loss_db("friis", d, F24, exp=3.0)
    with pytest.raises(ValueError):
        friis(d, -1.0)


def test_propagation_config():
    cfg = PropagationConfig(model="ITU", n_floors=1, floor_loss_db=10.0)
    assert path_loss_db(cfg.model, 10.0, F24, **cfg.model_params()) == pytest.approx(ITU(10.0, F24) + 10.0)
    assert PropagationConfig().wall_loss_db == pytest.approx(10.0)
    for bad in (
        {"model": "young"},
        {"exp": 0.0},
        {"system_loss": 0.5},
        {"model": "airToGround", "environment": "x"},
    ):
        with pytest.raises(ValueError):
            PropagationConfig(**bad)


def test_coverage_radius_generic_models():
    # Friis closed form and a bisection model agree with the definition RSSI(range) = noise
    r = coverage_radius_m("friis", 14, 5, 5, -91, F24)
    assert 24 - friis(r, F24) == pytest.approx(-91.0, abs=1e-6)
    r_itu = coverage_radius_m("ITU", 14, 5, 5, -91, F24)
    assert 24 - ITU(r_itu * 0.999, F24) >= -91.0 > 24 - ITU(r_itu * 1.001, F24)
    r_tr = coverage_radius_m("twoRayGround", 20, 2, 2, -91, F24, h_tx_m=30.0, h_rx_m=1.5)
    assert 24 - twoRayGround(r_tr, F24, h_tx_m=30.0, h_rx_m=1.5) == pytest.approx(-91.0, abs=1e-6)
    assert coverage_radius_m("logDistance", -100, 0, 0, -91, F24) == 0.0
