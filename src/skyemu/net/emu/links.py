"""The link table the caller pushes to the medium, and the per-link counters the medium publishes.

Both live in anonymous shared memory (``mmap(-1, MAP_SHARED)``), so a medium started in a forked process
sees every :meth:`LinkTable.update` and the caller sees its counters; no file or ``/dev/shm`` name is
created. Arrays are indexed ``[src, dst]`` by node index; the diagonal is ignored.

Link table fields (all shape ``(N, N)``):

* ``per`` — packet error probability per transmission attempt, in [0, 1];
* ``rate_mbit_s`` — PHY rate used for airtime (Mbit/s);
* ``delay_s`` — base propagation (plus any fixed extra) delay, seconds;
* ``reachable`` — False ⇒ unicast to ``dst`` always fails (after all retries);
* ``cca`` — ``dst`` hears ``src`` (carrier sense): ``dst`` defers while ``src`` transmits, and broadcast /
  multicast reaches only these nodes;
* ``rssi_dbm`` — power of ``src``'s signal at ``dst`` (dBm): signal and interference for the collision
  (SINR) test of overlapping transmissions (default 0 dBm everywhere: every collision is decided by the
  capture margin alone);
* ``wired`` — unicast ``src → dst`` is a cable (base-station backhaul): it neither takes nor senses airtime
  and never collides (its ``rate_mbit_s`` still gives its serialisation time).

Updates are published with a sequence counter (seqlock): the writer makes it odd, writes, makes it even;
the medium copies the table only when the counter changed and retries a torn copy.
"""

from __future__ import annotations

import mmap
from typing import Any

import numpy as np

_TABLE_FIELDS: tuple[tuple[str, Any], ...] = (
    ("per", np.float64),
    ("rate_mbit_s", np.float64),
    ("delay_s", np.float64),
    ("reachable", np.bool_),
    ("cca", np.bool_),
    ("rssi_dbm", np.float64),
    ("wired", np.bool_),
)
COUNTER_NAMES = ("tx", "rx", "lost", "dropped_queue", "bytes", "attempts", "collided")


def _carve(n: int, specs: list[tuple[str, Any, tuple[int, ...]]]) -> tuple[mmap.mmap, dict[str, np.ndarray]]:
    sizes = [(name, np.dtype(dt), shape) for name, dt, shape in specs]
    total = sum(-(-dt.itemsize * int(np.prod(shape)) // 8) * 8 for _, dt, shape in sizes)
    buf = mmap.mmap(-1, max(total, 8), flags=mmap.MAP_SHARED, prot=mmap.PROT_READ | mmap.PROT_WRITE)
    arrays: dict[str, np.ndarray] = {}
    off = 0
    for name, dt, shape in sizes:
        count = int(np.prod(shape))
        arrays[name] = np.frombuffer(buf, dtype=dt, count=count, offset=off).reshape(shape)
        off += -(-dt.itemsize * count // 8) * 8
    return buf, arrays


class LinkTable:
    """Per-pair link state for ``n`` nodes (see module docstring), updatable at any time (e.g. 20 Hz)."""

    def __init__(
        self,
        n: int,
        *,
        per: float = 0.0,
        rate_mbit_s: float = 54.0,
        delay_s: float = 0.0,
        reachable: bool = True,
        cca: bool = True,
        rssi_dbm: float = 0.0,
        wired: bool = False,
    ) -> None:
        self.n = n
        specs = [("seq", np.int64, (1,))] + [(f, dt, (n, n)) for f, dt in _TABLE_FIELDS]
        self._buf, a = _carve(n, specs)
        self._seq = a.pop("seq")
        self._a = a
        self.update(per=per, rate_mbit_s=rate_mbit_s, delay_s=delay_s, reachable=reachable, cca=cca,
                    rssi_dbm=rssi_dbm, wired=wired)  # fmt: skip

    @classmethod
    def ideal(cls, n: int) -> LinkTable:
        """No loss, 10⁶ Mbit/s, no delay, everyone reaches and hears everyone."""
        return cls(n, per=0.0, rate_mbit_s=1e6, delay_s=0.0)

    @property
    def generation(self) -> int:
        """Sequence counter (even when stable; increases by 2 per update)."""
        return int(self._seq[0])

    def update(self, **fields: Any) -> int:
        """Replace any of the fields (``per``, ``rate_mbit_s``, ``delay_s``, ``reachable``, ``cca``,
        ``rssi_dbm``, ``wired``) with a scalar or an ``(N, N)`` array (broadcast); others keep their value.
        Returns the new generation."""
        unknown = set(fields) - {f for f, _ in _TABLE_FIELDS}
        if unknown:
            raise KeyError(f"unknown link fields: {sorted(unknown)}")
        vals = {
            k: np.broadcast_to(np.asarray(v, dtype=self._a[k].dtype), (self.n, self.n))
            for k, v in fields.items()
            if v is not None
        }
        if "per" in vals and (np.any(vals["per"] < 0) or np.any(vals["per"] > 1)):
            raise ValueError("per must lie in [0, 1]")
        self._seq[0] += 1
        for k, v in vals.items():
            self._a[k][...] = v
        self._seq[0] += 1
        return self.generation

    def array(self, field: str) -> np.ndarray:
        """A copy of one field."""
        return self._a[field].copy()

    def read_arrays(
        self, out: dict[str, np.ndarray] | None = None
    ) -> tuple[int, dict[str, np.ndarray]] | None:
        """A consistent copy of every field as ``(N, N)`` arrays, with its generation, or None if an update
        was in progress (call again). ``out`` (arrays from an earlier call) is filled in place: no new
        memory, no page faults (at 400 nodes the copy is ~9 MB)."""
        g = int(self._seq[0])
        if g & 1:
            return None
        if out is None:
            out = {k: v.copy() for k, v in self._a.items()}
        else:
            for k, v in self._a.items():
                np.copyto(out[k], v)
        if int(self._seq[0]) != g:
            return None
        return g, out

    def read(self) -> tuple[int, dict[str, list[list[Any]]]] | None:
        """A consistent copy as nested Python lists (fast per-frame indexing), with its generation, or
        None if an update was in progress (call again)."""
        g = int(self._seq[0])
        if g & 1:
            return None
        out = {k: v.tolist() for k, v in self._a.items()}
        if int(self._seq[0]) != g:
            return None
        return g, out


class LinkCounters:
    """Per-link counters ``(N, N)`` int64 — ``tx`` (frames offered for dst; a broadcast counts once per
    hearing node), ``rx`` (delivered), ``lost`` (PER / unreachable after all attempts), ``dropped_queue``
    (tail drop), ``bytes`` (delivered), ``attempts``, ``collided`` (copies lost to an overlapping
    transmission at that receiver; a collided unicast frame is retried, so it may still be delivered) —
    plus per-node ``unknown_dst`` (unicast to a MAC that is no node). Written by the medium (published
    every ``counters_flush_s``), read by anyone."""

    def __init__(self, n: int) -> None:
        self.n = n
        specs: list[tuple[str, Any, tuple[int, ...]]] = [(c, np.int64, (n, n)) for c in COUNTER_NAMES]
        specs.append(("unknown_dst", np.int64, (n,)))
        self._buf, self._a = _carve(n, specs)

    def add(self, updates: dict[tuple[int, int], list[int]], unknown: list[int]) -> None:
        """Add local increments ``{(src, dst): [tx, rx, lost, dropped_queue, bytes, attempts, collided]}``."""
        if updates:
            keys = np.array(list(updates.keys()), dtype=np.intp)
            vals = np.array(list(updates.values()), dtype=np.int64)
            for k, name in enumerate(COUNTER_NAMES):
                np.add.at(self._a[name], (keys[:, 0], keys[:, 1]), vals[:, k])
        if any(unknown):
            self._a["unknown_dst"] += np.asarray(unknown, dtype=np.int64)

    def snapshot(self) -> dict[str, np.ndarray]:
        """Copies of every counter array."""
        return {k: v.copy() for k, v in self._a.items()}

    def __getitem__(self, name: str) -> np.ndarray:
        return self._a[name].copy()
