"""The one libpcap writer / reader of skyemu, and the radiotap + 802.11 framing both network modes capture in.

* :class:`PcapWriter` / :func:`read_pcap`: classic little-endian libpcap, microsecond timestamps, any link
  type (``LINKTYPE_ETHERNET`` 1 or ``LINKTYPE_IEEE802_11_RADIOTAP`` 127).
* :func:`radiotap`: the 16-byte radiotap header of one received copy — Flags (``F_BADFCS`` marks a copy
  that was not received), Rate (500 kbit/s units), Channel (frequency MHz and band/modulation flags), dBm
  Antenna Signal and dBm Antenna Noise.
* :func:`dot11_header` / :func:`ethernet_to_dot11`: an 802.11 data frame header (To DS / From DS, Retry,
  sequence number), and an Ethernet frame re-framed as 802.11 data + LLC/SNAP (the emulated medium's TAP
  frames).
* :class:`SimPcap`: ``network.pcap`` of a simulated-mode run (below). The emulated mode's ``medium.pcap``
  is written by :class:`skyemu.net.emu.capture.AirCapture` with the same functions.

``network.pcap`` of a simulated run holds the frames the simulated radio delivered, as Wireshark, tshark and
Scapy read a Mininet-WiFi monitor capture. Each record is one frame as its receiver heard it:

* radiotap with the receiver's RSSI on that link when the frame was sent, rounded to 1 dB (the same link
  table the run records in ``network.parquet``) and the receiver's noise floor;
* an 802.11 data frame header (To DS from a vehicle to its base station, From DS the other way, neither
  between vehicles ad hoc), addresses ``02:00:00:00:HH:LL`` from the node index, sequence numbers per
  transmitter, no FCS;
* LLC/SNAP, IPv4 (``10.0.HH.LL`` from the node index + 1) and UDP (source and destination port = the
  application port) around the application payload (:func:`skyemu.net.transport.encode`).

Timestamps are simulation time (s since the start of the run, i.e. the capture starts at 1970-01-01 00:00:00
UTC + t), so ``frame.time_relative`` is the run's ``t``. Frames lost on the air are not in the file (no
receiver heard them); ``network_messages.parquet`` has every message and why it was lost.
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from skyemu.net.transport import BROADCAST, encode

LINKTYPE_ETHERNET = 1
LINKTYPE_IEEE802_11_RADIOTAP = 127
PCAP_MAGIC = 0xA1B2C3D4
_GLOBAL = struct.Struct("<IHHiIII")
_RECORD = struct.Struct("<IIII")

# radiotap: version, pad, length, present; then Flags u8, Rate u8, Channel (u16 MHz, u16 flags), signal s8,
# noise s8 (each field at its natural alignment: 8, 9, 10, 14, 15)
RT_PRESENT = (1 << 1) | (1 << 2) | (1 << 3) | (1 << 5) | (1 << 6)
_RADIOTAP = struct.Struct("<BBHIBBHHbb")
CH_CCK, CH_OFDM, CH_2GHZ, CH_5GHZ = 0x0020, 0x0040, 0x0080, 0x0100
F_BADFCS = 0x40  #: radiotap Flags: "frame failed FCS check" (Wireshark ``radiotap.flags.badfcs``)
FC_TO_DS, FC_FROM_DS, FC_RETRY = 0x01, 0x02, 0x08  #: 802.11 frame-control flags
LLC_SNAP = bytes([0xAA, 0xAA, 0x03, 0, 0, 0])
LLC_SNAP_IPV4 = LLC_SNAP + b"\x08\x00"
IBSS_BSSID = b"\x02\x00\x00\x00\xff\xff"  #: BSSID of the ad hoc network (no station in the path)
DSSS_RATES = (1.0, 2.0, 5.5, 11.0)


class PcapWriter:
    """Append frames with their timestamps to a classic pcap file of link type ``linktype`` (buffered;
    call :meth:`close`)."""

    def __init__(self, path: str | Path, snaplen: int = 65535, linktype: int = LINKTYPE_ETHERNET) -> None:
        self.snaplen = snaplen
        self.linktype = linktype
        self._f: BinaryIO = open(path, "wb")  # noqa: SIM115 - closed in close()
        self._f.write(_GLOBAL.pack(PCAP_MAGIC, 2, 4, 0, 0, snaplen, linktype))
        self.frames = 0

    def write(self, t_s: float, frame: bytes) -> None:
        """Append ``frame`` stamped ``t_s`` (seconds since the epoch, or of the run for simulation time)."""
        sec = int(t_s)
        usec = round((t_s - sec) * 1e6)
        if usec >= 1_000_000:
            sec, usec = sec + 1, usec - 1_000_000
        data = frame[: self.snaplen]
        self._f.write(_RECORD.pack(sec, usec, len(data), len(frame)))
        self._f.write(data)
        self.frames += 1

    def flush(self) -> None:
        """Flush buffered records to the file."""
        self._f.flush()

    def close(self) -> None:
        """Flush and close."""
        if not self._f.closed:
            self._f.close()


def read_pcap(path: str | Path) -> tuple[int, list[tuple[float, bytes]]]:
    """Parse a file written by :class:`PcapWriter`: ``(linktype, [(timestamp_s, frame), ...])``."""
    with open(path, "rb") as f:
        data = f.read()
    magic, _vmaj, _vmin, _tz, _sig, _snap, linktype = _GLOBAL.unpack_from(data, 0)
    if magic != PCAP_MAGIC:
        raise ValueError("not a little-endian microsecond pcap file")
    out = []
    off = _GLOBAL.size
    while off + _RECORD.size <= len(data):
        sec, usec, incl, _orig = _RECORD.unpack_from(data, off)
        off += _RECORD.size
        out.append((sec + usec * 1e-6, data[off : off + incl]))
        off += incl
    return linktype, out


def is_ofdm(mode: str, rate_mbit_s: float) -> bool:
    """True if a frame at ``rate_mbit_s`` in 802.11 ``mode`` uses OFDM (not the DSSS/CCK rates)."""
    return mode in ("a", "g", "n") and float(rate_mbit_s) not in DSSS_RATES


def radiotap(
    rate_mbit_s: float, freq_mhz: int, ofdm: bool, signal_dbm: float, noise_dbm: float, flags: int = 0
) -> bytes:
    """The 16-byte radiotap header of one received copy (``flags``: radiotap Flags, e.g. ``F_BADFCS``)."""
    band = CH_5GHZ if freq_mhz >= 4000 else CH_2GHZ
    chan = band | (CH_OFDM if ofdm else CH_CCK)
    rate = int(min(255, max(1, round(rate_mbit_s * 2))))
    sig = int(np.clip(round(signal_dbm), -128, 127))
    noise = int(np.clip(round(noise_dbm), -128, 127))
    return _RADIOTAP.pack(0, 0, _RADIOTAP.size, RT_PRESENT, flags, rate, freq_mhz, chan, sig, noise)


def dot11_header(fc_flags: int, a1: bytes, a2: bytes, a3: bytes, seq: int) -> bytes:
    """24-byte 802.11 data frame header: frame control (type data) with ``fc_flags``, addresses 1–3,
    sequence number ``seq`` (12 bits, fragment 0)."""
    return struct.pack("<BBH", 0x08, fc_flags, 0) + a1 + a2 + a3 + struct.pack("<H", (seq & 0xFFF) << 4)


def mac_of(node: int) -> bytes:
    """Locally administered unicast MAC of node index ``node`` (``02:00:00:00:HH:LL``; broadcast for -1)."""
    if node == BROADCAST:
        return b"\xff" * 6
    return bytes([0x02, 0, 0, 0, (node >> 8) & 0xFF, node & 0xFF])


def ip_of(node: int) -> bytes:
    """IPv4 address of node index ``node``: 10.0.HH.LL of node + 1 (255.255.255.255 for broadcast)."""
    if node == BROADCAST:
        return b"\xff" * 4
    k = node + 1
    return bytes([10, 0, (k >> 8) & 0xFF, k & 0xFF])


def _checksum(b: bytes) -> int:
    if len(b) % 2:
        b += b"\0"
    s = sum(struct.unpack(f"!{len(b) // 2}H", b))
    s = (s >> 16) + (s & 0xFFFF)
    s += s >> 16
    return ~s & 0xFFFF


def udp_ipv4(src: int, dst: int, port: int, payload: bytes, ident: int) -> bytes:
    """IPv4 + UDP datagram from node ``src`` to ``dst`` (ports = ``port``; UDP checksum 0: optional in v4)."""
    udp = struct.pack("!HHHH", port, port, 8 + len(payload), 0) + payload
    head = struct.pack("!BBHHHBBH4s4s", 0x45, 0, 20 + len(udp), ident & 0xFFFF, 0x4000, 64, 17, 0,
                       ip_of(src), ip_of(dst))  # fmt: skip
    head = head[:10] + struct.pack("!H", _checksum(head)) + head[12:]
    return head + udp


def ds_flags(to_station: bool, from_station: bool) -> int:
    """Frame-control DS bits of a frame from a vehicle to a station (To DS) or the other way (From DS)."""
    return (FC_TO_DS if to_station else 0) | (FC_FROM_DS if from_station else 0)


def dot11_data(tx: int, rx: int, n_vehicles: int, seq: int) -> bytes:
    """802.11 data frame header (24 bytes) of a frame from node ``tx`` to ``rx`` (stations index ≥ N)."""
    to_ds = tx < n_vehicles <= rx if rx != BROADCAST else False
    from_ds = tx >= n_vehicles and (rx == BROADCAST or rx < n_vehicles)
    a_rx, a_tx = mac_of(rx), mac_of(tx)
    bssid = a_rx if to_ds else (a_tx if from_ds else IBSS_BSSID)
    return dot11_header(ds_flags(to_ds, from_ds), a_rx, a_tx, bssid, seq)


def ethernet_to_dot11(frame: bytes, fc_flags: int, seq: int) -> bytes:
    """An Ethernet II frame (dst, src, EtherType, payload) as an 802.11 data frame + LLC/SNAP.

    Addresses as 802.11 puts them: To DS (to a station) ``(BSSID = receiver, SA, DA)``, From DS ``(DA,
    BSSID = transmitter, SA)``, neither (ad hoc) ``(DA, SA, IBSS BSSID)``. On a one-hop medium the
    transmitter is the Ethernet source and the receiver its destination."""
    da, sa = frame[:6], frame[6:12]
    if fc_flags & FC_TO_DS:
        a1, a2, a3 = da, sa, da
    elif fc_flags & FC_FROM_DS:
        a1, a2, a3 = da, sa, sa
    else:
        a1, a2, a3 = da, sa, IBSS_BSSID
    return dot11_header(fc_flags, a1, a2, a3, seq) + LLC_SNAP + frame[12:]


class SimPcap:
    """Writes the frames a :class:`~skyemu.net.simnet.network.SimNetwork` delivers over the air.

    Args:
        path: output file; net: the network (names, radios, the 802.11 mode).

    Install with ``net.tap = pcap.frame``; call :meth:`close` at the end.
    """

    def __init__(self, path: str | Path, net: Any) -> None:
        self.net = net
        self._w = PcapWriter(path, linktype=LINKTYPE_IEEE802_11_RADIOTAP)
        self._seq: dict[int, int] = {}
        radio = net.radio_all
        self.freq_mhz = np.rint(np.asarray(radio.freq_hz, dtype=float) / 1e6).astype(int)
        self.noise = np.asarray(radio.noise_dbm, dtype=float)
        self.mode = net.mode

    @property
    def frames(self) -> int:
        """Records written so far."""
        return self._w.frames

    def frame(
        self, t: float, tx: int, rx: int, msg: Any, rate_mbit_s: float, snr_db: float, broadcast: bool = False
    ) -> None:
        """Record the frame of message ``msg`` heard by node ``rx`` from ``tx`` at simulation time ``t``.

        ``snr_db``: SNR of the link when it was sent; signal = SNR + the receiver's noise floor (dBm).
        """
        seq = self._seq.get(tx, 0)
        self._seq[tx] = seq + 1
        signal = snr_db + float(self.noise[rx])
        body = udp_ipv4(
            msg.src, msg.dst if msg.dst >= 0 else BROADCAST, msg.port, encode(msg.payload), msg.mid
        )
        data = (
            radiotap(
                rate_mbit_s,
                int(self.freq_mhz[rx]),
                is_ofdm(self.mode, rate_mbit_s),
                signal,
                float(self.noise[rx]),
            )
            + dot11_data(tx, BROADCAST if broadcast else rx, self.net.n_vehicles, seq)
            + LLC_SNAP_IPV4
            + body
        )
        self._w.write(t, data)

    def flush(self) -> None:
        """Flush buffered records to the file."""
        self._w.flush()

    def close(self) -> None:
        """Flush and close."""
        self._w.close()
