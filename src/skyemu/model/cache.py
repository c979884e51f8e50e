"""A disk cache of compiled worlds for large fleets.

MuJoCo's model building is quadratic in the number of elements: ``MjSpec.add_body`` / ``add_geom`` /
``add_freejoint`` and ``MjSpec.compile`` (its tree lists and ``mj_setConst``) each cost time proportional to
the model size per element (measured: 10 000 drones = 60 000 geoms take ≈ 250 s to build and compile, of
which 155 s are the ``add_*`` calls and 91 s the compile; 1000 drones ≈ 1–3 s). The same world compiled
again (benchmark repeats, sweeps over controller or network parameters, RL restarts) is loaded from a
pickle of the :class:`~skyemu.model.world.WorldModel` instead (≈ 0.1 s per 1000 drones).

The key is a SHA-256 of the resolved scenario (every default filled in), the MuJoCo version and the source
of the packages that compile it (``skyemu.model``, ``skyemu.scenario``), so any change of the world or of
the compiler makes a new entry. Only worlds with at least :data:`MIN_BODIES` bodies are cached (small ones
compile in milliseconds); the folder keeps the :data:`KEEP` most recently used entries.

Location: ``$SKYEMU_WORLD_CACHE`` if set (``0`` or ``off`` disables the cache), else
``$XDG_CACHE_HOME/skyemu/worlds`` (default ``~/.cache/skyemu/worlds``).
"""

from __future__ import annotations

import hashlib
import os
import pickle
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco

if TYPE_CHECKING:
    from skyemu.model.world import WorldModel
    from skyemu.scenario.schema import Scenario

MIN_BODIES = 500  #: cache worlds with at least this many vehicle and package bodies
KEEP = 8  #: entries kept (least recently used removed first)
_SRC = Path(__file__).resolve().parents[1]  # the skyemu package


def cache_dir() -> Path | None:
    """The cache folder, or None when ``SKYEMU_WORLD_CACHE`` is ``0`` / ``off``."""
    env = os.environ.get("SKYEMU_WORLD_CACHE")
    if env is not None:
        return None if env.strip().lower() in ("0", "off", "false", "") else Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "skyemu" / "worlds"


def world_key(scn: Scenario) -> str:
    """Hex SHA-256 of the resolved scenario, the MuJoCo version and the compiler's source files."""
    h = hashlib.sha256()
    h.update(scn.model_dump_json().encode())
    h.update(mujoco.__version__.encode())
    for pkg in ("model", "scenario"):
        for f in sorted((_SRC / pkg).rglob("*.py")):
            h.update(f.relative_to(_SRC).as_posix().encode())
            h.update(f.read_bytes())
    return h.hexdigest()


def cached_compile(scn: Scenario, n_bodies: int, build: Callable[[], WorldModel]) -> WorldModel:
    """``build()``, or the cached result of an earlier ``build()`` of the same scenario and compiler.

    Args:
        scn: the resolved scenario (the returned model's ``scenario`` is this object).
        n_bodies: vehicle and package bodies of the world (below :data:`MIN_BODIES`: no cache).
        build: compiles the world.
    """
    folder = cache_dir()
    if folder is None or n_bodies < MIN_BODIES:
        return build()
    path = folder / f"{world_key(scn)}.pkl"
    try:
        with path.open("rb") as f:
            wm = pickle.load(f)
        os.utime(path)  # most recently used
        wm.scenario = scn
        return wm
    except Exception:  # absent, unreadable or from an incompatible build: compile
        pass
    wm = build()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, suffix=".tmp", delete=False) as f:
            pickle.dump(wm, f, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(f.name, path)  # atomic: a concurrent reader sees the whole file or none
        _prune(folder)
    except OSError:  # a read-only or full disk only costs the next compile
        pass
    return wm


def _prune(folder: Path) -> None:
    """Keep the :data:`KEEP` most recently used entries."""
    entries = sorted(folder.glob("*.pkl"), key=lambda p: p.stat().st_mtime, reverse=True)
    for p in entries[KEEP:]:
        p.unlink(missing_ok=True)
