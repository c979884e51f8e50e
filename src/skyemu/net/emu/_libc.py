"""Thin ctypes wrappers for the few Linux calls Python 3.11 lacks: setns, timerfd, prctl, mount."""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import struct

CLONE_NEWNET = 0x40000000
CLOCK_MONOTONIC = 1
TFD_NONBLOCK = os.O_NONBLOCK
TFD_CLOEXEC = os.O_CLOEXEC
TFD_TIMER_ABSTIME = 1
PR_SET_PDEATHSIG = 1
MNT_DETACH = 2

_libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


class _Itimerspec(ctypes.Structure):
    _fields_ = [("it_interval", _Timespec), ("it_value", _Timespec)]


_libc.timerfd_create.argtypes = [ctypes.c_int, ctypes.c_int]
_libc.timerfd_settime.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.POINTER(_Itimerspec), ctypes.c_void_p]
_libc.setns.argtypes = [ctypes.c_int, ctypes.c_int]
_libc.prctl.argtypes = [ctypes.c_int, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong]
_libc.umount2.argtypes = [ctypes.c_char_p, ctypes.c_int]
_libc.unshare.argtypes = [ctypes.c_int]
_libc.mount.argtypes = [ctypes.c_char_p, ctypes.c_char_p, ctypes.c_char_p, ctypes.c_ulong, ctypes.c_void_p]


def _check(ret: int, what: str) -> int:
    if ret < 0:
        err = ctypes.get_errno()
        raise OSError(err, f"{what}: {os.strerror(err)}")
    return ret


def setns(fd: int, nstype: int = CLONE_NEWNET) -> None:
    """Move the *calling thread* into the namespace referred to by ``fd``."""
    _check(_libc.setns(fd, nstype), "setns")


def unshare(flags: int) -> None:
    """Detach the calling thread from the namespaces in ``flags`` (e.g. a new network namespace)."""
    _check(_libc.unshare(flags), "unshare")


def mount(source: bytes, target: bytes, fstype: bytes, flags: int) -> None:
    """``mount(2)`` without data."""
    _check(_libc.mount(source, target, fstype, flags, None), f"mount({target.decode()})")


def set_parent_death_signal(sig: int) -> None:
    """Ask the kernel to send ``sig`` to this process when the thread that forked it exits."""
    _check(_libc.prctl(PR_SET_PDEATHSIG, sig, 0, 0, 0), "prctl(PR_SET_PDEATHSIG)")


def umount_detach(path: str) -> None:
    """Lazily unmount ``path`` (``umount2(path, MNT_DETACH)``)."""
    _check(_libc.umount2(path.encode(), MNT_DETACH), f"umount2({path})")


class TimerFd:
    """A non-blocking ``CLOCK_MONOTONIC`` timerfd armed with absolute deadlines in seconds.

    ``time.monotonic()`` reads the same clock, so deadlines computed from it can be passed directly.
    """

    def __init__(self) -> None:
        self.fd = _check(_libc.timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC), "timerfd_create")
        self._spec = _Itimerspec()
        self._ptr = ctypes.byref(self._spec)
        self.armed_at: float | None = None

    def arm(self, deadline_s: float) -> None:
        """Fire once at the absolute monotonic time ``deadline_s`` (seconds)."""
        sec = int(deadline_s)
        nsec = int((deadline_s - sec) * 1e9)
        if sec == 0 and nsec == 0:
            nsec = 1  # an all-zero value would disarm the timer
        self._spec.it_value.tv_sec = sec
        self._spec.it_value.tv_nsec = nsec
        _check(_libc.timerfd_settime(self.fd, TFD_TIMER_ABSTIME, self._ptr, None), "timerfd_settime")
        self.armed_at = deadline_s

    def drain(self) -> int:
        """Consume the expiration count (0 if none is pending)."""
        try:
            return struct.unpack("Q", os.read(self.fd, 8))[0]
        except BlockingIOError:
            return 0

    def close(self) -> None:
        """Close the descriptor."""
        os.close(self.fd)
