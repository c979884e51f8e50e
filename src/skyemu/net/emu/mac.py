"""The emulated medium's MAC: :class:`MacTiming`, a thin adapter over :mod:`skyemu.net.mac`.

Every duration and the exchange draw come from :mod:`skyemu.net.mac` (the only MAC model; the simulated
network uses the same functions): frame airtime with the PHY's preamble and signal extension, the ACK at
the control-response rate, ``DIFS + DATA + SIFS + ACK`` for a success and ``DIFS + DATA + ACK timeout``
for a failure, a backoff ``U{0..CW_k}`` before every attempt with the window doubling after each failure
(``backoff="random"``; ``"mean"`` = ``CW·slot/2``, ``"none"`` = no backoff). ``retry_limit`` is the
maximum number of transmission *attempts* (the scenario's ``mac.retryLimit``), as in the simulated mode.
:meth:`MacTiming.ideal` is the one exception: no MAC at all (airtime ``8·len / rate``) for ideal links.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

from skyemu.net import mac
from skyemu.net.per import rates_mbit_s


@functools.lru_cache(maxsize=8)
def _rates(mode: str) -> frozenset[float]:
    return frozenset(float(r) for r in rates_mbit_s(mode))


@functools.lru_cache(maxsize=4096)
def _frame_us(mode: str, freq_hz: float | None, nbytes: int, rate_mbit_s: float) -> float:
    """:func:`skyemu.net.mac.frame_airtime_s` in µs, memoised: the medium asks for it for every queued frame
    (NumPy's scalar path costs ~0.2 ms a call, more than a 54 Mbit/s frame's airtime)."""
    return float(mac.frame_airtime_s(nbytes, rate_mbit_s, mode, freq_hz=freq_hz)) * 1e6


@dataclass(frozen=True)
class MacTiming:
    """The medium's MAC: 802.11 ``mode`` (b, a, g, n) on ``freq_hz`` (None: 2.4 GHz for n), at most
    ``retry_limit`` attempts per unicast frame, ``backoff`` rule; ``ideal_links``: no MAC overhead. A rate
    that is not one of the mode's (e.g. the 1000 Mbit/s wired backhaul between base stations) is a wire:
    ``8·len / rate``, no MAC."""

    mode: str = "g"
    freq_hz: float | None = None
    retry_limit: int = mac.DEFAULT_RETRY_LIMIT
    backoff: str = "random"
    ideal_links: bool = False

    def __post_init__(self) -> None:
        if self.retry_limit < 1:
            raise ValueError(f"retry_limit is the number of attempts, >= 1 (got {self.retry_limit})")
        if self.backoff not in ("random", "mean", "none"):
            raise ValueError(f"backoff must be 'random', 'mean' or 'none', got {self.backoff!r}")
        if not self.ideal_links:
            mac.phy_timing(self.mode, self.freq_hz)  # validates the mode

    @classmethod
    def for_mode(
        cls,
        mode: str = "g",
        freq_hz: float | None = None,
        *,
        retry_limit: int = mac.DEFAULT_RETRY_LIMIT,
        backoff: str = "random",
    ) -> MacTiming:
        """The timing of 802.11 ``mode`` on ``freq_hz``."""
        return cls(mode, freq_hz, retry_limit, backoff)

    @classmethod
    def ideal(cls, retry_limit: int = mac.DEFAULT_RETRY_LIMIT) -> MacTiming:
        """No MAC overhead at all: airtime = ``8·len / rate``, no backoff (for an ideal channel)."""
        return cls("g", None, retry_limit, "none", ideal_links=True)

    # ---- timing (µs) ------------------------------------------------------------------------------
    @functools.cached_property
    def lowest_rate_mbit_s(self) -> float:
        """The mode's lowest rate (unreachable links and broadcasts nobody hears take airtime at it)."""
        return float(rates_mbit_s(self.mode).min())

    @functools.cached_property
    def difs_us(self) -> float:
        """DIFS, µs (0 when ideal)."""
        return 0.0 if self.ideal_links else mac.phy_timing(self.mode, self.freq_hz).difs_s * 1e6

    @functools.cached_property
    def sifs_us(self) -> float:
        """SIFS, µs (0 when ideal)."""
        return 0.0 if self.ideal_links else mac.phy_timing(self.mode, self.freq_hz).sifs_s * 1e6

    @functools.cached_property
    def ack_us(self) -> float:
        """SIFS + the ACK answering a frame at the mode's lowest rate, µs (an upper bound: faster data is
        acknowledged at least as fast); 0 when ideal."""
        if self.ideal_links:
            return 0.0
        ack = float(mac.ack_airtime_s(self.lowest_rate_mbit_s, self.mode, freq_hz=self.freq_hz))
        return self.sifs_us + ack * 1e6

    @functools.cached_property
    def cw_min(self) -> int:
        """Minimum contention window, slots."""
        return 0 if self.ideal_links else mac.phy_timing(self.mode, self.freq_hz).cw_min

    @functools.cached_property
    def ack_rate_mbit_s(self) -> float:
        """Rate at which a frame to an unreachable node still occupies the channel (the mode's lowest)."""
        return self.lowest_rate_mbit_s

    @functools.cached_property
    def slot_us(self) -> float:
        """Slot time, µs (0 when ideal)."""
        return 0.0 if self.ideal_links else mac.phy_timing(self.mode, self.freq_hz).slot_s * 1e6

    def _wire(self, rate_mbit_s: float) -> bool:
        return self.ideal_links or float(rate_mbit_s) not in _rates(self.mode)

    def duration_us(self, nbytes: int, rate_mbit_s: float) -> float:
        """PHY duration (µs) of a ``nbytes``-byte frame at ``rate_mbit_s`` (preamble, data, signal ext.)."""
        if self._wire(rate_mbit_s):
            return 8.0 * nbytes / rate_mbit_s
        return _frame_us(self.mode, self.freq_hz, int(nbytes), float(rate_mbit_s))

    def attempt_us(self, nbytes: int, rate_mbit_s: float, broadcast: bool = False) -> tuple[float, float]:
        """(success, failure) time of one attempt without backoff, µs."""
        if self._wire(rate_mbit_s):
            d = 8.0 * nbytes / rate_mbit_s
            return d, d
        ok, fail = mac.attempt_times_s(self.mode, nbytes, float(rate_mbit_s), broadcast, self.freq_hz)
        return ok * 1e6, fail * 1e6

    # ---- draws ------------------------------------------------------------------------------------
    def unicast(
        self,
        nbytes: int,
        rate_mbit_s: float,
        per: float,
        reachable: bool,
        uniform: Callable[[], float],
        starts_us: list[float] | None = None,
    ) -> tuple[bool, int, float]:
        """Transmit one unicast frame (:func:`skyemu.net.mac.draw_exchange`; ``reachable`` False ⇒ every
        attempt fails). Returns ``(delivered, attempts, airtime_us)`` from access start to the end of the
        last ACK (or ACK timeout). ``starts_us`` (if given) receives the start of each attempt's DATA, µs
        after the access start (after its backoff and DIFS)."""
        p = per if reachable else 1.0
        if self._wire(rate_mbit_s):
            d = 8.0 * nbytes / rate_mbit_s
            if p <= 0.0 or (p < 1.0 and uniform() >= p):
                if starts_us is not None:
                    starts_us.append(0.0)
                return True, 1, d
            return self._ideal_fail(p, d, uniform, starts_us)
        ok_s, fail_s = mac.attempt_times_s(self.mode, nbytes, float(rate_mbit_s), False, self.freq_hz)
        cw, slot = mac.contention(self.mode, self.retry_limit, self.freq_hz)
        starts_s: list[float] | None = [] if starts_us is not None else None
        ok, delay_s, attempts = mac.draw_exchange(p, ok_s, fail_s, cw, slot, uniform, self.backoff, starts_s)
        if starts_us is not None and starts_s is not None:
            starts_us.extend(s * 1e6 + self.difs_us for s in starts_s)
        return ok, attempts, delay_s * 1e6

    def _ideal_fail(
        self, p: float, d: float, uniform: Callable[[], float], starts_us: list[float] | None = None
    ) -> tuple[bool, int, float]:
        if starts_us is not None:
            starts_us.append(0.0)
        for k in range(2, self.retry_limit + 1):
            if starts_us is not None:
                starts_us.append((k - 1) * d)
            if p < 1.0 and uniform() >= p:
                return True, k, k * d
        return False, self.retry_limit, self.retry_limit * d

    def broadcast_us(self, nbytes: int, rate_mbit_s: float, uniform: Callable[[], float]) -> float:
        """Airtime of one broadcast / multicast frame (no ACK, no retry), µs."""
        if self._wire(rate_mbit_s):
            return 8.0 * nbytes / rate_mbit_s
        ok_s, _ = mac.attempt_times_s(self.mode, nbytes, float(rate_mbit_s), True, self.freq_hz)
        cw, slot = mac.contention(self.mode, 1, self.freq_hz)
        return mac.draw_broadcast(ok_s, cw[0], slot, uniform, self.backoff) * 1e6


__all__ = ["MacTiming"]
