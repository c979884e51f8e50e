"""Provenance of a run: what made it, on what, when, how fast: ``run.json`` and ``summary["provenance"]``.

:func:`begin` is called when a :class:`~skyemu.sim.simulation.Simulation` is made, :func:`finish` where its
summary is written. ``run.json`` holds the same record as ``summary.json["provenance"]``::

    {"skyemu": {"version": "0.1.0", "git_commit": "fb5df25…", "git_dirty": false},
     "python": "3.11.2", "dependencies": {"mujoco": "3.2.7", "numpy": …}, "platform": {…},
     "command": ["skyemu", "run", "scenarios/third.json", "--set", "seed=4"], "entry": "cli",
     "scenario_file": "scenarios/third.json", "overrides": {"seed": 4}, "seed": 4,
     "started_utc": "2026-12-15T12:00:00.000000Z", "ended_utc": "…", "wall_time_s": 12.3,
     "sim_time_s": 300.0, "realtime_factor": 24.4, "scenario_hash": "sha256:…"}

``realtime_factor`` is simulated seconds per wall second (> 1: faster than real time); ``wall_time_s`` runs
from the simulation's construction (world compilation included) to the end of ``close()``.
``scenario_hash`` is the SHA-256 of the resolved scenario (every default filled in, seed and duration
included) as canonical JSON: two runs with the same hash ran the same scenario (see :func:`scenario_hash`).

Imports nothing of skyemu but the scenario schema (any layer may call it).
"""

from __future__ import annotations

import datetime as dt_
import functools
import hashlib
import importlib.metadata
import json
import platform
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from skyemu.scenario.schema import Scenario

#: distributions whose versions every run records (when installed)
DEPENDENCIES = ("mujoco", "numpy", "numba", "pydantic", "pyarrow", "matplotlib", "typer", "ray")
RUN_JSON = "run.json"


def version() -> str:
    """The installed skyemu version (package metadata; the source's ``__version__`` when not installed)."""
    try:
        return importlib.metadata.version("skyemu")
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover - running from an uninstalled tree
        from skyemu import __version__

        return __version__


@functools.cache
def git_state() -> dict[str, Any]:
    """``{"git_commit": sha or None, "git_dirty": bool or None}`` of the checkout skyemu is imported from.

    None when skyemu is not imported from a git checkout (e.g. installed from a wheel) or git is absent.
    Cached per process.
    """
    src = Path(__file__).resolve().parent
    try:
        sha = subprocess.run(
            ["git", "-C", str(src), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5
        )
        if sha.returncode != 0:
            return {"git_commit": None, "git_dirty": None}
        dirty = subprocess.run(
            ["git", "-C", str(src), "status", "--porcelain", "--untracked-files=no", "--", "."],
            capture_output=True,
            text=True,
            timeout=10,
        )
        return {"git_commit": sha.stdout.strip(), "git_dirty": bool(dirty.stdout.strip())}
    except (OSError, subprocess.SubprocessError):
        return {"git_commit": None, "git_dirty": None}


@functools.cache
def environment() -> dict[str, Any]:
    """skyemu version and git state, Python, dependency versions and platform (cached per process)."""
    deps: dict[str, str] = {}
    for name in DEPENDENCIES:
        try:
            deps[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            continue
    return {
        "skyemu": {"version": version(), **git_state()},
        "python": platform.python_version(),
        "python_implementation": platform.python_implementation(),
        "dependencies": deps,
        "platform": {
            "system": platform.system(),
            "release": platform.release(),
            "machine": platform.machine(),
            "node": platform.node(),
        },
    }


def scenario_hash(scenario: Scenario) -> str:
    """``"sha256:<hex>"`` of the resolved scenario as canonical JSON (sorted keys, no spaces)."""
    text = json.dumps(scenario.model_dump(mode="json"), sort_keys=True, separators=(",", ":"))
    return "sha256:" + hashlib.sha256(text.encode()).hexdigest()


def _utc(t: dt_.datetime) -> str:
    return t.strftime("%Y-%m-%dT%H:%M:%S.%fZ")


def begin(options: dict[str, Any] | None) -> dict[str, Any]:
    """Start a record: the start time and what the caller passed in ``options["provenance"]``.

    ``options["provenance"]`` may hold ``command`` (argv list), ``entry`` (``"cli"``, ``"sweep"``, ...),
    ``scenario_file`` and ``overrides``; by default the command is this process's ``sys.argv`` and the entry
    ``"api"``.
    """
    given = dict((options or {}).get("provenance") or {})
    return {
        "command": list(given.get("command") or sys.argv),
        "entry": given.get("entry", "api"),
        "scenario_file": given.get("scenario_file"),
        "overrides": given.get("overrides") or {},
        **{k: v for k, v in given.items() if k not in ("command", "entry", "scenario_file", "overrides")},
        "_t0": time.perf_counter(),
        "_start": dt_.datetime.now(dt_.UTC),
    }


def finish(
    record: dict[str, Any],
    scenario: Scenario,
    sim_time_s: float,
    run_dir: Path | None,
    write_json: Callable[[Path, Any], None] | None = None,
) -> dict:
    """Complete ``record`` (from :func:`begin`) at the end of a run; write ``run_dir/run.json`` if recording.

    Args:
        record: from :func:`begin`.
        scenario: the run's resolved scenario (its seed and duration are the run's).
        sim_time_s: simulated time reached, s.
        run_dir: the run folder, or None for a run without one.
        write_json: ``write_json(path, obj)`` writes run.json atomically (the run core passes
            :func:`skyemu.sim.durable.atomic_write_json`; this module sits below ``sim`` and does not import
            it); None: run.json is not written.

    Returns:
        The provenance section (JSON-able), also stored in ``summary.json["provenance"]``.
    """
    wall = time.perf_counter() - record["_t0"]
    end = dt_.datetime.now(dt_.UTC)
    out = {
        **environment(),
        **{k: v for k, v in record.items() if not k.startswith("_")},
        "seed": scenario.seed,
        "started_utc": _utc(record["_start"]),
        "ended_utc": _utc(end),
        "wall_time_s": round(wall, 4),
        "sim_time_s": round(sim_time_s, 6),
        "realtime_factor": round(sim_time_s / wall, 4) if wall > 0 else None,
        "scenario_hash": scenario_hash(scenario),
    }
    if run_dir is not None and write_json is not None and Path(run_dir).is_dir():
        try:  # atomic: run.json is whole or absent (a full disk leaves no half file and no tmp file)
            write_json(Path(run_dir) / RUN_JSON, out)
        except OSError as e:
            out["run_json_error"] = f"run.json not written: {e.strerror or e}"
    return out
