"""Both network modes share one MAC model: frame, ACK and exchange airtime and the attempt limit are the
same in the simulated network and in the emulated medium's timing, for every 802.11 mode (no root)."""

from __future__ import annotations

import numpy as np
import pytest

from skyemu.net import mac
from skyemu.net.channel import Radio
from skyemu.net.emu.mac import MacTiming
from skyemu.net.per import rates_mbit_s
from skyemu.net.simnet.network import NetParams, SimNetwork

MODES = [("b", None), ("a", 5.18e9), ("g", None), ("n", None)]


@pytest.mark.parametrize(("mode", "freq"), MODES)
def test_frame_ack_and_exchange_airtime_are_identical(mode, freq):
    emu = MacTiming.for_mode(mode, freq, backoff="none")
    for rate in rates_mbit_s(mode):
        rate = float(rate)
        for nbytes in (64, 300, 1500):
            data = float(mac.frame_airtime_s(nbytes, rate, mode, freq_hz=freq)) * 1e6
            assert emu.duration_us(nbytes, rate) == pytest.approx(data, abs=1e-9)
            exchange = float(mac.exchange_airtime_s(nbytes, rate, mode, freq_hz=freq)) * 1e6
            ok, attempts, air = emu.unicast(nbytes, rate, 0.0, True, lambda: 0.5)
            assert (ok, attempts) == (True, 1) and air == pytest.approx(exchange, abs=1e-9)
            ack = float(mac.ack_airtime_s(rate, mode, freq_hz=freq)) * 1e6
            t = mac.phy_timing(mode, freq)
            assert air == pytest.approx((t.difs_s + t.sifs_s) * 1e6 + data + ack, abs=1e-9)


@pytest.mark.parametrize(("mode", "freq"), MODES)
@pytest.mark.parametrize("limit", [1, 4, 7])
def test_retry_limit_is_the_number_of_attempts_in_both_modes(mode, freq, limit):
    emu = MacTiming.for_mode(mode, freq, retry_limit=limit, backoff="none")
    ok, attempts, air_emu = emu.unicast(300, float(rates_mbit_s(mode)[0]), 1.0, True, lambda: 0.5)
    assert (ok, attempts) == (False, limit)
    radio = Radio(n=1, mode=mode)
    net = SimNetwork(["v"], ["bs"], np.array([[0.0, 0.0, 10.0]]), radio, Radio(n=1, mode=mode),
                     params=NetParams(retry_limit=limit, backoff="none"))  # fmt: skip
    ok_s, delay_s, att_s = net._draw_unicast(1.0, 300, float(rates_mbit_s(mode)[0]))
    assert (ok_s, att_s) == (False, limit)
    if freq is None:  # the simulated network's cells use the mode's default band
        assert delay_s * 1e6 == pytest.approx(air_emu, abs=1e-9)


@pytest.mark.parametrize(("mode", "freq"), MODES)
def test_the_exchange_draw_is_the_same_function(mode, freq):
    """Fed the same uniforms, both modes draw the same exchange (delivery, attempts, airtime, backoff)."""
    rate = float(rates_mbit_s(mode)[-1])
    emu = MacTiming.for_mode(mode, None, retry_limit=7)
    net = SimNetwork(["v"], ["bs"], np.array([[0.0, 0.0, 10.0]]), Radio(n=1, mode=mode),
                     Radio(n=1, mode=mode), params=NetParams(retry_limit=7))  # fmt: skip
    u = np.random.default_rng(3).random(20000).tolist()
    it_e, it_s = iter(u), iter(u)
    net.uniform = lambda: next(it_s)
    for _ in range(500):
        ok_e, att_e, air_e = emu.unicast(512, rate, 0.4, True, lambda: next(it_e))
        ok_s, delay_s, att_s = net._draw_unicast(0.4, 512, rate)
        assert (ok_e, att_e) == (ok_s, att_s)
        assert air_e == pytest.approx(delay_s * 1e6, abs=1e-6)
