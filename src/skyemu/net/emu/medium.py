"""The wireless medium: owns every TAP fd and decides, frame by frame, who receives what and when.

Structure: a single event loop (:meth:`Medium.run`) in one thread — either a thread of the caller's
process or a forked child process (:meth:`Medium.start`, default ``"process"``, which keeps the
simulation's GIL out of the frame path). It ``epoll``s the non-blocking TAP fds, a ``timerfd``
(``CLOCK_MONOTONIC``, absolute, µs resolution) for the next event (a delivery or the channel becoming
free) and a stop pipe.

Queues and channel access (airtime fairness, as Linux mac80211's airtime scheduler with AQL):

* every frame read from node ``s``'s TAP joins ``s``'s own FIFO queue. The queue is bounded in
  **airtime**: a frame is tail-dropped (``dropped_queue``) when the estimated airtime of what ``s`` already
  has waiting or on the air plus this frame would exceed ``queue_airtime_us`` (and, as a guard, when ``s``
  holds ``queue_limit`` frames); an empty queue always takes one frame. The estimate is one attempt at the
  current link rate (``DIFS + mean backoff + frame + SIFS + ACK``);
* when the channel of a collision domain becomes free, the next transmitter is chosen among the nodes with
  a backlog by **deficit round robin over airtime**: the node at the head of the active list sends while
  its deficit is ≥ 0; each frame's real airtime (retries included) is charged to it; a node whose deficit
  is negative gets ``quantum_us`` more and goes to the back. A flooding node thus gets its share of the
  airtime and nobody waits for more than about one of its frames (plus one quantum);
* the outcome of a frame is drawn when its transmission **starts** (the link table at that moment):
  unicast to node ``d`` — up to ``retry_limit`` attempts (:meth:`MacTiming.unicast`, one PER draw per
  attempt; ``reachable[s, d]`` False ⇒ every attempt fails), written to ``d``'s TAP at
  ``tx end + delay_s[s, d]`` if an attempt succeeds; broadcast / multicast — one airtime at the broadcast
  rate, then every node ``j`` with ``cca[s, j]`` gets a copy unless its own PER draw fails (no retries);
* unicast to a MAC that is no node: counted (``unknown_dst``) and dropped at once;
* an ARP request for the IPv4 address of a node (``MediumConfig.ips``) takes the channel as one broadcast
  (same airtime, carrier sense and collisions) but is handed only to that node, if it hears the sender:
  every other node's kernel would drop it (Linux learns no neighbour from a request that does not ask for
  its own address). Writing each broadcast to every TAP is what limits an emulated fleet: 400 drones
  resolving the base station at once were 160 000 TAP writes, the replies came later than ARP's 1 s
  retransmission, the retries made more broadcasts, and the medium never caught up (100 % ping loss).
  Gratuitous ARP (target = sender) and requests for unknown addresses still reach every node that hears.

Transmissions start at ``max(channel free, frame arrival)`` in monotonic time (a frame's arrival is the
moment it was read from its TAP, not the loop's wake-up: a frame written while the loop was reading others
must not start its airtime before it existed), so the schedule does not drift when the loop wakes up
late. Deliveries wait in a heap keyed by (time, sequence); frames due within
``early_delivery_us`` are written at once. Randomness: one ``numpy.random.Generator`` seeded from
``MediumConfig.seed`` (uniforms drawn in blocks). The link table is re-read whenever its generation changes.
"""

from __future__ import annotations

import contextlib
import heapq
import math
import multiprocessing
import os
import select
import signal
import socket
import threading
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from skyemu.net.emu._libc import TimerFd, set_parent_death_signal
from skyemu.net.emu.capture import AirCapture, CaptureSpec
from skyemu.net.emu.links import LinkCounters, LinkTable
from skyemu.net.emu.mac import MacTiming
from skyemu.net.emu.procs import ProcIdentity
from skyemu.net.emu.tap import MAX_FRAME as _MAX_FRAME

_TX, _RX, _LOST, _DROPQ, _BYTES, _ATT, _COLL = range(7)
#: ARP header bytes 2-8 of a request for an IPv4 address (protocol 0x0800, address sizes 6 / 4, opcode 1)
_ARP_REQ_IPV4 = b"\x08\x00\x06\x04\x00\x01"


@dataclass(frozen=True)
class MediumConfig:
    """Medium settings.

    Args:
        timing: MAC timing (default 802.11a/g OFDM; :meth:`MacTiming.ideal` for no overhead).
        queue_limit: guard on each node's queue in frames (waiting + on the air; tail drop).
        queue_airtime_us: bound on each node's backlog in airtime, µs (tail drop beyond it). Linux keeps
            12 ms per station in the driver (AQL) plus a CoDel-managed queue (20 ms target) above it; 50 ms
            also rides out the scheduling stalls of a loaded host without idling the channel.
        quantum_us: airtime added to a node's deficit per round of the round robin, µs (mac80211: 256).
        domains: channel of each node (default: one for all): nodes on different channels never sense,
            hear or disturb each other.
        capture_db: SINR a receiver needs to decode a frame overlapped by another transmission (dB).
        noise_dbm: noise floor of the SINR test (dBm): one for all nodes or one per node (the receiver's).
        broadcast_rate_mbit_s: rate for broadcast airtime (default: the lowest ``rate_mbit_s`` from the
            sender to a node that hears it).
        seed: RNG seed.
        pcap_path: write every delivered copy (one record per receiver) to this pcap file (radiotap +
            802.11, :mod:`skyemu.net.emu.capture`), with default radio fields (use ``capture`` for the
            nodes' noise floors, base stations and every attempt).
        capture: the full capture settings (:class:`~skyemu.net.emu.capture.CaptureSpec`); overrides
            ``pcap_path``.
        ips: IPv4 address of each node (node order): an ARP request for one of them is delivered only to
            that node (see the module docstring); None: ARP requests reach every node that hears them.
        early_delivery_us: frames due this soon are written immediately.
        batch: frames read from one TAP per wake-up before serving the others.
        counters_flush_s: how often counters are published to :class:`LinkCounters`.
        rt_priority: ``SCHED_FIFO`` priority of a medium run as a process (0: normal scheduling). A
            loaded host then delays the medium's wake-ups (frame arrivals, deliveries) by microseconds
            instead of milliseconds; the kernel's RT throttling (95 % of a core by default) still bounds
            its CPU. Ignored without the privilege.
    """

    timing: MacTiming = field(default_factory=MacTiming)
    queue_limit: int = 100
    queue_airtime_us: float = 50000.0
    quantum_us: float = 256.0
    domains: Sequence[int] | None = None
    broadcast_rate_mbit_s: float | None = None
    seed: int = 0
    pcap_path: str | None = None
    capture: CaptureSpec | None = None
    ips: Sequence[str] | None = None
    early_delivery_us: float = 20.0
    batch: int = 64
    counters_flush_s: float = 0.1
    rt_priority: int = 10
    capture_db: float = 10.0
    noise_dbm: float | Sequence[float] = -95.0

    def __post_init__(self) -> None:
        if self.queue_limit < 1 or not self.queue_airtime_us > 0 or not self.quantum_us > 0:
            raise ValueError("queue_limit must be >= 1, queue_airtime_us and quantum_us > 0")

    def capture_spec(self) -> CaptureSpec | None:
        """``capture``, or one made from ``pcap_path`` and the timing (None: no capture)."""
        if self.capture is not None:
            return self.capture
        if self.pcap_path is None:
            return None
        t = self.timing
        freq = t.freq_hz or (5.18e9 if t.mode == "a" else 2.412e9)
        return CaptureSpec(self.pcap_path, freq_mhz=round(freq / 1e6), mode=t.mode)


def _sinr_db(signal_dbm: float, interference_dbm: float, noise_mw: float) -> float:
    """SINR (dB) of ``signal_dbm`` against one interferer plus noise (mW)."""
    return signal_dbm - 10.0 * math.log10(10 ** (interference_dbm / 10) + noise_mw)


class MediumError(RuntimeError):
    """The medium stopped while the run still needed it (its process died or its loop raised)."""


class Medium:
    """Frame-by-frame medium over the TAP ``fds`` of nodes whose MACs are ``macs`` (node-index order).

    :meth:`on_frame` / :meth:`service` / :meth:`pop_due` / :meth:`next_wake` are the I/O-free core (usable
    without root); :meth:`run` is the event loop; :meth:`start` runs it in a thread or a forked process and
    returns a handle."""

    def __init__(
        self,
        fds: Sequence[int],
        macs: Sequence[bytes],
        links: LinkTable,
        config: MediumConfig | None = None,
        counters: LinkCounters | None = None,
    ) -> None:
        n = len(macs)
        if len(fds) != n or links.n != n:
            raise ValueError("fds, macs and link table must cover the same nodes")
        self.config = cfg = config or MediumConfig()
        self.n = n
        self.fds = list(fds)
        self.links = links
        self.counters = counters or LinkCounters(n)
        self.timing = cfg.timing
        self._mac2idx = {bytes(m): i for i, m in enumerate(macs)}
        if cfg.ips is not None and len(cfg.ips) != n:
            raise ValueError("ips must have one address per node")
        #: packed IPv4 address -> node index (ARP requests go to their target only)
        self._ip2idx = {} if cfg.ips is None else {socket.inet_aton(a): i for i, a in enumerate(cfg.ips)}
        self.arp_targeted = 0  #: ARP requests handed only to the node they ask for
        doms = list(cfg.domains) if cfg.domains is not None else [0] * n
        if len(doms) != n:
            raise ValueError("domains must have one entry per node")
        self._dom = doms
        self._dom_arr = np.asarray(doms) if cfg.domains is not None and len(set(doms)) > 1 else None
        #: per node: waiting frames [arrival s, dst (-1 broadcast), frame, estimated airtime µs, collisions,
        #: attempts so far, 802.11 sequence number (-1 until first sent)]
        self._queues: list[deque[list[Any]]] = [deque() for _ in range(n)]
        self._backlog_us = [0.0] * n  #: estimated airtime of the waiting frames
        self._air_end = [0.0] * n  #: end of the node's own frame on the air (s)
        self._nav = np.zeros(n)  #: per node: until when it senses the channel busy (s)
        self._deficit = [0.0] * n  #: round-robin airtime deficit (µs)
        self._sched: list[tuple[float, int, int]] = []  #: (ready time s, turn, node) of backlogged nodes
        self._in_sched = [False] * n
        self._turn = 0
        self._inflight: list[tuple[float, float, int, dict[int, list[Any]]]] = []  #: (start, end, src, cells)
        #: deliveries (t, seq, dst, frame, cell = [received, src, queue item or None, capture info or None])
        self._heap: list[tuple[float, int, int, bytes, list[Any]]] = []
        self._seq = 0
        self._rng = np.random.default_rng(cfg.seed)
        self._u: list[float] = []
        self._ui = 0
        self._cnt: dict[tuple[int, int], list[int]] = {}
        self._unknown = [0] * n
        self.collisions = 0  #: frame copies lost to an overlapping (hidden) transmission
        #: receives every copy's outcome (:class:`~skyemu.net.emu.capture.AirCapture`; set by :meth:`run`)
        self.capture: AirCapture | None = None
        self._txseq = [0] * n  #: next 802.11 sequence number per transmitter
        self._gen = -1
        self._t: dict[str, np.ndarray] = {}  #: the link table's (N, N) arrays, [src, dst]
        self._spare: dict[str, np.ndarray] | None = None  #: the other buffer of the double-buffered copy
        #: per (src * N + dst), filled on first use per generation: (per, rate, reachable, delay, wired, rssi)
        self._pair: dict[int, tuple[float, float, bool, float, bool, float]] = {}
        self._rows: dict[int, tuple[list[float], list[float], list[float]]] = {}  #: src -> per, delay, rssi
        self._hear_idx: list[np.ndarray] = []  #: per node: the nodes that sense it (same channel)
        self._hear_l: list[list[int] | None] = []  #: the same as lists, made on first use
        self._bc_rate: list[float] = []
        t = self.timing
        self._access_us = t.difs_us + (t.cw_min * t.slot_us / 2 if t.backoff != "none" else 0.0)
        noise = np.broadcast_to(np.asarray(cfg.noise_dbm, dtype=np.float64), (n,))
        self._noise_mw = [float(x) for x in 10.0 ** (noise / 10.0)]  #: per receiver (mW)
        self.refresh_links()

    # -- randomness and link state ------------------------------------------------------------------------
    def uniform(self) -> float:
        """Next U(0, 1) draw from the seeded generator (drawn in blocks of 4096)."""
        if self._ui >= len(self._u):
            self._u = self._rng.random(4096).tolist()
            self._ui = 0
        u = self._u[self._ui]
        self._ui += 1
        return u

    def refresh_links(self) -> bool:
        """Re-read the link table if its generation changed; True if it did."""
        if self.links.generation == self._gen:
            return False
        got = self.links.read_arrays(self._spare)  # double-buffered: a torn copy never reaches self._t
        if got is None:
            return False
        gen, t = got
        self._spare = self._t or None
        # Vectorised: at 400 nodes, turning the (N, N) tables into Python lists every tick (20 Hz) took
        # most of the medium's time and stalled its frames for tens of ms; pairs are now looked up on use.
        self._t = t
        self._pair = {}
        self._rows = {}
        n = self.n
        hear = t["cca"].copy()
        np.fill_diagonal(hear, False)
        if self._dom_arr is not None:
            hear &= self._dom_arr[:, None] == self._dom_arr[None, :]
        cols = np.nonzero(hear)[1]
        ends = np.cumsum(hear.sum(axis=1)).tolist()
        self._hear_idx = [cols[b:e] for b, e in zip([0, *ends[:-1]], ends, strict=True)]
        self._hear_l = [None] * n
        fixed = self.config.broadcast_rate_mbit_s
        if fixed is not None:
            self._bc_rate = [float(fixed)] * n
        else:
            low = np.where(hear, t["rate_mbit_s"], np.inf).min(axis=1, initial=np.inf)
            self._bc_rate = np.where(np.isfinite(low), low, self.timing.lowest_rate_mbit_s).tolist()
        self._gen = gen
        return True

    def _link(self, s: int, d: int) -> tuple[float, float, bool, float, bool, float]:
        """``(per, rate, reachable, delay_s, wired, rssi_dbm)`` of ``s → d`` in the current table."""
        k = s * self.n + d
        v = self._pair.get(k)
        if v is None:
            t = self._t
            v = self._pair[k] = (
                t["per"].item(s, d), t["rate_mbit_s"].item(s, d), t["reachable"].item(s, d),
                t["delay_s"].item(s, d), t["wired"].item(s, d), t["rssi_dbm"].item(s, d),
            )  # fmt: skip
        return v

    def _senses(self, s: int, d: int) -> bool:
        """True if ``d`` hears ``s`` (``cca[s, d]``, same channel, not itself)."""
        return s != d and bool(self._t["cca"].item(s, d)) and self._dom[s] == self._dom[d]

    def _hear(self, s: int) -> list[int]:
        """The nodes that sense ``s`` (``cca[s, j]``, same channel), as a list."""
        h = self._hear_l[s]
        if h is None:
            h = self._hear_l[s] = self._hear_idx[s].tolist()
        return h

    def _row(self, s: int) -> tuple[list[float], list[float], list[float]]:
        """``s``'s rows of ``per``, ``delay_s`` and ``rssi_dbm`` as lists (broadcasts)."""
        r = self._rows.get(s)
        if r is None:
            t = self._t
            r = self._rows[s] = (t["per"][s].tolist(), t["delay_s"][s].tolist(), t["rssi_dbm"][s].tolist())
        return r

    # -- core ---------------------------------------------------------------------------------------------
    def _count(self, s: int, d: int) -> list[int]:
        c = self._cnt.get((s, d))
        if c is None:
            c = self._cnt[(s, d)] = [0, 0, 0, 0, 0, 0, 0]
        return c

    def _rate_of(self, src: int, dst: int) -> float:
        if dst < 0:
            return self._bc_rate[src]
        r = self._link(src, dst)[1]
        return r if r > 0 else self.timing.ack_rate_mbit_s

    def on_frame(self, src: int, frame: bytes, now: float) -> None:
        """Queue one Ethernet frame sent by node ``src`` at monotonic time ``now`` (s) — or drop it (queue
        full, unknown destination) — and start whatever transmissions can start by ``now``."""
        if len(frame) < 14:
            return
        if frame[0] & 1:
            dst = -1
        else:
            dst = self._mac2idx.get(frame[:6], -1)
            if dst < 0 or dst == src:
                self._unknown[src] += 1
                return
        if self._sched and self._sched[0][0] <= now:
            self.service(now)
        t = self.timing
        est = self._access_us + t.duration_us(len(frame), self._rate_of(src, dst))
        if dst >= 0:
            est += t.ack_us
        q = self._queues[src]
        on_air = self._air_end[src] > now
        held = len(q) + on_air
        if held and (
            held >= self.config.queue_limit
            or self._backlog_us[src] + (self._air_end[src] - now) * 1e6 * on_air + est
            > self.config.queue_airtime_us
        ):
            for j in self._hear(src) if dst < 0 else (dst,):
                c = self._count(src, j)
                c[_TX] += 1
                c[_DROPQ] += 1
            return
        if dst >= 0:
            self._count(src, dst)[_TX] += 1
        q.append([now, dst, frame, est, 0, 0, -1])
        self._backlog_us[src] += est
        if not self._in_sched[src]:
            self._turn += 1
            self._schedule(src, now, self._turn)
            self.service(now)

    def _schedule(self, s: int, ready: float, turn: int) -> None:
        self._in_sched[s] = True
        heapq.heappush(self._sched, (ready, turn, s))

    def service(self, now: float) -> None:
        """Start every transmission that can start by ``now``: a backlogged node transmits once it senses
        the channel idle (no node it hears is on the air, see ``cca``) and is not on the air itself; among
        nodes ready at the same time, deficit round robin over airtime decides (see module docstring)."""
        sched = self._sched
        quantum = self.config.quantum_us
        deficit, nav, air_end, queues = self._deficit, self._nav, self._air_end, self._queues
        in_sched, pop, push, nav_at = self._in_sched, heapq.heappop, heapq.heappush, self._nav.item
        while sched and sched[0][0] <= now:
            t, turn, s = pop(sched)
            q = queues[s]
            if not q:
                in_sched[s] = False
                continue
            head = q[0]
            ready = max(nav_at(s), air_end[s], head[0])
            if ready > t:  # a neighbour started meanwhile: wait for it, keeping the turn (the hot path:
                push(sched, (ready, turn, s))  # every waiting contender passes here once per transmission)
                continue
            in_sched[s] = False
            if deficit[s] < 0:  # used its share: more quantum, to the back of the round
                deficit[s] += quantum
                self._turn += 1
                self._schedule(s, t, self._turn)
                continue
            q.popleft()
            self._backlog_us[s] -= head[3]
            if not q:
                self._backlog_us[s] = 0.0  # no float residue
            if head[1] >= 0 and self._link(s, head[1])[4]:  # backhaul cable: no airtime, no carrier sense
                self._send_wired(s, head, max(t, head[0]))
                if q:
                    self._schedule(s, t, turn)
                continue
            air_us = self._transmit(s, head, ready)
            end = ready + air_us * 1e-6
            air_end[s] = end
            idx = self._hear_idx[s]
            if idx.size:
                nav[idx] = np.maximum(nav[idx], end)
            deficit[s] -= air_us
            if q:
                self._schedule(s, end, turn)

    def _send_wired(self, src: int, item: list[Any], start: float) -> None:
        """Deliver a frame over a wired link after its serialisation time and the link delay."""
        dst, frame = item[1], item[2]
        c = self._count(src, dst)
        c[_ATT] += 1
        _per, rate, _reach, delay, _wired, _rssi = self._link(src, dst)
        ser = 8 * len(frame) / (rate * 1e6)
        self._seq += 1
        t = start + ser + delay
        heapq.heappush(self._heap, (t, self._seq, dst, frame, [True, src, item, None]))

    def _transmit(self, src: int, item: list[Any], start: float) -> float:
        """Put one frame on the air at ``start``: draw its outcome, check overlapping transmissions,
        schedule deliveries; returns its airtime (µs)."""
        dst, frame = item[1], item[2]
        nbytes = len(frame)
        cells: dict[int, list[Any]] = {}
        cap = self.capture
        if cap is not None and item[6] < 0:
            item[6] = self._txseq[src]
            self._txseq[src] += 1
        if dst < 0:
            rate = self._bc_rate[src]
            air_us = self.timing.broadcast_us(nbytes, rate, self.uniform)
            end = start + air_us * 1e-6
            t_data = end - self.timing.duration_us(nbytes, rate) * 1e-6  # broadcast: backoff, DIFS, DATA
            per_row, delay_row, rssi_row = self._row(src)
            recv = self._hear(src)
            arp = self._ip2idx and nbytes >= 42 and frame[12:14] == b"\x08\x06"
            if arp and frame[16:22] == _ARP_REQ_IPV4:
                tgt = self._ip2idx.get(frame[38:42])  # ARP request: the target protocol address
                if tgt is not None and frame[38:42] != frame[28:32]:  # not gratuitous
                    self.arp_targeted += 1
                    recv = [tgt] if self._senses(src, tgt) else []
            for j in recv:
                c = self._count(src, j)
                c[_TX] += 1
                c[_ATT] += 1
                p = per_row[j]
                info = None if cap is None else (t_data, rate, rssi_row[j], 1, item[6])
                if p <= 0.0 or (p < 1.0 and self.uniform() >= p):
                    cell = cells[j] = [True, src, None, info]
                    self._seq += 1
                    heapq.heappush(self._heap, (end + delay_row[j], self._seq, j, frame, cell))
                else:
                    c[_LOST] += 1
                    if cap is not None:
                        cap.copy(t_data, src, j, frame, rate, rssi_row[j], 1, item[6], "per")
        else:
            per, rate, reach, delay, _wired, rssi = self._link(src, dst)
            if rate <= 0:
                rate, reach = self.timing.ack_rate_mbit_s, False
            starts: list[float] | None = None if cap is None else []
            ok, attempts, air_us = self.timing.unicast(nbytes, rate, per, reach, self.uniform, starts)
            end = start + air_us * 1e-6
            c = self._count(src, dst)
            c[_ATT] += attempts
            info = None
            if cap is not None and starts is not None:
                first = item[5]
                why = "per" if reach else "unreachable"
                for k in range(attempts - ok):  # the failed attempts are final now
                    cap.copy(
                        start + starts[k] * 1e-6, src, dst, frame, rate, rssi, first + k + 1, item[6], why
                    )
                if ok:  # the successful one is decided on arrival (a hidden transmission may still hit it)
                    info = (start + starts[attempts - 1] * 1e-6, rate, rssi, first + attempts, item[6])
            item[5] += attempts
            if ok:
                cell = cells[dst] = [True, src, item, info]
                self._seq += 1
                heapq.heappush(self._heap, (end + delay, self._seq, dst, frame, cell))
            else:
                c[_LOST] += 1
        self._overlaps(src, start, end, cells)
        return air_us

    def _overlaps(self, s: int, start: float, end: float, cells: dict[int, list[Any]]) -> None:
        """Collisions between the new transmission of ``s`` on ``[start, end)`` and those still on the air
        (from nodes ``s`` cannot sense — hidden terminals): a copy is lost at a receiver that senses the
        other transmitter (``cca``) when that signal leaves it less than ``capture_db`` of SINR (strongest
        interferer plus noise), or whose receiver is itself transmitting (half duplex)."""
        live = [x for x in self._inflight if x[1] > start]
        self._inflight = live
        if live:
            rssi, cca, dom = self._t["rssi_dbm"].item, self._t["cca"].item, self._dom
            cap, noise = self.config.capture_db, self._noise_mw
            for _st, _en, k, kcells in live:
                if k == s or dom[k] != dom[s]:
                    continue
                for r, cell in kcells.items():  # k's copies hit by s (if r senses s at all)
                    if cell[0] and (
                        r == s or (cca(s, r) and _sinr_db(rssi(k, r), rssi(s, r), noise[r]) < cap)
                    ):
                        cell[0] = False
                        self.collisions += 1
                        self._count(k, r)[_COLL] += 1
                for r, cell in cells.items():  # s's copies hit by k
                    if cell[0] and (
                        r == k or (cca(k, r) and _sinr_db(rssi(s, r), rssi(k, r), noise[r]) < cap)
                    ):
                        cell[0] = False
                        self.collisions += 1
                        self._count(s, r)[_COLL] += 1
        if cells:
            self._inflight.append((start, end, s, cells))

    def _arrived(self, dst: int, frame: bytes, cell: list[Any], now: float) -> bool:
        """Book a due delivery: True if it is received; a collided unicast frame goes back to the head of
        its sender's queue for another try (``retry_limit`` attempts in all), else counts as lost."""
        ok, src, item, info = cell
        if info is not None and self.capture is not None:
            t_data, rate, rssi, attempt, seq = info
            self.capture.copy(
                t_data, src, dst, frame, rate, rssi, attempt, seq, "delivered" if ok else "collision"
            )
        c = self._count(src, dst)
        if ok:
            c[_RX] += 1
            c[_BYTES] += len(frame)
            return True
        if item is not None and item[4] < self.timing.retry_limit - 1:  # retry_limit = attempts
            item[4] += 1
            q = self._queues[src]
            q.appendleft(item)
            self._backlog_us[src] += item[3]
            if not self._in_sched[src]:
                self._turn += 1
                self._schedule(src, now, self._turn)
        else:
            c[_LOST] += 1
        return False

    def backlog(self, node: int) -> tuple[int, float]:
        """``(frames waiting, their estimated airtime µs)`` of ``node`` (not counting a frame on the air)."""
        return len(self._queues[node]), self._backlog_us[node]

    def pop_due(self, now: float) -> list[tuple[float, int, bytes]]:
        """Start due transmissions, then remove and return ``(time, dst, frame)`` for every delivery due by
        ``now`` that was received (collided copies are booked and dropped)."""
        out = []
        heap = self._heap
        while True:
            self.service(now)
            if not (heap and heap[0][0] <= now):
                break
            t, _, d, f, cell = heapq.heappop(heap)
            if self._arrived(d, f, cell, t):
                out.append((t, d, f))
        return out

    def next_due(self) -> float | None:
        """Monotonic time of the earliest pending delivery."""
        return self._heap[0][0] if self._heap else None

    def next_wake(self) -> float | None:
        """Monotonic time of the next event: the earliest delivery or a backlogged node's channel access."""
        t = self._heap[0][0] if self._heap else None
        if self._sched and (t is None or self._sched[0][0] < t):
            t = self._sched[0][0]
        return t

    def flush_counters(self) -> None:
        """Publish local counter increments to :attr:`counters`."""
        self.counters.add(self._cnt, self._unknown)
        self._cnt = {}
        self._unknown = [0] * self.n

    # -- event loop ---------------------------------------------------------------------------------------
    def run(self, stop_fd: int) -> None:
        """Serve frames until ``stop_fd`` becomes readable."""
        cfg = self.config
        # Private duplicates: closing the caller's fds (e.g. a fleet torn down before the medium is
        # stopped) can then never make this loop read or write a recycled descriptor.
        fds = [os.dup(fd) for fd in self.fds]
        timer = TimerFd()
        ep = select.epoll()
        fd2idx = {fd: i for i, fd in enumerate(fds)}
        for fd in fds:
            ep.register(fd, select.EPOLLIN)
        ep.register(timer.fd, select.EPOLLIN)
        ep.register(stop_fd, select.EPOLLIN)
        spec = cfg.capture_spec()
        pcap = self.capture = AirCapture(spec, self.n) if spec is not None else None
        read, write, mono = os.read, os.write, time.monotonic
        heap, on_frame, timer_fd = self._heap, self.on_frame, timer.fd
        service, next_wake, arrived = self.service, self.next_wake, self._arrived
        tol = cfg.early_delivery_us * 1e-6
        batch = cfg.batch
        flush_every = cfg.counters_flush_s
        next_flush = mono() + flush_every
        armed = 0.0
        try:
            while True:
                events = ep.poll(flush_every)
                self.refresh_links()
                now = mono()
                for fd, _ev in events:
                    src = fd2idx.get(fd)
                    if src is None:
                        if fd == stop_fd:
                            return
                        if fd == timer_fd:
                            timer.drain()
                            armed = 0.0
                        continue
                    for _ in range(batch):
                        try:
                            frame = read(fd, _MAX_FRAME)
                        except BlockingIOError:
                            break
                        except OSError:  # device gone (node torn down)
                            with contextlib.suppress(KeyError, ValueError):
                                ep.unregister(fd)
                            break
                        on_frame(src, frame, mono())  # stamped when read: never before it existed
                now = mono()
                service(now + tol)
                while heap and heap[0][0] <= now + tol:
                    t, _, d, f, cell = heapq.heappop(heap)
                    if arrived(d, f, cell, t):
                        with contextlib.suppress(OSError):
                            write(fds[d], f)
                    elif self._sched and self._sched[0][0] <= now + tol:
                        service(now + tol)  # a collided frame's retry
                wake = next_wake()
                if wake is not None and wake != armed:
                    armed = wake
                    timer.arm(armed)
                if now >= next_flush:
                    self.flush_counters()
                    if pcap is not None:
                        pcap.flush(now)
                    next_flush = now + flush_every
        finally:
            self.flush_counters()
            if pcap is not None:
                pcap.close()
            ep.close()
            timer.close()
            for fd in fds:
                os.close(fd)

    def start(self, mode: str = "process", manifest: Any = None) -> MediumHandle:
        """Run :meth:`run` in a forked child (``"process"``) or a daemon thread (``"thread"``). The child
        gets SIGKILL when the thread that started it exits; with ``manifest`` (a
        :class:`~skyemu.net.emu.manifest.Manifest`) the child's pid and start time are recorded."""
        stop_r, stop_w = os.pipe2(os.O_CLOEXEC)
        if mode == "thread":
            t = threading.Thread(target=self.run, args=(stop_r,), name="skyemu-medium", daemon=True)
            t.start()
            return MediumHandle(self, stop_r, stop_w, thread=t)
        if mode != "process":
            raise ValueError("mode must be 'process' or 'thread'")
        proc = multiprocessing.get_context("fork").Process(
            target=_child_main, args=(self, stop_r, stop_w), name="skyemu-medium", daemon=True
        )
        proc.start()
        if manifest is not None and proc.pid is not None:
            with contextlib.suppress(ProcessLookupError):
                manifest.record_process(ProcIdentity.of(proc.pid), ["<skyemu medium>"], None)
        return MediumHandle(self, stop_r, stop_w, process=proc)


def _child_main(medium: Medium, stop_r: int, stop_w: int) -> None:
    set_parent_death_signal(signal.SIGKILL)
    os.close(stop_w)

    def _term(_sig: int, _frame: Any) -> None:
        raise SystemExit(0)

    signal.signal(signal.SIGTERM, _term)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    prio = medium.config.rt_priority
    if prio:  # wake-ups on time even when the host is loaded (the kernel's RT throttling still applies)
        with contextlib.suppress(OSError, AttributeError):
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
    medium.run(stop_r)


@dataclass
class MediumHandle:
    """A running medium. ``counters`` is shared with it; :meth:`stop` ends it (counters flushed)."""

    medium: Medium
    _stop_r: int
    _stop_w: int
    thread: threading.Thread | None = None
    process: Any = None
    stopped: bool = False

    @property
    def counters(self) -> LinkCounters:
        """The medium's published counters."""
        return self.medium.counters

    @property
    def pid(self) -> int:
        """Pid of the process running the loop."""
        return int(self.process.pid) if self.process is not None else os.getpid()

    def alive(self) -> bool:
        """True while the loop runs."""
        if self.process is not None:
            return bool(self.process.is_alive())
        return self.thread is not None and self.thread.is_alive()

    def check(self) -> None:
        """Raise :class:`MediumError` if the loop is no longer running although :meth:`stop` was not
        called (its process was killed or died, or the loop raised)."""
        if self.stopped or self.alive():
            return
        if self.process is not None:
            code = self.process.exitcode
            how = f"killed by signal {-code}" if code is not None and code < 0 else f"exit status {code}"
            raise MediumError(
                f"the wireless medium process (pid {self.process.pid}) died ({how}); no frame can cross "
                "the emulated network any more, so the run stops here"
            )
        raise MediumError("the wireless medium thread stopped; the run stops here")

    def stop(self, timeout_s: float = 2.0) -> None:
        """Ask the loop to exit and wait for it (a process that does not exit is killed)."""
        self.stopped = True
        with contextlib.suppress(OSError):
            os.write(self._stop_w, b"x")
        if self.thread is not None:
            self.thread.join(timeout_s)
        if self.process is not None:
            self.process.join(timeout_s)
            if self.process.is_alive():
                self.process.kill()
                self.process.join(1.0)
        for fd in (self._stop_r, self._stop_w):
            with contextlib.suppress(OSError):
                os.close(fd)

    def __enter__(self) -> MediumHandle:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
