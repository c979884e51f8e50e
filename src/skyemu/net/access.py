"""Spatial channel access: who senses whom, who collides where, and how much airtime a node gets.

One rule for both network modes (the emulated medium applies it frame by frame, the simulated network per
network tick, statistically):

* **Carrier sense** (:func:`sense_matrix`): node ``d`` senses node ``s`` when the power it receives from
  ``s`` reaches its own CCA threshold (the radio's ``cca``, dBm) and both are on the same channel
  (:func:`channel_domains`: the same carrier frequency). A node defers only to transmitters it senses, so
  distant cells reuse the airtime and a node nobody senses burdens nobody.
* **Capture** (:func:`copy_survives`): a frame from ``s`` overlapped at its receiver ``r`` by a transmission
  of ``k`` is lost when ``r`` is ``k`` itself (half duplex), or when ``r`` senses ``k`` and the SINR of
  ``s`` against ``k`` plus ``r``'s noise is below the capture threshold (``mac.captureThreshold``, dB).
  Each overlapping transmission is tested on its own (the strongest one decides), as the emulated medium
  does (``Medium._overlaps``).
* **Airtime per tick** (:class:`AirtimeModel`, simulated mode): over each network tick every node's
  airtime is summed; its **duty** ``d`` is the exponential moving average of that airtime per second
  (time constant :data:`DUTY_TIME_CONSTANT_S`, 1 s, from an idle channel at the start of the run;
  clipped to 1). An average, not the last tick:
  traffic that comes in bursts (2000 drones reporting at the same instant) would otherwise be applied as
  a saturated load to the next tick, which is idle in reality; the exact wait for what is on the air is
  :meth:`AirtimeModel.defer_until`'s business, so the share only has to capture sustained load. Nodes with
  ``d`` below :data:`DUTY_FLOOR` are no contenders.
  A transmitter ``s`` senses the contenders ``j`` of its neighbourhood; those that sense each other take
  turns (their busy time adds up, ``Σ d_j``), those hidden from each other transmit independently
  (``1 - Π(1 - d_j)``: their busy times overlap, so summing them over-counts: a base station hearing a
  thousand mutually hidden drones at 0.2 % each is idle 13.5 % of the time, not never). The busy
  fraction :func:`busy_fraction` interpolates between the two with the :func:`hidden_fraction` ``h`` of
  the neighbour pairs (duty-weighted, estimated on the :data:`HIDDEN_SAMPLE` heaviest neighbours):
  ``B = h (1 - Π(1 - d_j)) + (1 - h) min(1, Σ d_j)``. ``s`` gets the max-min fair share of the channel
  (:func:`channel_share`: ``1 - B(d)`` while that exceeds every neighbour's duty, else the level ``L`` with
  ``L = 1 - B(min(d_j, L))``; for ``h = 0`` that is ``L + Σ min(d_j, L) = 1``, DCF's equal share of a
  saturated neighbourhood): its frames take ``airtime / share_s``, on the air for their airtime at the end
  of that interval (the wait before it occupies nobody's channel). A frame ready while a transmitter it
  senses is on the air starts after the attempt of that transmission on the air (so simultaneous reports
  of one cell are serialised even at light load; a retry is a new channel access, so it waits one
  attempt, not the whole exchange). The duty counts airtime when it is used (a frame's exchange, retries
  included, when it leaves the air).
* **Hidden terminals**: a node ``k`` that transmits with duty ``d_k`` and mean frame time ``T_k``
  overlaps a frame of length ``T`` from ``s`` with a Poisson expected count
  ``m_k = d_k [s does not sense k] + d_k (T / T_k) [k does not sense s]`` (``k`` already on the air when
  ``s`` starts / ``k`` starting during ``s``'s frame: the pure-ALOHA vulnerable window ``T_k + T`` when
  neither senses the other). The frame's collision probability at ``r`` is
  ``1 - exp(-Σ_k m_k [k kills s's copy at r])`` with the capture rule above; the simulated network folds
  it into the per-attempt loss, ``1 - (1 - PER)(1 - p_coll)``, so a collided attempt is retried like a
  corrupted one (as the emulated medium re-queues a collided frame).

Matrices are ``[src, dst]`` (row: transmitter, column: receiver), the emulated medium's link-table
orientation; :class:`~skyemu.net.linkstate.LinkState` gives ``[rx, tx]`` (transpose it).

Pure NumPy; imports nothing from skyemu.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

DEFAULT_CAPTURE_DB = 10.0  #: SINR (dB) a receiver needs to decode a frame overlapped by another one
#: time constant (s) of the duty's exponential moving average: the load a frame sees is its
#: neighbourhood's average over about this long, not the last tick's burst (see the module doc)
DUTY_TIME_CONSTANT_S = 1.0
#: a node whose average duty is below this is not a contender (10 µs of airtime per s: a thousand such
#: nodes add 1 % of busy time), so the per-tick sensing is computed only for the nodes that matter
DUTY_FLOOR = 1e-5
#: the hidden fraction of a node's neighbourhood is estimated on its (up to) this many heaviest sensed
#: neighbours (a (H, H) sensing block per node and tick)
HIDDEN_SAMPLE = 64


def channel_domains(freq_hz: ArrayLike) -> IntArray:
    """Channel domain of each node (K,): nodes on the same carrier (to 1 kHz) share a domain; nodes on
    different channels never sense, hear or disturb each other."""
    f = np.round(np.asarray(freq_hz, dtype=np.float64) / 1e3).astype(np.int64)
    return np.unique(f, return_inverse=True)[1].astype(np.int64).reshape(f.shape)


def sense_matrix(
    rssi_src_dst_dbm: ArrayLike,
    cca_dbm: ArrayLike,
    domains_src: ArrayLike | None = None,
    domains_dst: ArrayLike | None = None,
    same: ArrayLike | None = None,
) -> BoolArray:
    """Carrier sense ``[src, dst]`` (S, D): ``dst`` senses ``src`` (RSSI at ``dst`` ≥ its CCA threshold).

    rssi_src_dst_dbm (S, D) dBm; cca_dbm (D,) of the receivers; domains (S,) / (D,) channel domains
    (None: one channel); same: (S, D) bool, True where src and dst are the same node (never senses itself;
    default: the diagonal of a square matrix)."""
    rssi = np.asarray(rssi_src_dst_dbm, dtype=np.float64)
    out = rssi >= np.asarray(cca_dbm, dtype=np.float64)[None, :]
    if domains_src is not None and domains_dst is not None:
        out &= np.asarray(domains_src)[:, None] == np.asarray(domains_dst)[None, :]
    if same is not None:
        out &= ~np.asarray(same, dtype=bool)
    elif out.ndim == 2 and out.shape[0] == out.shape[1]:
        np.fill_diagonal(out, False)
    return out


def sinr_db(signal_dbm: ArrayLike, interference_dbm: ArrayLike, noise_dbm: ArrayLike) -> FloatArray:
    """SINR (dB) of ``signal_dbm`` against one interferer plus noise (all dBm, broadcast together)."""
    i_mw = 10.0 ** (np.asarray(interference_dbm, dtype=np.float64) / 10.0)
    n_mw = 10.0 ** (np.asarray(noise_dbm, dtype=np.float64) / 10.0)
    return np.asarray(signal_dbm, dtype=np.float64) - 10.0 * np.log10(i_mw + n_mw)


def copy_survives(
    signal_dbm: ArrayLike,
    interference_dbm: ArrayLike,
    noise_dbm: ArrayLike,
    capture_db: float,
    senses_interferer: ArrayLike,
    receiver_is_interferer: ArrayLike = False,
) -> BoolArray:
    """Whether a frame copy at a receiver survives one overlapping transmission (the capture rule).

    Lost if the receiver is the interferer (half duplex), or if it senses the interferer and the SINR
    (:func:`sinr_db`) is below ``capture_db``; an interferer below the receiver's CCA threshold is ignored.
    """
    weak = sinr_db(signal_dbm, interference_dbm, noise_dbm) < capture_db
    lost = np.asarray(receiver_is_interferer, dtype=bool) | (np.asarray(senses_interferer, dtype=bool) & weak)
    return ~lost


def busy_fraction(duty: ArrayLike, hidden: float = 0.0) -> float:
    """Fraction of the time at least one of the sensed neighbours with these duties (D,) is on the air.

    ``hidden`` (0..1) is the duty-weighted fraction of neighbour pairs that do not sense each other: such
    a pair transmits independently (busy ``1 - Π(1 - d_j)``), a pair that senses each other never overlaps
    (busy ``Σ d_j``, ≤ 1); the result interpolates linearly between the two (see the module doc)."""
    d = np.clip(np.asarray(duty, dtype=np.float64).reshape(-1), 0.0, 1.0)
    if d.size == 0:
        return 0.0
    serial = min(1.0, float(d.sum()))
    if hidden <= 0.0:
        return serial
    with np.errstate(divide="ignore"):
        indep = 1.0 - float(np.exp(np.log1p(-d).sum()))
    return hidden * indep + (1.0 - hidden) * serial


def channel_share(sensed_duty: ArrayLike, hidden: float = 0.0) -> float:
    """Fraction of the channel a transmitter gets among sensed neighbours with these duties (D,): the
    max-min fair level ``L = 1 - B(min(d_j, L))`` with ``B`` the :func:`busy_fraction` (``hidden``: the
    fraction of neighbour pairs hidden from each other) — neighbours asking less than ``L`` keep their
    duty, the others get ``L`` each. With ``hidden = 0`` (everybody senses everybody) that is
    ``L + Σ min(d_j, L) = 1``, DCF's equal share of a saturated neighbourhood (``1 - Σ d_j`` when that is
    larger than every ``d_j``); mutually hidden neighbours overlap, so they leave more idle time."""
    d = np.sort(np.clip(np.asarray(sensed_duty, dtype=np.float64).reshape(-1), 0.0, 1.0))
    n = d.size
    if n == 0:
        return 1.0
    free = 1.0 - busy_fraction(d, hidden)
    if free >= d[-1]:
        return free  # nobody is held back to the fair level
    if hidden <= 0.0:  # closed form: the k smallest keep theirs, k = 0..n
        kept = np.concatenate([[0.0], np.cumsum(d)])
        k = np.arange(n + 1)
        level = (1.0 - kept) / (n - k + 1.0)
        lo = np.concatenate([[0.0], d])  # d[k-1]
        hi = np.concatenate([d, [np.inf]])  # d[k]
        ok = (level >= lo - 1e-12) & (level <= hi + 1e-12)
        return float(level[np.argmax(ok)]) if ok.any() else 1.0 / (n + 1.0)
    lo_l, hi_l = 0.0, float(d[-1])  # L - (1 - B(min(d, L))) rises with L: bisect
    for _ in range(60):
        mid = 0.5 * (lo_l + hi_l)
        if mid < 1.0 - busy_fraction(np.minimum(d, mid), hidden):
            lo_l = mid
        else:
            hi_l = mid
    return 0.5 * (lo_l + hi_l)


def hidden_fraction(duty: ArrayLike, mutual: ArrayLike) -> float:
    """Duty-weighted fraction of neighbour pairs that do not sense each other: ``1 - Σ_{j≠k} d_j d_k
    M_jk / Σ_{j≠k} d_j d_k`` for duties (D,) and ``mutual`` (D, D) bool (``j`` and ``k`` sense each
    other); 0 with fewer than two neighbours."""
    d = np.asarray(duty, dtype=np.float64).reshape(-1)
    if d.size < 2:
        return 0.0
    m = np.asarray(mutual, dtype=bool).copy()
    np.fill_diagonal(m, False)
    total = float(d.sum()) ** 2 - float((d * d).sum())
    if total <= 0.0:
        return 0.0
    return float(np.clip(1.0 - float(d @ (m.astype(np.float64) @ d)) / total, 0.0, 1.0))


def overlap_mean(
    duty: ArrayLike, frame_s: float | ArrayLike, mean_frame_s: ArrayLike, s_senses_k: ArrayLike,
    k_senses_s: ArrayLike,
) -> FloatArray:  # fmt: skip
    """Expected number of transmissions of nodes ``k`` overlapping one frame of ``frame_s`` from ``s``:
    ``d_k [not s senses k] + d_k frame_s / T_k [not k senses s]`` (Poisson, see module doc)."""
    d = np.asarray(duty, dtype=np.float64)
    tk = np.asarray(mean_frame_s, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        during = np.where(tk > 0, d * np.asarray(frame_s, dtype=np.float64) / tk, 0.0)
    return d * ~np.asarray(s_senses_k, dtype=bool) + during * ~np.asarray(k_senses_s, dtype=bool)


#: ``rssi_from(tx (T,), floor_dbm)`` -> RSSI (K, T) dBm ``[rx, tx]``, exact at least where >= floor_dbm
RssiFrom = Callable[[IntArray, float], FloatArray]


class AirtimeModel:
    """The per-tick airtime state of the simulated network (see the module docstring).

    Args:
        cca_dbm (K,): CCA threshold of every node (dBm); noise_dbm (K,): noise floor (dBm);
        domains (K,): channel domain of every node (:func:`channel_domains`);
        rssi_from: ``rssi_from(tx, floor_dbm) -> (K, T)`` RSSI ``[rx, tx]`` at every node from the
            transmitters ``tx`` at the current positions, exact where it reaches ``floor_dbm`` (the lowest
            CCA threshold; :meth:`skyemu.net.linkstate.LinkState.rssi_from`);
        capture_db: the capture threshold (dB);
        tau_s: the duty's averaging time constant (s; :data:`DUTY_TIME_CONSTANT_S`; 0: the last tick only).

    :meth:`offer` books a transmission's airtime during a tick; :meth:`tick` closes the tick (duty, mean
    frame time, the active transmitters and what everybody senses of them); :meth:`share` and
    :meth:`collision_probability` are what a frame sent during the next tick sees.
    """

    def __init__(
        self,
        cca_dbm: ArrayLike,
        noise_dbm: ArrayLike,
        domains: ArrayLike,
        rssi_from: RssiFrom,
        capture_db: float = DEFAULT_CAPTURE_DB,
        tau_s: float = DUTY_TIME_CONSTANT_S,
    ) -> None:
        self.cca = np.asarray(cca_dbm, dtype=np.float64)
        self.noise = np.asarray(noise_dbm, dtype=np.float64)
        self.dom = np.asarray(domains, dtype=np.int64)
        self.k = k = len(self.cca)
        self.rssi_from = rssi_from
        self._floor = float(self.cca.min()) if k else 0.0  #: powers below every CCA threshold do not matter
        self.capture_db = float(capture_db)
        self.tau_s = float(tau_s)
        self._air = np.zeros(k)  #: airtime offered this tick (s)
        self._frames = np.zeros(k)  #: attempts offered this tick
        self._air_rate = np.zeros(k)  #: moving average of the airtime per second (s/s, unclipped)
        self._frame_rate = np.zeros(k)  #: moving average of the attempts per second (1/s)
        self.duty = np.zeros(k)  #: (K,) average airtime fraction (moving average over ``tau_s``, ≤ 1)
        self.mean_frame_s = np.zeros(k)  #: (K,) mean airtime per attempt over the same average (s)
        self.active = np.zeros(0, dtype=np.int64)  #: contenders: duty ≥ :data:`DUTY_FLOOR` (A,)
        self.busy = np.zeros(k)  #: (K,) sum of the duties each node senses (≥ its busy fraction)
        self.n_sensed = np.zeros(k, dtype=np.int64)  #: (K,) active transmitters each node senses
        self._r_act = np.zeros((k, 0))  #: (K, A) RSSI [rx, active tx]
        self._s_act = np.zeros((k, 0), dtype=bool)  #: (K, A) rx senses active tx
        self._act_col = np.full(k, -1, dtype=np.int64)  #: (K,) column of each node in the active set, -1
        self._cols: dict[int, FloatArray] = {}  #: per-tick RSSI column (K,) from a transmitter
        self._shares: dict[int, float] = {}  #: per-tick channel share of a transmitter
        self._t: float | None = None
        #: per node: its scheduled transmissions (start s, end s, time per attempt s), oldest first
        self._sched: list[deque[tuple[float, float, float]]] = [deque() for _ in range(k)]
        self._on_start = np.full(k, np.inf)  #: start of each node's current (oldest unfinished) exchange
        self._on_end = np.full(k, -np.inf)  #: its end (s)
        self._on_attempt = np.ones(k)  #: its time per attempt (s)

    def offer(self, node: int, airtime_s: float, attempts: int) -> None:
        """Book ``airtime_s`` of channel time (``attempts`` frames) transmitted by ``node`` this tick."""
        self._air[node] += airtime_s
        self._frames[node] += attempts

    def tick(self, t: float) -> None:
        """Close the tick ending at ``t`` (s): duties, the active set and its sensing (one batched call)."""
        dt = 0.0 if self._t is None else t - self._t
        self._t = t
        self._cols.clear()
        self._shares.clear()
        if dt <= 0.0:
            return
        w = 1.0 if self.tau_s <= 0.0 else -math.expm1(-dt / self.tau_s)  # weight of this tick
        self._air_rate += w * (self._air / dt - self._air_rate)
        self._frame_rate += w * (self._frames / dt - self._frame_rate)
        self.duty = np.minimum(self._air_rate, 1.0)  # the channel was idle before the run
        with np.errstate(divide="ignore", invalid="ignore"):
            self.mean_frame_s = np.where(self._frame_rate > 0, self._air_rate / self._frame_rate, 0.0)
        self._air[:] = 0.0
        self._frames[:] = 0.0
        self.active = np.flatnonzero(self.duty >= DUTY_FLOOR).astype(np.int64)
        self._act_col[:] = -1
        self._act_col[self.active] = np.arange(self.active.size)
        if self.active.size == 0:
            self._r_act = np.zeros((self.k, 0))
            self._s_act = np.zeros((self.k, 0), dtype=bool)
            self.busy = np.zeros(self.k)
            self.n_sensed = np.zeros(self.k, dtype=np.int64)
            return
        a = self.active
        r = np.asarray(self.rssi_from(a, self._floor), dtype=np.float64).reshape(self.k, a.size)
        self._r_act = r
        same = np.arange(self.k)[:, None] == a[None, :]
        # rx senses tx: sense_matrix is [src, dst]; here [rx, tx] = its transpose
        self._s_act = sense_matrix(r.T, self.cca, self.dom[a], self.dom, same.T).T
        self.busy = self._s_act.astype(np.float64) @ self.duty[a]
        self.n_sensed = self._s_act.sum(axis=1).astype(np.int64)

    def senses(self, rx: int, tx: IntArray) -> BoolArray:
        """Whether node ``rx`` senses each transmitter ``tx`` (T,) at the current positions."""
        tx = np.asarray(tx, dtype=np.int64).reshape(-1)
        col = self._act_col[tx]
        known = col >= 0  # contenders: this tick's sensing block has them (the same rule)
        if known.all():
            return self._s_act[rx, col]
        out = np.zeros(tx.size, dtype=bool)
        out[known] = self._s_act[rx, col[known]]
        other = tx[~known]
        rssi = np.array([self._column(int(j))[rx] for j in other], dtype=np.float64)
        out[~known] = (rssi >= self.cca[rx]) & (self.dom[other] == self.dom[rx]) & (other != rx)
        return out

    def defer_until(self, node: int, t: float) -> float:
        """When ``node`` may start a frame it has ready at ``t`` (s): after the attempt on the air at ``t`` of
        every transmitter it senses (exact; a retry is a new channel access, so it waits one attempt, not a
        whole exchange), else ``t``. Their average load over the tick is :meth:`share`'s business."""
        on = np.flatnonzero((self._on_start <= t) & (self._on_end > t))
        if on.size == 0:
            return t
        on = on[self.senses(node, on)]
        if on.size == 0:
            return t
        st, att = self._on_start[on], self._on_attempt[on]
        ends = np.minimum(st + np.floor((t - st) / att + 1.0) * att, self._on_end[on])
        return max(t, float(ends.max()))

    def transmit(
        self, node: int, start: float, end: float, attempts: int = 1, air_s: float | None = None
    ) -> None:
        """Schedule ``node``'s next exchange (``attempts`` attempts) on ``[start, end)`` (s), of which it is
        on the air for the last ``air_s`` (s; default all of it): the rest of the interval is the wait for
        its share of the channel (:meth:`share`), during which it occupies nobody's channel."""
        air = end - start if air_s is None else min(max(float(air_s), 0.0), end - start)
        q = self._sched[node]
        q.append((end - air, end, air / max(attempts, 1)))
        if len(q) == 1:
            self._head(node)

    def release(self, node: int) -> None:
        """``node``'s oldest scheduled exchange has ended."""
        q = self._sched[node]
        if q:
            q.popleft()
        self._head(node)

    def _head(self, node: int) -> None:
        q = self._sched[node]
        if q:
            self._on_start[node], self._on_end[node], self._on_attempt[node] = q[0]
        else:
            self._on_start[node], self._on_end[node] = np.inf, -np.inf

    def share(self, node: int) -> float:
        """Fraction of the channel ``node`` gets now: :func:`channel_share` of the average duties of the
        contenders it senses, with the :func:`hidden_fraction` of its (up to :data:`HIDDEN_SAMPLE`
        heaviest) neighbours."""
        got = self._shares.get(node)
        if got is None:
            if self.busy[node] <= 0.0:
                got = 1.0
            else:
                idx = np.flatnonzero(self._s_act[node])  # columns of the sensed contenders
                d = self.duty[self.active[idx]]
                got = self._shares[node] = channel_share(d, self._hidden(idx, d))
        return got

    def _hidden(self, idx: IntArray, d: FloatArray) -> float:
        """:func:`hidden_fraction` among the sensed contenders ``idx`` (columns of the active set) with
        duties ``d``, on the :data:`HIDDEN_SAMPLE` heaviest."""
        if idx.size < 2:
            return 0.0
        if idx.size > HIDDEN_SAMPLE:
            top = np.argpartition(-d, HIDDEN_SAMPLE - 1)[:HIDDEN_SAMPLE]
            idx, d = idx[top], d[top]
        s = self._s_act[np.ix_(self.active[idx], idx)]  # [j, k]: contender j senses contender k
        return hidden_fraction(d, s & s.T)

    def _column(self, tx: int) -> FloatArray:
        """RSSI (K,) at every node from ``tx`` at the current positions (a contender's: its column of this
        tick's block, the same numbers)."""
        j = int(self._act_col[tx])
        if j >= 0:
            return self._r_act[:, j]
        col = self._cols.get(tx)
        if col is None:
            col = np.asarray(self.rssi_from(np.array([tx]), self._floor), dtype=np.float64).reshape(-1)
            self._cols[tx] = col
        return col

    def collision_probability(self, tx: int, rx: ArrayLike, frame_s: float) -> FloatArray:
        """Probability (R,) that a frame of ``frame_s`` from ``tx`` is destroyed at each receiver ``rx`` (R,)
        by a hidden transmission of the contenders (their average duties; see the module docstring)."""
        rx = np.asarray(rx, dtype=np.int64).reshape(-1)
        a = self.active
        if a.size == 0 or rx.size == 0:
            return np.zeros(rx.size)
        # only transmitters some receiver senses (or that are a receiver) can destroy a copy
        is_rx = np.zeros(a.size, dtype=bool)  # contenders that are a receiver
        rc = self._act_col[rx]
        is_rx[rc[rc >= 0]] = True
        cand = np.flatnonzero((self._s_act[rx].any(axis=0) | is_rx) & (a != tx))
        if cand.size == 0:
            return np.zeros(rx.size)
        k = a[cand]
        col = self._column(tx)  # RSSI at every node from tx
        k_senses_s = (col[k] >= self.cca[k]) & (self.dom[k] == self.dom[tx])
        m = overlap_mean(self.duty[k], frame_s, self.mean_frame_s[k], self._s_act[tx, cand], k_senses_s)
        live = m > 0
        if not live.any():
            return np.zeros(rx.size)
        cand, k, m = cand[live], k[live], m[live]
        survive = copy_survives(
            col[rx][:, None], self._r_act[rx[:, None], cand[None, :]], self.noise[rx][:, None],
            self.capture_db, self._s_act[rx[:, None], cand[None, :]], rx[:, None] == k[None, :],
        )  # fmt: skip
        return 1.0 - np.exp(-((~survive) * m[None, :]).sum(axis=1))
