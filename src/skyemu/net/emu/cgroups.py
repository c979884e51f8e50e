"""Optional per-node CPU and memory limits with cgroups (v2 unified, or v1 controllers on hybrid hosts).

Layout: ``<controller parent>/skyemu-<runid>/<node>``.

* cgroup v2 (``cgroup2`` with ``cpu`` and ``memory`` available): parent = the hierarchy root (a v2 group
  that holds processes cannot delegate controllers to children, so the owner's own group is not used);
  limits ``cpu.max`` = ``"<quota> 100000"`` and ``memory.max``.
* cgroup v1 (hybrid hosts, where the unified hierarchy has no controllers): ``cpu`` and ``memory``
  hierarchies, each parent = the owner's own group in that hierarchy (so limits imposed on the owner keep
  applying); limits ``cpu.cfs_quota_us`` / ``cpu.cfs_period_us`` and ``memory.limit_in_bytes``.

:func:`detect_cgroups` says which one exists and, when neither does, why (``CgroupSupport.reason``).
"""

from __future__ import annotations

import contextlib
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

from skyemu.net.emu.manifest import Manifest, cgroup_name

CPU_PERIOD_US = 100_000


@dataclass(frozen=True)
class CgroupSupport:
    """What this host offers. ``version`` 2, 1, or 0 (unsupported, see ``reason``); ``cpu_parent`` and
    ``memory_parent`` are the directories under which run groups are created (None = controller missing)."""

    version: int
    cpu_parent: Path | None = None
    memory_parent: Path | None = None
    reason: str = ""

    @property
    def available(self) -> bool:
        """True when at least one of cpu / memory can be limited."""
        return self.version > 0 and (self.cpu_parent is not None or self.memory_parent is not None)


def _mounts() -> list[tuple[str, str, set[str]]]:
    """(fstype, mount point, super options) for every cgroup / cgroup2 mount."""
    out = []
    with open("/proc/self/mountinfo") as f:
        for line in f:
            pre, _, post = line.partition(" - ")
            fields = pre.split()
            fstype, _src, superopts = post.split()[:3]
            if fstype in ("cgroup", "cgroup2"):
                out.append((fstype, fields[4], set(superopts.split(","))))
    return out


def _own_groups() -> dict[str, str]:
    """Controller (or "" for v2) → the calling process's group path, from ``/proc/self/cgroup``."""
    out: dict[str, str] = {}
    with open("/proc/self/cgroup") as f:
        for line in f:
            _hid, ctrls, path = line.rstrip("\n").split(":", 2)
            for c in ctrls.split(",") if ctrls else [""]:
                out[c] = path
    return out


def detect_cgroups() -> CgroupSupport:
    """Detect cgroup v2 (preferred when it has cpu and memory) or v1 cpu / memory controllers."""
    if os.geteuid() != 0:
        return CgroupSupport(0, reason="not root: cannot create cgroups")
    try:
        mounts = _mounts()
        own = _own_groups()
    except OSError as e:
        return CgroupSupport(0, reason=f"cannot read cgroup mounts: {e}")
    for fstype, mnt, _opts in mounts:
        if fstype != "cgroup2":
            continue
        try:
            ctrls = set(Path(mnt, "cgroup.controllers").read_text().split())
        except OSError:
            continue
        if {"cpu", "memory"} & ctrls:
            root = Path(mnt)
            return CgroupSupport(
                2,
                cpu_parent=root if "cpu" in ctrls else None,
                memory_parent=root if "memory" in ctrls else None,
            )
    parents: dict[str, Path] = {}
    for fstype, mnt, opts in mounts:
        if fstype != "cgroup":
            continue
        for ctrl in ("cpu", "memory"):
            if ctrl in opts and ctrl not in parents:
                parents[ctrl] = Path(mnt) / own.get(ctrl, "/").lstrip("/")
    if parents:
        return CgroupSupport(1, cpu_parent=parents.get("cpu"), memory_parent=parents.get("memory"))
    return CgroupSupport(0, reason="no cgroup v2 with cpu/memory and no v1 cpu/memory hierarchy mounted")


@dataclass
class NodeCgroup:
    """The cgroup directories of one node (one per controller hierarchy; one for v2)."""

    name: str
    dirs: list[Path] = field(default_factory=list)

    def add(self, pid: int) -> None:
        """Move ``pid`` into the node's groups."""
        for d in self.dirs:
            (d / "cgroup.procs").write_text(str(pid))

    def procs_files(self) -> list[str]:
        """The ``cgroup.procs`` paths (a process joins by writing its pid to each)."""
        return [str(d / "cgroup.procs") for d in self.dirs]

    def pids(self) -> set[int]:
        """Pids currently in any of the node's groups."""
        return pids_in(self.dirs)


def pids_in(dirs: list[Path]) -> set[int]:
    """Pids listed in ``cgroup.procs`` of every existing directory in ``dirs``."""
    out: set[int] = set()
    for d in dirs:
        with contextlib.suppress(OSError):
            out.update(int(x) for x in (d / "cgroup.procs").read_text().split())
    return out


class RunCgroups:
    """Creates ``skyemu-<runid>/<node>`` groups with limits, recording each directory in the manifest
    before it is made."""

    def __init__(self, support: CgroupSupport, manifest: Manifest) -> None:
        if not support.available:
            raise RuntimeError(f"cgroups unavailable: {support.reason}")
        self.support = support
        self.manifest = manifest
        self._run_dirs: dict[str, Path] = {}

    def _run_dir(self, ctrl: str, parent: Path) -> Path:
        if ctrl not in self._run_dirs:
            d = parent / cgroup_name(self.manifest.run_id)
            self.manifest.record(cgroups=[str(d)])
            d.mkdir(exist_ok=True)
            if self.support.version == 2:
                wanted = [
                    c
                    for c, p in (("cpu", self.support.cpu_parent), ("memory", self.support.memory_parent))
                    if p is not None
                ]
                _enable_controllers(parent, wanted)
                _enable_controllers(d, wanted)
            self._run_dirs[ctrl] = d
        return self._run_dirs[ctrl]

    def node(self, name: str, cpu: float | None = None, memory_mb: float | None = None) -> NodeCgroup:
        """Create the node's group(s): ``cpu`` in cores (0.5 = half a core), ``memory_mb`` in MiB."""
        sup = self.support
        cg = NodeCgroup(name)
        if cpu is not None and sup.cpu_parent is None:
            raise RuntimeError("no cpu controller available")
        if memory_mb is not None and sup.memory_parent is None:
            raise RuntimeError("no memory controller available")
        quota = int(cpu * CPU_PERIOD_US) if cpu is not None else None
        mem = int(memory_mb * 2**20) if memory_mb is not None else None
        if sup.version == 2:
            parent = sup.cpu_parent or sup.memory_parent
            assert parent is not None
            d = self._make(self._run_dir("v2", parent) / name)
            if quota is not None:
                (d / "cpu.max").write_text(f"{quota} {CPU_PERIOD_US}")
            if mem is not None:
                (d / "memory.max").write_text(str(mem))
            cg.dirs.append(d)
            return cg
        if quota is not None and sup.cpu_parent is not None:
            d = self._make(self._run_dir("cpu", sup.cpu_parent) / name)
            (d / "cpu.cfs_period_us").write_text(str(CPU_PERIOD_US))
            (d / "cpu.cfs_quota_us").write_text(str(quota))
            cg.dirs.append(d)
        if mem is not None and sup.memory_parent is not None:
            d = self._make(self._run_dir("memory", sup.memory_parent) / name)
            (d / "memory.limit_in_bytes").write_text(str(mem))
            cg.dirs.append(d)
        return cg

    def _make(self, d: Path) -> Path:
        self.manifest.record(cgroups=[str(d)])
        d.mkdir(exist_ok=True)
        return d


def _enable_controllers(d: Path, ctrls: list[str]) -> None:
    have = set((d / "cgroup.subtree_control").read_text().split())
    missing = [c for c in ctrls if c not in have]
    if missing:
        (d / "cgroup.subtree_control").write_text(" ".join(f"+{c}" for c in missing))


def remove_cgroup_dirs(dirs: list[str], timeout_s: float = 2.0) -> list[str]:
    """``rmdir`` each directory, deepest first, retrying while the kernel still holds exiting tasks; a
    directory that still has child groups (e.g. another fleet of the run) is left alone. Returns the
    directories removed."""
    removed = []
    for d in sorted(dirs, key=lambda p: p.count("/"), reverse=True):
        try:
            if any(e.is_dir() for e in os.scandir(d)):
                continue
        except FileNotFoundError:
            continue
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                os.rmdir(d)
                removed.append(d)
                break
            except FileNotFoundError:
                break
            except OSError:
                if time.monotonic() > deadline:
                    break
                time.sleep(0.01)
    return removed
