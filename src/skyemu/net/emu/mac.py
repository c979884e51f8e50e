"""802.11-style channel access: frame airtime, unicast retries with backoff, broadcast without retries.

Durations follow the OFDM formula used by wmediumd (``reference/channel-models.md`` §4.5):
``preamble + symbol · ceil((service_tail_bits + 8·len) / (rate · symbol))`` µs. Differences from wmediumd
(its defects, §9): the backoff is drawn ``U{0..CW}·slot`` before *every* attempt (``backoff="random"``,
the 802.11 rule; ``"mean"`` = ``CW·slot/2``, ``"none"`` = no backoff), and ``SIFS + ACK`` (or the equally
long ACK timeout) is charged after every unicast attempt, successful or not.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class MacTiming:
    """MAC/PHY timing (µs, bits, Mbit/s). Defaults: 802.11a/g OFDM, best-effort access category.

    ``retry_limit`` is the number of *re*-transmissions after the first attempt (so at most
    ``retry_limit + 1`` attempts); ``symbol_us = 0`` means a continuous airtime ``bits / rate``."""

    slot_us: float = 9.0
    sifs_us: float = 16.0
    difs_us: float = 34.0
    preamble_us: float = 20.0
    symbol_us: float = 4.0
    service_tail_bits: int = 22
    ack_bytes: int = 14
    ack_rate_mbit_s: float = 6.0
    cw_min: int = 15
    cw_max: int = 1023
    retry_limit: int = 7
    backoff: str = "random"

    @classmethod
    def for_mode(
        cls, mode: str = "g", freq_hz: float | None = None, *, retry_limit: int = 7, backoff: str = "random"
    ) -> MacTiming:
        """The timing of 802.11 ``mode`` from the channel library's PHY constants
        (:func:`skyemu.net.mac.phy_timing`), so the emulated medium and the simulated network agree: slot,
        SIFS (plus 802.11g's signal extension), DIFS, contention window; OFDM 20 µs preamble and 4 µs symbols,
        ACK at 6 Mbit/s — or DSSS (802.11b): 192 µs long preamble, continuous bits, ACK at 1 Mbit/s."""
        from skyemu.net.mac import phy_timing

        ph = phy_timing(mode, freq_hz)
        dsss = mode == "b"

        def us(seconds: float) -> float:
            return round(seconds * 1e6, 6)

        return cls(
            slot_us=us(ph.slot_s),
            sifs_us=us(ph.sifs_s + ph.signal_ext_s),
            difs_us=us(ph.difs_s + ph.signal_ext_s),
            preamble_us=192.0 if dsss else 20.0,
            symbol_us=0.0 if dsss else 4.0,
            service_tail_bits=0 if dsss else 22,
            ack_rate_mbit_s=1.0 if dsss else 6.0,
            cw_min=ph.cw_min,
            cw_max=ph.cw_max,
            retry_limit=retry_limit,
            backoff=backoff,
        )

    @classmethod
    def ideal(cls, retry_limit: int = 7) -> MacTiming:
        """No MAC overhead at all: airtime = ``8·len / rate`` (for an ideal channel)."""
        return cls(
            slot_us=0.0,
            sifs_us=0.0,
            difs_us=0.0,
            preamble_us=0.0,
            symbol_us=0.0,
            service_tail_bits=0,
            ack_bytes=0,
            retry_limit=retry_limit,
            backoff="none",
        )

    def duration_us(self, nbytes: int, rate_mbit_s: float) -> float:
        """PHY duration of a ``nbytes``-byte frame at ``rate_mbit_s``."""
        bits = self.service_tail_bits + 8 * nbytes
        if self.symbol_us > 0:
            return self.preamble_us + self.symbol_us * math.ceil(bits / (rate_mbit_s * self.symbol_us))
        return self.preamble_us + bits / rate_mbit_s

    @property
    def ack_us(self) -> float:
        """``SIFS`` + ACK duration at the control rate (0 if ``ack_bytes`` is 0)."""
        if self.ack_bytes <= 0:
            return self.sifs_us
        return self.sifs_us + self.duration_us(self.ack_bytes, self.ack_rate_mbit_s)

    def backoff_us(self, cw: int, uniform: Callable[[], float]) -> float:
        """One backoff for contention window ``cw``."""
        if self.slot_us <= 0 or self.backoff == "none":
            return 0.0
        if self.backoff == "mean":
            return cw * self.slot_us / 2
        return int(uniform() * (cw + 1)) * self.slot_us

    def unicast(
        self, nbytes: int, rate_mbit_s: float, per: float, reachable: bool, uniform: Callable[[], float]
    ) -> tuple[bool, int, float]:
        """Transmit one unicast frame: one PER draw per attempt, up to ``retry_limit`` retries with
        binary-exponential backoff. Returns ``(delivered, attempts, airtime_us)``; ``airtime_us`` is the
        channel time from access start to the end of the last ACK (or ACK timeout)."""
        dur = self.duration_us(nbytes, rate_mbit_s)
        ack = self.ack_us
        cw = self.cw_min
        air = 0.0
        for attempt in range(1, self.retry_limit + 2):
            air += self.difs_us + self.backoff_us(cw, uniform) + dur + ack
            if reachable and (per <= 0.0 or (per < 1.0 and uniform() >= per)):
                return True, attempt, air
            cw = min(2 * cw + 1, self.cw_max)
        return False, self.retry_limit + 1, air

    def broadcast_us(self, nbytes: int, rate_mbit_s: float, uniform: Callable[[], float]) -> float:
        """Airtime of one broadcast / multicast frame (no ACK, no retry)."""
        return self.difs_us + self.backoff_us(self.cw_min, uniform) + self.duration_us(nbytes, rate_mbit_s)
