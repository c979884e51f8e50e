"""Minimal libpcap writer (classic format, microsecond timestamps, ``LINKTYPE_ETHERNET``)."""

from __future__ import annotations

import struct
from typing import BinaryIO

PCAP_MAGIC = 0xA1B2C3D4
LINKTYPE_ETHERNET = 1
_GLOBAL = struct.Struct("<IHHiIII")
_RECORD = struct.Struct("<IIII")


class PcapWriter:
    """Append Ethernet frames with wall-clock timestamps to a pcap file (buffered; call :meth:`close`)."""

    def __init__(self, path: str, snaplen: int = 65535) -> None:
        self.snaplen = snaplen
        self._f: BinaryIO = open(path, "wb")  # noqa: SIM115 - closed in close()
        self._f.write(_GLOBAL.pack(PCAP_MAGIC, 2, 4, 0, 0, snaplen, LINKTYPE_ETHERNET))
        self.frames = 0

    def write(self, t_unix_s: float, frame: bytes) -> None:
        """Append ``frame`` stamped ``t_unix_s`` (seconds since the epoch)."""
        sec = int(t_unix_s)
        usec = int((t_unix_s - sec) * 1e6)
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


def read_pcap(path: str) -> tuple[int, list[tuple[float, bytes]]]:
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
