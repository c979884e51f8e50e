"""Process identity that survives pid reuse: ``(pid, start_time)`` read from ``/proc/<pid>/stat``."""

from __future__ import annotations

import contextlib
import os
import signal
import time
from dataclasses import dataclass


@dataclass(frozen=True)
class ProcIdentity:
    """A process as ``(pid, start_time)``; ``start_time`` is field 22 of ``/proc/<pid>/stat`` (clock ticks
    since boot), so a recycled pid never matches a recorded identity."""

    pid: int
    start_time: int

    @classmethod
    def of(cls, pid: int) -> ProcIdentity:
        """Identity of the running process ``pid``; raises ``ProcessLookupError`` if it does not exist."""
        st = read_stat(pid)
        if st is None:
            raise ProcessLookupError(pid)
        return cls(pid, st[1])

    @classmethod
    def self(cls) -> ProcIdentity:
        """Identity of the calling process."""
        return cls.of(os.getpid())

    def alive(self) -> bool:
        """True when the same process (not a recycled pid, not a zombie) still runs."""
        st = read_stat(self.pid)
        return st is not None and st[1] == self.start_time and st[0] != "Z"

    def to_json(self) -> dict[str, int]:
        """``{"pid": ..., "start_time": ...}``."""
        return {"pid": self.pid, "start_time": self.start_time}


def read_stat(pid: int) -> tuple[str, int, int] | None:
    """``(state, start_time, pgid)`` of ``pid`` from ``/proc/<pid>/stat``, or None if it is gone."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            data = f.read()
    except (FileNotFoundError, ProcessLookupError):
        return None
    # comm (field 2) may contain spaces and parentheses: split after the last ')'.
    rest = data[data.rindex(b")") + 2 :].split()
    return rest[0].decode(), int(rest[19]), int(rest[2])


def terminate(idents: list[ProcIdentity], timeout_s: float = 2.0) -> list[ProcIdentity]:
    """SIGTERM every still-alive identity (its whole process group when it leads one), wait up to
    ``timeout_s``, then SIGKILL survivors. Returns the identities that were alive and signalled."""
    alive = [p for p in idents if p.alive()]
    for p in alive:
        _signal(p, signal.SIGTERM)
    deadline = time.monotonic() + timeout_s
    pending = list(alive)
    while pending and time.monotonic() < deadline:
        pending = [p for p in pending if p.alive()]
        if pending:
            time.sleep(0.01)
    for p in pending:
        _signal(p, signal.SIGKILL)
    deadline = time.monotonic() + 1.0
    while pending and time.monotonic() < deadline:
        pending = [p for p in pending if p.alive()]
        if pending:
            time.sleep(0.01)
    return alive


def _signal(p: ProcIdentity, sig: int) -> None:
    st = read_stat(p.pid)
    if st is None or st[1] != p.start_time:
        return
    with contextlib.suppress(ProcessLookupError, PermissionError):
        if st[2] == p.pid:  # a group leader we started with start_new_session: signal its group too
            os.killpg(p.pid, sig)
        else:
            os.kill(p.pid, sig)
