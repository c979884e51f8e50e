"""``medium.pcap`` of an emulated run: what the medium put on the air, as a monitor-mode capture.

Link type ``LINKTYPE_IEEE802_11_RADIOTAP`` (127), the same framing as the simulated mode's
``network.pcap`` (:mod:`skyemu.net.pcap`), so Wireshark, tshark and Scapy read both alike. One record per
copy a receiver got (or, with ``attempts``, was meant to get):

* radiotap: dBm Antenna Signal = the link table's ``rssi_dbm[src, dst]`` when the attempt started (the
  channel's received power, rounded to 1 dB), dBm Antenna Noise = the receiver's noise floor, Rate = the
  PHY rate of the attempt (unicast: the link's rate; broadcast: the broadcast rate), Channel = the
  stations' frequency, Flags ``0x40`` (bad FCS) on every copy that was **not** received;
* an 802.11 data header built from the TAP's Ethernet frame (To DS from a vehicle to a base station, From
  DS the other way, neither between vehicles), the Retry bit on every attempt after a frame's first, one
  sequence number per frame and transmitter (kept across its retries);
* LLC/SNAP and the Ethernet payload (IP, ARP, …) unchanged.

Unicast frames have one record per attempt at their destination; broadcast / multicast frames one record
per node that senses the sender (``cca``). Station ↔ station frames go over the wired backhaul and are not
on the air (not recorded). Timestamps: wall clock (UTC) of the start of the attempt's DATA (after DIFS and
backoff); records are written in time order.

With ``attempts`` a sidecar ``medium_attempts.csv`` has one row per record, in the same order (row *k* is
pcap frame *k*): ``frame, time_unix_s, src, dst, attempt, outcome, rssi_dbm, rate_mbit_s``. ``outcome``:

* ``delivered`` — received (written to ``dst``'s TAP);
* ``per`` — lost to the channel's packet error rate on this attempt (the MAC retries if attempts are left);
* ``unreachable`` — no rate reaches ``dst`` (out of range, or vehicle ↔ vehicle without ``adhoc``);
* ``collision`` — decodable alone but lost to an overlapping (hidden) transmission at ``dst``, or ``dst``
  was itself transmitting; a collided unicast frame goes back to its sender's queue (a later attempt).

Without ``attempts`` only ``delivered`` copies are written (no sidecar): what a receiver's ``tcpdump`` sees,
with the radio information added.
"""

from __future__ import annotations

import heapq
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TextIO

from skyemu.net.pcap import (
    F_BADFCS,
    FC_RETRY,
    LINKTYPE_IEEE802_11_RADIOTAP,
    PcapWriter,
    ds_flags,
    ethernet_to_dot11,
    is_ofdm,
    radiotap,
)

OUTCOMES = ("delivered", "per", "unreachable", "collision")
ATTEMPTS_CSV = "medium_attempts.csv"
_HOLD_S = 1.0  #: records are held this long (monotonic s) so that they leave in time order


@dataclass(frozen=True)
class CaptureSpec:
    """What ``medium.pcap`` needs to know about the nodes (all sequences in node-index order).

    Args:
        path: the pcap file; the sidecar (with ``attempts``) is ``medium_attempts.csv`` beside it.
        attempts: one record per attempt and receiver with its outcome (else delivered copies only).
        freq_mhz: channel centre frequency (MHz) written in radiotap.
        mode: 802.11 mode (b, a, g, n): OFDM or CCK channel flags.
        noise_dbm: per node, the receiver's noise floor (dBm); None: -91 dBm for all.
        stations: per node, True for base stations (802.11 DS bits); None: all ad hoc.
        names: node names for the sidecar (default: indices).
    """

    path: str
    attempts: bool = False
    freq_mhz: int = 2412
    mode: str = "g"
    noise_dbm: Sequence[float] | None = None
    stations: Sequence[bool] | None = None
    names: Sequence[str] | None = None


class AirCapture:
    """Writes ``medium.pcap`` (and ``medium_attempts.csv``) for the medium (see module docstring).

    The medium calls :meth:`copy` for every copy whose outcome is decided (monotonic time of the DATA
    start); :meth:`flush` writes what is older than one second, in time order; :meth:`close` the rest.
    """

    def __init__(self, spec: CaptureSpec, n: int) -> None:
        self.spec = spec
        self.n = n
        self._noise = list(spec.noise_dbm) if spec.noise_dbm is not None else [-91.0] * n
        self._bs = list(spec.stations) if spec.stations is not None else [False] * n
        self._names = list(spec.names) if spec.names is not None else [str(i) for i in range(n)]
        self._w = PcapWriter(spec.path, linktype=LINKTYPE_IEEE802_11_RADIOTAP)
        self._csv: TextIO | None = None
        if spec.attempts:
            import os

            side = os.path.join(os.path.dirname(spec.path) or ".", ATTEMPTS_CSV)
            self._csv = open(side, "w", encoding="utf-8", newline="")  # noqa: SIM115 - closed in close()
            self._csv.write("frame,time_unix_s,src,dst,attempt,outcome,rssi_dbm,rate_mbit_s\n")
        self._wall = time.time() - time.monotonic()
        self._held: list[tuple[float, int, bytes, str]] = []
        self._k = 0
        self.records = 0

    def copy(
        self,
        t: float,
        src: int,
        dst: int,
        frame: bytes,
        rate_mbit_s: float,
        rssi_dbm: float,
        attempt: int,
        seq: int,
        outcome: str,
    ) -> None:
        """One copy of the Ethernet ``frame`` from node ``src`` at receiver ``dst``: its ``attempt``
        (1-based) starting its DATA at monotonic ``t``, 802.11 sequence number ``seq``, ``outcome`` (one of
        :data:`OUTCOMES`)."""
        ok = outcome == "delivered"
        if not ok and not self.spec.attempts:
            return
        bs = self._bs
        multicast = bool(frame[0] & 1)
        fc = ds_flags(not bs[src] and bs[dst] and not multicast, bs[src] and not bs[dst])
        if attempt > 1:
            fc |= FC_RETRY
        rt = radiotap(rate_mbit_s, self.spec.freq_mhz, is_ofdm(self.spec.mode, rate_mbit_s), rssi_dbm,
                      self._noise[dst], 0 if ok else F_BADFCS)  # fmt: skip
        row = ""
        if self._csv is not None:
            row = (
                f"{t + self._wall:.6f},{self._names[src]},{self._names[dst]},{attempt},{outcome},"
                f"{rssi_dbm:.2f},{rate_mbit_s:g}\n"
            )
        self._k += 1
        heapq.heappush(self._held, (t, self._k, rt + ethernet_to_dot11(frame, fc, seq), row))

    def flush(self, now: float | None = None) -> None:
        """Write the held records older than one second before monotonic ``now`` (all if None)."""
        held, w, csv = self._held, self._w, self._csv
        limit = float("inf") if now is None else now - _HOLD_S
        while held and held[0][0] <= limit:
            t, _, data, row = heapq.heappop(held)
            w.write(t + self._wall, data)
            self.records += 1
            if csv is not None:
                csv.write(f"{self.records},{row}")
        w.flush()
        if csv is not None:
            csv.flush()

    def close(self) -> None:
        """Write everything held, then close the files."""
        self.flush(None)
        self._w.close()
        if self._csv is not None:
            self._csv.close()


__all__ = ["ATTEMPTS_CSV", "OUTCOMES", "AirCapture", "CaptureSpec"]
