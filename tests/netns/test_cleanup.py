"""Crash recovery: a SIGKILLed run leaves a manifest from which ``cleanup`` removes exactly what it made."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path

import pytest

from conftest import REASON, Emu, needs_netns, ping
from skyemu.net.emu.manifest import index_path

pytestmark = needs_netns

SRC = str(Path(__file__).resolve().parents[2] / "src")

CHILD = textwrap.dedent("""
    import sys, time
    from skyemu.net.emu import Fleet, LinkTable, Medium, NodeSpec, Run
    from skyemu.net.emu.cgroups import detect_cgroups

    cpu = 0.5 if detect_cgroups().cpu_parent is not None else None
    run = Run.create(sys.argv[1])
    f = Fleet(run, [NodeSpec("bs", base_station=True), NodeSpec("u1", cpu=cpu), NodeSpec("u2")]).up()
    f.add_uplink("bs")
    Medium(f.tap_fds, f.macs, LinkTable(3)).start("process", run.manifest)
    f.exec("u1", ["sleep", "600"])
    f.exec("u2", ["sh", "-c", "sleep 600 & sleep 600"])
    print(run.run_id, flush=True)
    time.sleep(600)
""")


def _start_child(run_dir: Path) -> tuple[subprocess.Popen[str], str]:
    env = {**os.environ, "PYTHONPATH": SRC}
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(run_dir)], stdout=subprocess.PIPE, text=True, env=env
    )
    assert child.stdout is not None
    rid = child.stdout.readline().strip()
    if not rid:
        child.kill()
        child.wait()
        from skyemu.net.emu import cleanup

        with contextlib.suppress(OSError, ValueError, KeyError):  # remove whatever it made before failing
            cleanup(json.loads((run_dir / "manifest.json").read_text())["run_id"])
        pytest.fail("child did not create its run")
    return child, rid


def _alive(pid: int, start_time: int) -> bool:
    from skyemu.net.emu.procs import ProcIdentity

    return ProcIdentity(pid, start_time).alive()


@pytest.fixture
def killed_run(tmp_path: Path) -> Iterator[tuple[str, Path]]:
    """``(run_id, manifest path)`` of a run whose owner was SIGKILLed after creating nodes, an uplink, a
    medium and node processes; removed in any case at the end."""
    from skyemu.net.emu import cleanup

    if REASON is not None:
        pytest.skip(REASON)
    child, rid = _start_child(tmp_path / "crashed")
    try:
        child.send_signal(signal.SIGKILL)
        child.wait()
        yield rid, tmp_path / "crashed" / "manifest.json"
    finally:
        cleanup(rid)


def test_cleanup_after_sigkill_removes_everything(killed_run: tuple[str, Path]) -> None:
    from pyroute2 import IPRoute

    from skyemu.net.emu import cleanup

    rid, path = killed_run
    m = json.loads(path.read_text())
    node_procs = [p for p in m["processes"] if p["node"]]
    assert len(m["netns"]) == 3 and len(node_procs) == 2
    assert all(os.path.exists(f"/run/netns/{n}") for n in m["netns"])  # survived the crash
    assert all(_alive(p["pid"], p["start_time"]) for p in node_procs)
    uplink = [i["name"] for i in m["interfaces"] if i["netns"] is None]
    assert uplink and uplink[0].startswith(f"se{rid}")

    reports = {r.run_id: r for r in cleanup()}  # owner gone -> cleaned without naming it
    rep = reports[rid]
    assert not rep.errors and not rep.strays, rep
    assert sorted(rep.netns_removed) == sorted(m["netns"])
    assert not any(os.path.exists(f"/run/netns/{n}") for n in m["netns"])
    assert not any(_alive(p["pid"], p["start_time"]) for p in m["processes"])
    with IPRoute() as host:
        assert not host.link_lookup(ifname=uplink[0])
    assert not any(os.path.isdir(c) for c in m["cgroups"])
    assert not os.path.exists(index_path() / f"{rid}.json")
    assert json.loads(path.read_text())["state"] == "cleaned"


def test_cleanup_never_touches_another_live_run(emu: Emu, killed_run: tuple[str, Path]) -> None:
    from skyemu.net.emu import LinkTable, cleanup

    rid, path = killed_run
    m = json.loads(path.read_text())
    mine = emu.fleet(["x", "y"])
    emu.medium(mine, LinkTable(2))
    sleeper = mine.exec("x", ["sleep", "60"])
    reports = cleanup()  # cleans the dead run only
    assert rid in {r.run_id for r in reports}
    assert emu.run.run_id not in {r.run_id for r in reports}
    (again,) = cleanup(rid)  # gone from the index: only its tombstone answers, with nothing left to do
    assert again.already_cleaned and not again.killed and not again.strays and not again.netns_removed
    assert all(os.path.exists(n.netns_path) for n in mine.nodes)
    assert sleeper.poll() is None
    assert os.path.exists(index_path() / f"{emu.run.run_id}.json")
    assert not any(os.path.exists(f"/run/netns/{n}") for n in m["netns"])
    if shutil.which("ping"):
        assert ping(mine, 0, mine[1].ip, 3, 0.05)["loss"] == 0  # the live run still works


def test_cleanup_by_id_leaves_other_runs(emu: Emu, killed_run: tuple[str, Path]) -> None:
    from skyemu.net.emu import cleanup

    rid, _path = killed_run
    mine = emu.fleet(["x"])
    (rep,) = cleanup(rid)
    assert rep.run_id == rid and len(rep.netns_removed) == 3
    assert os.path.exists(mine[0].netns_path)


STRAY_CHILD = textwrap.dedent("""
    import sys, time
    from skyemu.net.emu import Fleet, NodeSpec, Run

    run = Run.create(sys.argv[1])
    f = Fleet(run, [NodeSpec("bs", base_station=True), NodeSpec("u1")]).up()
    f.exec("u1", ["setsid", "-f", "sleep", "600"])  # leaves the listed process's group and session
    time.sleep(0.3)
    print(run.run_id, flush=True)
    time.sleep(600)
""")


def test_tombstone_lets_a_second_cleanup_kill_strays(tmp_path: Path) -> None:
    """A SIGKILLed run whose app daemonised (own session: not in the manifest, not in a listed group):
    the first cleanup removes the run and reports the stray; a second ``--kill-strays`` cleanup of the
    same run id still finds exactly that process through the tombstone's pinned namespace and kills it."""
    from skyemu.net.emu import cleanup
    from skyemu.net.emu.cleanup import read_tombstones

    if REASON is not None:
        pytest.skip(REASON)
    env = {**os.environ, "PYTHONPATH": SRC}
    child = subprocess.Popen(
        [sys.executable, "-c", STRAY_CHILD, str(tmp_path / "r")], stdout=subprocess.PIPE, text=True, env=env
    )
    assert child.stdout is not None
    rid = child.stdout.readline().strip()
    child.kill()
    child.wait()
    assert rid, "child did not create its run"
    try:
        (first,) = cleanup(rid)
        assert len(first.strays) == 1 and not first.errors, first
        stray = first.strays[0]
        assert b"sleep" in Path(f"/proc/{stray}/cmdline").read_bytes()
        assert not any(n.startswith(f"se-{rid}-") for n in os.listdir("/run/netns"))  # names are gone
        assert not os.path.exists(index_path() / f"{rid}.json")
        stone = next(s for s in read_tombstones() if s["run_id"] == rid)
        assert len(stone["pinned_netns"]) == 1
        (looked,) = cleanup(rid)  # without --kill-strays: found again, left alone
        assert looked.already_cleaned and looked.strays == [stray] and os.path.exists(f"/proc/{stray}")
        (second,) = cleanup(rid, kill_strays=True)
        assert second.already_cleaned and stray in second.killed and not second.strays
        assert (
            not os.path.exists(f"/proc/{stray}")
            or b"sleep" not in Path(f"/proc/{stray}/cmdline").read_bytes()
        )
        stone = next(s for s in read_tombstones() if s["run_id"] == rid)
        assert stone["pinned_netns"] == [] and not os.path.exists(str(index_path() / "cleaned" / rid))
    finally:
        cleanup(rid, kill_strays=True)


@needs_netns
def test_runs_of_the_tests_index_privately_and_leave_no_tombstone_on_the_host(tmp_path: Path) -> None:
    """``$SKYEMU_RUN_INDEX`` (set for every test here) moves the index and the tombstones out of
    ``/run/skyemu``: a run and its cleanup leave nothing in the host's folder."""
    from skyemu.net.emu import INDEX_DIR, Run
    from skyemu.net.emu.cleanup import read_tombstones

    assert index_path() != INDEX_DIR
    run = Run.create(tmp_path / "run")
    rid = run.run_id
    assert (index_path() / f"{rid}.json").exists() and not (INDEX_DIR / f"{rid}.json").exists()
    run.close()
    assert any(s["run_id"] == rid for s in read_tombstones())
    assert (index_path() / "cleaned" / f"{rid}.json").exists()
    assert not (INDEX_DIR / "cleaned" / f"{rid}.json").exists()
