"""Run identity, the crash-safe run manifest and the index of live runs.

Every name a run creates carries its run id (6 hex characters):

* namespace ``se-<runid>-<node>`` (:func:`netns_name`),
* host-side interface ``se<runid><idx>`` / ``se<runid>u<idx>`` (≤ 15 characters, :func:`host_ifname`),
* cgroup ``skyemu-<runid>/<node>``.

The manifest (``<run_dir>/manifest.json``) lists every namespace, interface, process and cgroup the run
created. It is rewritten atomically (temporary file + ``os.replace``) *before* a resource is created
(write-ahead) or right after a process starts, so a SIGKILLed run leaves a manifest that covers everything
it made; cleanup tolerates listed resources that never came to exist. The index ``/run/skyemu/<runid>.json``
(another folder with ``$SKYEMU_RUN_INDEX``) points to the manifest and names the owner process by
``(pid, start_time)``.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import secrets
import threading
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from skyemu.net.emu.procs import ProcIdentity

INDEX_DIR = Path("/run/skyemu")  #: the host's index of live runs (and tombstones of cleaned ones)
INDEX_ENV = "SKYEMU_RUN_INDEX"  #: environment variable naming another index folder (tests, sandboxes)


def index_path(index_dir: Path | str | None = None) -> Path:
    """The index folder to use: ``index_dir`` if given, else ``$SKYEMU_RUN_INDEX`` if set, else
    ``/run/skyemu``. Runs and cleanups with a private index never see (or leave tombstones in) the host's."""
    if index_dir is not None:
        return Path(index_dir)
    env = os.environ.get(INDEX_ENV)
    return Path(env) if env else INDEX_DIR


MANIFEST_NAME = "manifest.json"
RUN_ID_RE = re.compile(r"^[0-9a-f]{6}$")
_NODE_RE = re.compile(r"[^A-Za-z0-9_.-]")
IFNAMSIZ = 15


def new_run_id(index_dir: Path | None = None) -> str:
    """A fresh 6-hex-character run id not used by any indexed or tombstoned run or existing namespace."""
    index_dir = index_path(index_dir)
    for _ in range(1000):
        rid = secrets.token_hex(3)
        taken = (
            (index_dir / f"{rid}.json").exists()
            or (index_dir / "cleaned" / f"{rid}.json").exists()
            or any(n.startswith(f"se-{rid}-") for n in _listdir(Path("/run/netns")))
        )
        if not taken:
            return rid
    raise RuntimeError("could not draw an unused run id")


def netns_name(run_id: str, node: str) -> str:
    """Namespace name ``se-<runid>-<node>`` (node name sanitised to ``[A-Za-z0-9_.-]``)."""
    return f"se-{run_id}-{_NODE_RE.sub('_', node)}"


def host_ifname(run_id: str, idx: int, kind: str = "") -> str:
    """Host-side interface name ``se<runid><kind><idx>`` (at most 15 characters)."""
    name = f"se{run_id}{kind}{idx}"
    if len(name) > IFNAMSIZ:
        raise ValueError(f"interface name {name!r} longer than {IFNAMSIZ} characters")
    return name


def cgroup_name(run_id: str) -> str:
    """Name of the run's parent cgroup (``skyemu-<runid>``)."""
    return f"skyemu-{run_id}"


def _listdir(path: Path) -> list[str]:
    try:
        return os.listdir(path)
    except FileNotFoundError:
        return []


def write_json_atomic(path: Path, data: Any) -> None:
    """Write ``data`` as JSON to ``path`` through a temporary file and ``os.replace`` (never torn)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")
    with open(tmp, "w") as f:
        json.dump(data, f, indent=1)
    os.replace(tmp, path)


class Manifest:
    """The JSON record of every namespace, interface, process and cgroup a run created.

    Keys: ``run_id``, ``owner`` ({pid, start_time}), ``state`` ("running" | "cleaned"), ``netns`` (names),
    ``interfaces`` ([{name, netns, host_name}]; ``netns`` None = host namespace), ``processes``
    ([{pid, start_time, cmd, node}]), ``cgroups`` (absolute directory paths, children before parents),
    ``files`` (per-node ``/etc/netns/<netns>`` folders: the hosts file ``ip netns exec`` mounts).
    Thread-safe; every mutation rewrites the file atomically.
    """

    def __init__(self, path: Path, data: dict[str, Any]) -> None:
        self.path = path
        self.data = data
        self._lock = threading.Lock()

    @classmethod
    def new(cls, path: Path, run_id: str, owner: ProcIdentity) -> Manifest:
        """Create (and write) an empty manifest for ``run_id`` owned by ``owner``."""
        data = {
            "version": 1,
            "run_id": run_id,
            "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "owner": owner.to_json(),
            "state": "running",
            "netns": [],
            "interfaces": [],
            "processes": [],
            "cgroups": [],
            "files": [],
        }
        m = cls(path, data)
        m.flush()
        return m

    @classmethod
    def load(cls, path: Path) -> Manifest:
        """Read a manifest written by :meth:`new` / :meth:`flush`."""
        with open(path) as f:
            return cls(path, json.load(f))

    @property
    def run_id(self) -> str:
        """The run id."""
        return str(self.data["run_id"])

    def flush(self) -> None:
        """Atomically rewrite the file."""
        write_json_atomic(self.path, self.data)

    def record(
        self,
        *,
        netns: Iterable[str] = (),
        interfaces: Iterable[dict[str, Any]] = (),
        processes: Iterable[dict[str, Any]] = (),
        cgroups: Iterable[str] = (),
        files: Iterable[str] = (),
    ) -> None:
        """Add entries (duplicates are ignored) and rewrite the file once."""
        with self._lock:
            d = self.data
            d.setdefault("files", [])
            for key, items in (
                ("netns", netns),
                ("interfaces", interfaces),
                ("cgroups", cgroups),
                ("files", files),
            ):
                for item in items:
                    if item not in d[key]:
                        d[key].append(item)
            d["processes"].extend(processes)
            self.flush()

    def record_process(self, ident: ProcIdentity, cmd: list[str], node: str | None) -> None:
        """Record a started process (pid + start time, command, node name or None)."""
        self.record(processes=[{**ident.to_json(), "cmd": cmd, "node": node}])

    def set_state(self, state: str) -> None:
        """Set ``state`` ("running" / "cleaned") and rewrite."""
        with self._lock:
            self.data["state"] = state
            self.flush()


class Run:
    """One emulation run: its id, manifest (in ``run_dir``) and entry in the live-run index.

    Use as a context manager; leaving it (or :meth:`close`) cleans up everything the manifest lists and
    removes the index entry. ``Run.create`` writes the manifest before the index entry, so an indexed run
    always has a manifest.
    """

    def __init__(self, run_id: str, run_dir: Path, manifest: Manifest, index_dir: Path) -> None:
        self.run_id = run_id
        self.run_dir = run_dir
        self.manifest = manifest
        self.index_dir = index_dir
        self.owner = ProcIdentity.of(manifest.data["owner"]["pid"])
        self.closed = False

    @classmethod
    def create(cls, run_dir: str | os.PathLike[str], *, index_dir: Path | None = None) -> Run:
        """Draw a run id, write an empty manifest in ``run_dir`` and the index entry."""
        run_dir = Path(run_dir).resolve()
        run_dir.mkdir(parents=True, exist_ok=True)
        index_dir = index_path(index_dir)
        rid = new_run_id(index_dir)
        owner = ProcIdentity.self()
        manifest = Manifest.new(run_dir / MANIFEST_NAME, rid, owner)
        write_index(index_dir, rid, manifest.path, owner)
        return cls(rid, run_dir, manifest, index_dir)

    def close(self) -> None:
        """Remove everything this run's manifest lists, then its index entry (idempotent)."""
        if self.closed:
            return
        from skyemu.net.emu.cleanup import cleanup_manifest

        cleanup_manifest(self.manifest, index_dir=self.index_dir)
        self.closed = True

    def __enter__(self) -> Run:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def write_index(index_dir: Path, run_id: str, manifest_path: Path, owner: ProcIdentity) -> Path:
    """Write ``<index_dir>/<run_id>.json`` = {run_id, manifest, owner}; returns its path."""
    path = index_dir / f"{run_id}.json"
    entry = {"run_id": run_id, "manifest": str(manifest_path), "owner": owner.to_json()}
    for _ in range(5):  # another process may rmdir an empty index dir between mkdir and write
        index_dir.mkdir(parents=True, exist_ok=True)
        try:
            write_json_atomic(path, entry)
            return path
        except FileNotFoundError:
            continue
    raise OSError(f"cannot write run index {path}")


def read_index(index_dir: Path | None = None) -> list[dict[str, Any]]:
    """Every readable index entry (``{run_id, manifest, owner, path}``), skipping foreign files."""
    index_dir = index_path(index_dir)
    out = []
    for name in sorted(_listdir(index_dir)):
        rid = name.removesuffix(".json")
        if not name.endswith(".json") or not RUN_ID_RE.match(rid):
            continue
        with contextlib.suppress(OSError, ValueError):
            with open(index_dir / name) as f:
                entry = json.load(f)
            if entry.get("run_id") == rid:
                entry["path"] = str(index_dir / name)
                out.append(entry)
    return out


def remove_index(index_dir: Path, run_id: str) -> None:
    """Delete the run's index entry and the index directory if it became empty."""
    with contextlib.suppress(FileNotFoundError):
        os.unlink(index_dir / f"{run_id}.json")
    with contextlib.suppress(OSError):
        index_dir.rmdir()
