"""Helpers for the campaign tests: run ``skyemu`` in a subprocess, start a private Ray head on free ports."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import pyarrow.parquet as pq
from tests.conftest import SCENARIOS

THIRD = str(SCENARIOS / "third.json")
#: the 2 × 2 × 2-seed grid of the tests: mast height × path-loss exponent × seeds, short runs; shadowing and
#: turbulence on so that seeds matter
GRID = [
    "--param", "world.baseStations[0].mastHeight=30,60",
    "--param", "network.propagation.exp=2.5,3.5",
    "--seeds", "0-1",
    "--duration", "10",
    "--set", "network.propagation.shadowing=true",
    "--set", "network.propagation.shadowingSigma=4",
    "--set", "physics.wind.turbulence.intensity=1.5",
]  # fmt: skip
IGNORE = {"wall_time_s", "realtime_factor", "run_dir"}  #: columns that differ between identical runs


def skyemu(*args: str, **kw) -> subprocess.CompletedProcess:
    """``python -m skyemu ARGS`` → the completed process (text output)."""
    return subprocess.run(
        [sys.executable, "-m", "skyemu", *args], capture_output=True, text=True, timeout=600, **kw
    )


def start(*args: str) -> subprocess.Popen:
    """``python -m skyemu ARGS`` in the background (its own session, output to pipes)."""
    return subprocess.Popen(
        [sys.executable, "-m", "skyemu", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def rows(out: Path) -> list[dict]:
    p = out / "results.parquet"
    return pq.read_table(p).to_pylist() if p.is_file() else []


def children(pid: int) -> list[int]:
    """Direct children of ``pid`` (Linux /proc)."""
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return []
    return [int(x) for x in text.split()]


def wait_gone(pids: list[int], timeout: float = 30.0) -> None:
    """Wait until none of ``pids`` exists (they are children of a process we started)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        alive = [p for p in pids if Path(f"/proc/{p}").exists() and "zombie" not in _state(p)]
        if not alive:
            return
        time.sleep(0.1)
    raise AssertionError(f"processes {pids} still running")


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/status").read_text().split("State:")[1].split("\n")[0].lower()
    except (OSError, IndexError):
        return "zombie"


def free_ports(n: int) -> list[int]:
    """``n`` distinct free TCP ports on loopback (bound together, then released)."""
    socks = []
    try:
        for _ in range(n):
            s = socket.socket()
            s.bind(("127.0.0.1", 0))
            socks.append(s)
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


@contextlib.contextmanager
def ray_head() -> Iterator[str]:
    """A private Ray head (``ray start --head --block``) on free ports in a temporary folder; yields its
    address. Stopped by signalling the ``ray start`` process we started (which stops what it started), then
    its session (only processes it made)."""
    ray = shutil.which("ray", path=str(Path(sys.executable).parent))
    if ray is None:
        raise RuntimeError("the ray command is not installed")
    tmp = tempfile.mkdtemp(prefix="skyray", dir="/tmp")
    p = free_ports(11)
    cmd = [
        ray, "start", "--head", "--block", "--disable-usage-stats", "--include-dashboard=false",
        "--node-ip-address=127.0.0.1", f"--port={p[0]}", f"--object-manager-port={p[1]}",
        f"--node-manager-port={p[2]}",
        f"--dashboard-agent-listen-port={p[4]}", f"--dashboard-agent-grpc-port={p[5]}",
        f"--runtime-env-agent-port={p[6]}", f"--metrics-export-port={p[7]}",
        f"--worker-port-list={p[8]},{p[9]},{p[10]}",
        "--num-cpus=2", "--object-store-memory=100000000", f"--temp-dir={tmp}",
    ]  # fmt: skip
    # Ray >= 2.5x turns token authentication on by default: the head and every client need the same token.
    # A private one in the temporary folder, named by RAY_AUTH_TOKEN_PATH for the head and (through this
    # process's environment) for the programs the test starts while the head is up; older Rays ignore it.
    import secrets

    token = Path(tmp) / "auth_token"
    token.write_text(secrets.token_hex(32))
    token.chmod(0o600)
    saved = os.environ.get("RAY_AUTH_TOKEN_PATH")
    os.environ["RAY_AUTH_TOKEN_PATH"] = str(token)
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
    head = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True, env=env
    )
    address = f"127.0.0.1:{p[0]}"
    try:
        _wait_up(head, address)
        yield address
    finally:
        if saved is None:
            os.environ.pop("RAY_AUTH_TOKEN_PATH", None)
        else:
            os.environ["RAY_AUTH_TOKEN_PATH"] = saved
        head.send_signal(signal.SIGTERM)
        try:
            head.wait(60)
        except subprocess.TimeoutExpired:
            head.kill()
            head.wait(10)
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(head.pid, signal.SIGKILL)  # leftovers of the session we created, if any
        shutil.rmtree(tmp, ignore_errors=True)


def _wait_up(head: subprocess.Popen, address: str, timeout: float = 120.0) -> None:
    host, port = address.split(":")
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if head.poll() is not None:
            raise RuntimeError(f"ray start --head exited {head.returncode}: {head.stdout.read()[-3000:]}")
        with contextlib.suppress(OSError), socket.create_connection((host, int(port)), timeout=1):
            time.sleep(2.0)  # the GCS answers; give the raylet a moment
            return
        time.sleep(0.5)
    raise RuntimeError("the Ray head did not come up in time")
