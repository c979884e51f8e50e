"""Fixtures for emulation tests: they need root, network namespaces and /dev/net/tun, and always clean up
(fleets down, media stopped, every manifest-listed resource removed) even when a test fails."""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import pytest


def _why_unavailable() -> str | None:
    if os.geteuid() != 0:
        return "needs root (network namespaces, TAP devices)"
    if not os.path.exists("/proc/self/ns/net"):
        return "kernel without network namespaces"
    if not os.path.exists("/dev/net/tun"):
        return "no /dev/net/tun"
    try:
        import pyroute2  # noqa: F401
    except ImportError:
        return "pyroute2 not installed (pip install pyroute2)"
    return None


REASON = _why_unavailable()


@pytest.fixture(scope="session", autouse=True)
def private_run_index(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """Every run, cleanup and ``skyemu`` subprocess of these tests indexes its runs (and leaves its
    tombstones) in a private folder (``$SKYEMU_RUN_INDEX``), never in the host's ``/run/skyemu``."""
    from skyemu.net.emu.manifest import INDEX_ENV

    d = tmp_path_factory.mktemp("run-index")
    old = os.environ.get(INDEX_ENV)
    os.environ[INDEX_ENV] = str(d)
    try:
        yield d
    finally:
        if old is None:
            os.environ.pop(INDEX_ENV, None)
        else:
            os.environ[INDEX_ENV] = old


needs_netns = pytest.mark.skipif(REASON is not None, reason=REASON or "")
needs_ping = pytest.mark.skipif(shutil.which("ping") is None, reason="ping not installed (iputils-ping)")


class Emu:
    """Creates fleets and media on one run and tears all of them down."""

    def __init__(self, run: Any) -> None:
        self.run = run
        self.fleets: list[Any] = []
        self.handles: list[Any] = []

    def fleet(self, names: Sequence[str], **kw: Any) -> Any:
        from skyemu.net.emu import Fleet, NodeSpec

        specs = [n if isinstance(n, NodeSpec) else NodeSpec(n) for n in names]
        f = Fleet(self.run, specs, **kw)
        self.fleets.append(f)
        return f.up()

    def medium(self, fleet: Any, links: Any, config: Any = None, mode: str = "process") -> Any:
        from skyemu.net.emu import Medium

        h = Medium(fleet.tap_fds, fleet.macs, links, config).start(mode, self.run.manifest)
        self.handles.append(h)
        return h

    def close(self) -> None:
        for h in self.handles:
            h.stop()
        for f in self.fleets:
            f.down()
        self.run.close()


@pytest.fixture
def emu(tmp_path: Path) -> Iterator[Emu]:
    """A fresh run in ``tmp_path`` with helpers; everything is removed afterwards."""
    if REASON is not None:
        pytest.skip(REASON)
    from skyemu.net.emu import Run

    e = Emu(Run.create(tmp_path / "run"))
    try:
        yield e
    finally:
        e.close()


def ping(
    fleet: Any, src: int, dst_ip: str, count: int, interval: float = 0.01, *extra: str
) -> dict[str, Any]:
    """Run ping inside node ``src``; returns ``{"sent", "received", "loss", "rtts_ms"}``."""
    import subprocess

    p = fleet.exec(
        src,
        ["ping", "-n", "-c", str(count), "-i", str(interval), "-W", "1", *extra, dst_ip],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    out = p.communicate(timeout=count * interval + 30)[0]
    rtts = [float(line.split("time=")[1].split()[0]) for line in out.splitlines() if "time=" in line]
    sent = count
    received = len(rtts)
    return {"sent": sent, "received": received, "loss": 1 - received / sent, "rtts_ms": rtts, "out": out}
