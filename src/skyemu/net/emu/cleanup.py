"""Remove exactly what a run's manifest lists — never anything found by a broad name match.

Order: listed processes (SIGTERM, then SIGKILL; identities checked by start time), processes inside the
run's own cgroups, optionally processes found inside the run's namespaces ("strays"), host-side interfaces,
namespaces, per-node ``/etc/netns/se-<runid>-<node>`` folders, cgroup directories, then the index entry.
Every step is idempotent and skips what is gone. A namespace or interface is only touched if its listed
name carries the run id.

Tombstones: removing the index entry leaves ``<index>/cleaned/<runid>.json`` (run id, manifest path, time,
the listed processes). A namespace that still holds stray processes (not killed: no ``kill_strays``) is
*pinned* first — bind-mounted on ``<index>/cleaned/<runid>/<netns>`` — before its ``/run/netns`` name is
removed, so a later ``cleanup(run_id, kill_strays=True)`` still finds exactly those processes (the pin
holds the namespace itself, so a recycled namespace inode can never be mistaken for it) and then drops the
pin. Tombstones older than :data:`TOMBSTONE_MAX_AGE_S` without pins are pruned.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

from skyemu.net.emu.cgroups import pids_in, remove_cgroup_dirs
from skyemu.net.emu.manifest import (
    RUN_ID_RE,
    Manifest,
    index_path,
    read_index,
    remove_index,
    write_json_atomic,
)
from skyemu.net.emu.procs import ProcIdentity, read_stat, terminate

NETNS_DIR = Path("/run/netns")
ETC_NETNS = "/etc/netns"
TOMBSTONE_DIR = "cleaned"
TOMBSTONE_MAX_AGE_S = 7 * 86400.0


@dataclass
class CleanupReport:
    """What :func:`cleanup` did for one run."""

    run_id: str
    killed: list[int] = field(default_factory=list)
    netns_removed: list[str] = field(default_factory=list)
    interfaces_removed: list[str] = field(default_factory=list)
    cgroups_removed: list[str] = field(default_factory=list)
    strays: list[int] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    already_cleaned: bool = False  #: this report comes from the run's tombstone


def cleanup(
    run_id: str | None = None,
    *,
    index_dir: Path | None = None,
    kill_strays: bool = False,
    timeout_s: float = 2.0,
) -> list[CleanupReport]:
    """Clean one run (``run_id`` given: whatever its manifest lists, even if its owner still runs) or every
    indexed run whose owner process is gone (``run_id=None``). Runs with a live owner are never touched
    by the ``None`` form. ``kill_strays`` also terminates unlisted processes found inside the run's
    namespaces (otherwise they are only reported, and keep their namespace alive anonymously)."""
    index_dir = index_path(index_dir)
    reports = []
    live = set()
    for entry in read_index(index_dir):
        live.add(entry["run_id"])
        rid = entry["run_id"]
        if run_id is not None and rid != run_id:
            continue
        owner = ProcIdentity(int(entry["owner"]["pid"]), int(entry["owner"]["start_time"]))
        if run_id is None and owner.alive():
            continue
        try:
            manifest = Manifest.load(Path(entry["manifest"]))
        except (OSError, ValueError) as e:
            reports.append(
                CleanupReport(rid, errors=[f"manifest unreadable ({e}); index {entry['path']} kept"])
            )
            continue
        if manifest.run_id != rid:
            reports.append(CleanupReport(rid, errors=[f"manifest {manifest.path} belongs to another run"]))
            continue
        reports.append(
            cleanup_manifest(manifest, index_dir=index_dir, kill_strays=kill_strays, timeout_s=timeout_s)
        )
    done = {r.run_id for r in reports}
    for stone in read_tombstones(index_dir):
        rid = stone["run_id"]
        if rid in done or rid in live or (run_id is not None and rid != run_id):
            continue
        rep = cleanup_tombstone(stone, index_dir, kill_strays=kill_strays, timeout_s=timeout_s)
        if run_id is not None or rep.killed or rep.strays or rep.errors or rep.netns_removed:
            reports.append(rep)
    return reports


def cleanup_manifest(
    manifest: Manifest, *, index_dir: Path | None = None, kill_strays: bool = False, timeout_s: float = 2.0
) -> CleanupReport:
    """Remove everything ``manifest`` lists, mark it cleaned and delete its index entry."""
    index_dir = index_path(index_dir)
    rid = manifest.run_id
    d = manifest.data
    rep = CleanupReport(rid)
    me = os.getpid()

    listed = [ProcIdentity(int(p["pid"]), int(p["start_time"])) for p in d["processes"] if p["pid"] != me]
    rep.killed += [p.pid for p in terminate(listed, timeout_s)]
    in_groups = _identities(pids_in([Path(c) for c in d["cgroups"]]) - {me})
    rep.killed += [p.pid for p in terminate(in_groups, timeout_s)]

    namespaces = [n for n in d["netns"] if n.startswith(f"se-{rid}-") and "/" not in n]
    # processes just sent SIGKILL may still be exiting on a loaded host: they are not strays
    doomed = {p.pid for p in listed} | {p.pid for p in in_groups}
    held = {n: _pids_in_netns([NETNS_DIR / n]) - {me} - doomed for n in namespaces}
    settle = time.monotonic() + timeout_s  # members of the killed process groups may still be exiting
    while any(held.values()) and time.monotonic() < settle:
        time.sleep(0.05)
        held = {n: _pids_in_netns([NETNS_DIR / n]) - {me} - doomed for n in namespaces}
    strays = _identities(set().union(*held.values()))
    if kill_strays:
        rep.killed += [p.pid for p in terminate(strays, timeout_s)]
        strays = [p for p in strays if p.alive()]
    rep.strays = [p.pid for p in strays]
    pins = []
    if strays:
        alive = {p.pid for p in strays}
        for n, pids in held.items():
            if pids & alive:
                pin = _pin(index_dir, rid, n, rep)
                if pin is not None:
                    pins.append(pin)

    _remove_host_interfaces(rid, d["interfaces"], rep)
    for name in namespaces:
        path = NETNS_DIR / name
        if not path.exists():
            continue
        try:
            from skyemu.net.emu._libc import umount_detach

            with contextlib.suppress(OSError):
                umount_detach(str(path))
            path.unlink()
            rep.netns_removed.append(name)
        except OSError as e:
            rep.errors.append(f"netns {name}: {e}")
    for f in d.get("files", []):
        if (
            isinstance(f, str)
            and os.path.dirname(f) == ETC_NETNS
            and os.path.basename(f).startswith(f"se-{rid}-")
        ):
            shutil.rmtree(f, ignore_errors=True)
    rep.cgroups_removed = remove_cgroup_dirs(list(d["cgroups"]), timeout_s)
    left = [c for c in d["cgroups"] if os.path.isdir(c)]
    if left:
        rep.errors.append(f"cgroups not removed: {left}")
    with contextlib.suppress(OSError):
        manifest.set_state("cleaned" if not rep.errors and not rep.strays else "partial")
    _write_tombstone(index_dir, rid, manifest, listed, pins, strays, rep)
    remove_index(index_dir, rid)
    return rep


# ------------------------------------------------------------------------------------------ tombstones
def _stone_dir(index_dir: Path) -> Path:
    return index_dir / TOMBSTONE_DIR


def _pin(index_dir: Path, rid: str, netns: str, rep: CleanupReport) -> str | None:
    """Bind-mount ``/run/netns/<netns>`` on the run's tombstone folder; returns the pin path."""
    from skyemu.net.emu._libc import mount
    from skyemu.net.emu.nsexec import MS_BIND

    d = _stone_dir(index_dir) / rid
    pin = d / netns
    try:
        d.mkdir(parents=True, exist_ok=True)
        pin.touch()
        mount(str(NETNS_DIR / netns).encode(), str(pin).encode(), b"none", MS_BIND)
    except OSError as e:
        rep.errors.append(f"cannot keep namespace {netns} for its stray processes ({e})")
        with contextlib.suppress(OSError):
            pin.unlink()
        return None
    return str(pin)


def _write_tombstone(
    index_dir: Path,
    rid: str,
    manifest: Manifest,
    listed: list[ProcIdentity],
    pins: list[str],
    strays: list[ProcIdentity],
    rep: CleanupReport,
) -> None:
    stone = {
        "run_id": rid,
        "manifest": str(manifest.path),
        "cleaned_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "cleaned_unix": time.time(),
        "processes": [p.to_json() for p in listed if p.alive()],
        "strays": [p.to_json() for p in strays],
        "pinned_netns": pins,
    }
    try:
        _stone_dir(index_dir).mkdir(parents=True, exist_ok=True)
        write_json_atomic(_stone_dir(index_dir) / f"{rid}.json", stone)
    except OSError as e:
        rep.errors.append(f"tombstone not written ({e})")


def read_tombstones(index_dir: Path | None = None) -> list[dict[str, object]]:
    """Every readable tombstone of an already cleaned run (oldest pin-free ones are pruned)."""
    index_dir = index_path(index_dir)
    d = _stone_dir(index_dir)
    out = []
    try:
        names = sorted(os.listdir(d))
    except FileNotFoundError:
        return []
    now = time.time()
    for name in names:
        rid = name.removesuffix(".json")
        if not name.endswith(".json") or not RUN_ID_RE.match(rid):
            continue
        with contextlib.suppress(OSError, ValueError):
            with open(d / name) as f:
                stone = json.load(f)
            if stone.get("run_id") != rid:
                continue
            if (
                not stone.get("pinned_netns")
                and now - float(stone.get("cleaned_unix", now)) > TOMBSTONE_MAX_AGE_S
            ):
                os.unlink(d / name)
                continue
            out.append(stone)
    return out


def cleanup_tombstone(
    stone: dict[str, object],
    index_dir: Path | None = None,
    *,
    kill_strays: bool = False,
    timeout_s: float = 2.0,
) -> CleanupReport:
    """Second pass over an already cleaned run: kill its listed processes that are somehow still alive,
    find (and with ``kill_strays`` kill) processes in its pinned namespaces, drop pins left empty."""
    index_dir = index_path(index_dir)
    rid = str(stone["run_id"])
    rep = CleanupReport(rid, already_cleaned=True)
    me = os.getpid()
    recorded = [ProcIdentity(int(p["pid"]), int(p["start_time"])) for p in stone.get("processes", [])]  # type: ignore[union-attr]
    rep.killed += [p.pid for p in terminate([p for p in recorded if p.pid != me], timeout_s)]
    pins = [str(p) for p in stone.get("pinned_netns", [])]  # type: ignore[union-attr]
    d = _stone_dir(index_dir)
    prefix = str(d / rid) + os.sep
    pins = [p for p in pins if p.startswith(prefix)]  # only our own pin folder
    kept = []
    for pin in pins:
        strays = _identities(_pids_in_netns([Path(pin)]) - {me})
        if kill_strays:
            rep.killed += [p.pid for p in terminate(strays, timeout_s)]
            strays = [p for p in strays if p.alive()]
        if strays:
            rep.strays += [p.pid for p in strays]
            kept.append(pin)
            continue
        from skyemu.net.emu._libc import umount_detach

        with contextlib.suppress(OSError):
            umount_detach(pin)
        with contextlib.suppress(FileNotFoundError):
            os.unlink(pin)
        rep.netns_removed.append(os.path.basename(pin))
    if not kept:
        with contextlib.suppress(OSError):
            os.rmdir(d / rid)
    new = {**stone, "pinned_netns": kept, "processes": [p.to_json() for p in recorded if p.alive()]}
    if new != stone:
        try:
            write_json_atomic(d / f"{rid}.json", new)
        except OSError as e:
            rep.errors.append(f"tombstone not updated ({e})")
    return rep


def _identities(pids: set[int]) -> list[ProcIdentity]:
    out = []
    for pid in sorted(pids):
        st = read_stat(pid)
        if st is not None:
            out.append(ProcIdentity(pid, st[1]))
    return out


def _pids_in_netns(paths: list[Path]) -> set[int]:
    """Pids whose network namespace is one of those bound at ``paths`` (compared by nsfs device + inode)."""
    keys = set()
    for n in paths:
        with contextlib.suppress(OSError):
            st = os.stat(n)
            keys.add((st.st_dev, st.st_ino))
    if not keys:
        return set()
    out = set()
    for ent in os.listdir("/proc"):
        if ent.isdigit():
            with contextlib.suppress(OSError):
                st = os.stat(f"/proc/{ent}/ns/net")
                if (st.st_dev, st.st_ino) in keys:
                    out.add(int(ent))
    return out


def _remove_host_interfaces(rid: str, interfaces: list[dict[str, object]], rep: CleanupReport) -> None:
    """Delete listed interfaces that (still) live in the host namespace under their run-id name."""
    names = set()
    for itf in interfaces:
        for key in ("host_name", "name"):
            n = itf.get(key)
            if (
                isinstance(n, str)
                and n.startswith(f"se{rid}")
                and (key == "host_name" or itf.get("netns") is None)
            ):
                names.add(n)
    if not names:
        return
    from pyroute2 import IPRoute

    with IPRoute() as ipr:
        for n in sorted(names):
            idx = ipr.link_lookup(ifname=n)
            if not idx:
                continue
            try:
                ipr.link("del", index=idx[0])  # pyright: ignore[reportIndexIssue]
                rep.interfaces_removed.append(n)
            except Exception as e:  # netlink errors come in several classes
                rep.errors.append(f"interface {n}: {e}")
