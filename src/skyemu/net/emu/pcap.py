"""The libpcap writer and reader (:mod:`skyemu.net.pcap`, one module for both network modes), under the
name the emulated mode's code and tests have always imported."""

from __future__ import annotations

from skyemu.net.pcap import LINKTYPE_ETHERNET, LINKTYPE_IEEE802_11_RADIOTAP, PCAP_MAGIC, PcapWriter, read_pcap

__all__ = ["LINKTYPE_ETHERNET", "LINKTYPE_IEEE802_11_RADIOTAP", "PCAP_MAGIC", "PcapWriter", "read_pcap"]
