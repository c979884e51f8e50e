"""Create and enter named network namespaces on a helper thread, without forking.

``setns`` / ``unshare(CLONE_NEWNET)`` affect only the calling thread, so one short-lived thread can create
(or visit) many namespaces in turn and run Python code inside each: write per-namespace sysctls, open a
TAP (created in that namespace), open netlink sockets bound to it. Named namespaces follow iproute2's
convention: a bind mount of the thread's ``ns/net`` on ``/run/netns/<name>`` (``/run/netns`` made a shared
mount so ``ip netns exec`` sees them).
"""

from __future__ import annotations

import contextlib
import errno
import os
import threading
from collections.abc import Callable, Iterable
from typing import TypeVar

from skyemu.net.emu._libc import CLONE_NEWNET, setns, unshare
from skyemu.net.emu._libc import mount as _mount

NETNS_DIR = "/run/netns"
MS_BIND = 4096
MS_REC = 16384
MS_SHARED = 1 << 20
T = TypeVar("T")


def _prepare_netns_dir() -> None:
    """Make ``/run/netns`` exist and be a shared mount (as ``ip netns add`` does)."""
    with contextlib.suppress(FileExistsError):
        os.makedirs(NETNS_DIR, mode=0o755)
    try:
        _mount(b"", NETNS_DIR.encode(), b"none", MS_SHARED | MS_REC)
    except OSError as e:
        if e.errno != errno.EINVAL:
            raise
        _mount(NETNS_DIR.encode(), NETNS_DIR.encode(), b"none", MS_BIND | MS_REC)
        _mount(b"", NETNS_DIR.encode(), b"none", MS_SHARED | MS_REC)


def _create_here(name: str) -> None:
    """Give the calling thread a new network namespace and bind it to ``/run/netns/<name>``."""
    path = f"{NETNS_DIR}/{name}"
    os.close(os.open(path, os.O_RDONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0))
    try:
        unshare(CLONE_NEWNET)
        _mount(b"/proc/thread-self/ns/net", path.encode(), b"none", MS_BIND)
    except OSError:
        with contextlib.suppress(OSError):
            os.unlink(path)
        raise


def _enter_here(name: str) -> None:
    fd = os.open(f"{NETNS_DIR}/{name}", os.O_RDONLY | os.O_CLOEXEC)
    try:
        setns(fd, CLONE_NEWNET)
    finally:
        os.close(fd)


def _on_thread(names: list[str], enter: Callable[[str], None], fn: Callable[[str], T]) -> dict[str, T]:
    results: dict[str, T] = {}
    errors: list[BaseException] = []

    def worker() -> None:
        try:
            for name in names:
                enter(name)
                results[name] = fn(name)
        except BaseException as e:  # re-raised in the caller below
            errors.append(e)

    t = threading.Thread(target=worker, name="skyemu-netns", daemon=True)
    t.start()
    t.join()
    if errors:
        raise errors[0]
    return results


def in_netns(names: Iterable[str], fn: Callable[[str], T]) -> dict[str, T]:
    """Call ``fn(name)`` with a helper thread inside each existing namespace ``name`` in turn; returns
    ``{name: result}``. The first exception raised is re-raised in the caller."""
    return _on_thread(list(names), _enter_here, fn)


def in_new_netns(names: Iterable[str], fn: Callable[[str], T]) -> dict[str, T]:
    """Create each namespace ``name`` (it must not exist) and call ``fn(name)`` inside it on a helper
    thread; stops at the first error (namespaces made so far stay, for the caller to remove)."""
    _prepare_netns_dir()
    return _on_thread(list(names), _create_here, fn)


def remove_netns(name: str) -> bool:
    """Unmount and unlink ``/run/netns/<name>``; True if it existed. The kernel destroys the namespace
    (and its interfaces) asynchronously once nothing else refers to it."""
    from skyemu.net.emu._libc import umount_detach

    path = f"{NETNS_DIR}/{name}"
    if not os.path.exists(path):
        return False
    with contextlib.suppress(OSError):
        umount_detach(path)
    with contextlib.suppress(FileNotFoundError):
        os.unlink(path)
    return True


def write_sysctl(key: str, value: str) -> None:
    """Write ``value`` to ``/proc/sys/<key with dots as slashes>`` of the calling thread's namespace."""
    with open("/proc/sys/" + key.replace(".", "/"), "w") as f:
        f.write(value)


__all__ = ["NETNS_DIR", "in_netns", "in_new_netns", "remove_netns", "write_sysctl"]
