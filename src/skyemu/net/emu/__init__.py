"""Emulated-mode infrastructure: real Linux network stacks per node and a userspace wireless medium.

What lives here (root on Linux only; see ``DESIGN.md`` § Network, Emulated mode):

* :mod:`.manifest` — run identity (short hex run id carried by every created name), the crash-safe JSON
  manifest of everything a run creates, and the index of live runs in ``/run/skyemu``.
* :mod:`.cleanup` — ``cleanup(run_id=None)``: remove exactly what a run's manifest lists, or every indexed
  run whose owner process is gone.
* :mod:`.nodes` — one network namespace per node with a ``wlan0`` TAP (fd kept by the caller for the
  medium), addresses, optional routed uplink, ``exec_in_node``.
* :mod:`.cgroups` — optional per-node CPU / memory limits (cgroup v2, or v1 on hybrid hosts).
* :mod:`.links` — the link table pushed by the caller (NumPy ``(N, N)`` arrays in shared memory) and the
  per-link counters the medium publishes.
* :mod:`.mac` — 802.11-style airtime, retries and backoff (pure functions).
* :mod:`.medium` — the frame-by-frame medium that owns every TAP fd (thread or forked process).
* :mod:`.capture` — ``medium.pcap``: radiotap + 802.11 records of every copy or attempt, with outcomes;
* :mod:`.pcap` — the libpcap writer and reader (re-exported from :mod:`skyemu.net.pcap`).
* :mod:`.udp` — ``UdpTransport``: the application transport over real UDP sockets held inside the nodes.
* :mod:`.backend` — ``EmuBackend``: everything an emulated run needs (root check, run, fleet, medium driven
  by the channel, transport, scenario apps, real-time pacing, cleanup); the network extension's hook.

This subpackage imports only the standard library, NumPy, pyroute2 and (optionally) ``skyemu.net.channel``;
it never imports ``skyemu.sim``, ``skyemu.viewer`` or ``skyemu.cli``; :mod:`.backend` receives the simulation
at run time (typed under ``TYPE_CHECKING`` only) and raises :class:`skyemu.ext.errors.SetupError`.
"""

from __future__ import annotations

from skyemu.net.emu.cleanup import CleanupReport, cleanup
from skyemu.net.emu.links import LinkCounters, LinkTable
from skyemu.net.emu.mac import MacTiming
from skyemu.net.emu.manifest import INDEX_DIR, Manifest, Run, new_run_id
from skyemu.net.emu.medium import Medium, MediumConfig, MediumHandle
from skyemu.net.emu.nodes import Fleet, Node, NodeSpec, exec_in_node

__all__ = [
    "INDEX_DIR",
    "CleanupReport",
    "Fleet",
    "LinkCounters",
    "LinkTable",
    "MacTiming",
    "Manifest",
    "Medium",
    "MediumConfig",
    "MediumHandle",
    "Node",
    "NodeSpec",
    "Run",
    "cleanup",
    "exec_in_node",
    "new_run_id",
]
