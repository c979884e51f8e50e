"""Run folder writer: resolved scenario, telemetry (Parquet), events (JSON lines), summary, status.

Telemetry rows are buffered in preallocated column arrays and written every ``outputs.flushInterval``
simulated seconds (≤ 5 s) as one closed Parquet part file (:class:`skyemu.sim.durable.PartedParquet`), so a
run killed at any moment (SIGKILL, power loss) keeps everything up to its last flush, readable without the
process that wrote it; closing (also on Ctrl-C, SIGTERM or an exception, see
:class:`skyemu.sim.simulation.Simulation`) merges the parts into ``telemetry.parquet``. The folder is held
by a :class:`skyemu.sim.runfolder.RunFolder` (lock + ``status.json``); JSON files are written atomically.
"""

from __future__ import annotations

import contextlib
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from skyemu.frames import euler_deg
from skyemu.model.ground import Footprints
from skyemu.sim.columns import TELEMETRY, with_units
from skyemu.sim.durable import PartedParquet, atomic_write_json
from skyemu.sim.runfolder import RunFolder
from skyemu.sim.state import WorldState

FLOAT_COLUMNS = (
    "x", "y", "z", "altitude_agl", "vx", "vy", "vz", "speed", "qw", "qx", "qy", "qz", "roll_deg", "pitch_deg",
    "yaw_deg", "omega_b_x", "omega_b_y", "omega_b_z", "battery_pct", "battery_v", "power_w", "target_x",
    "target_y", "target_z", "payload_kg", "thrust_n",
)  # fmt: skip
MIN_ROTOR_COLUMNS = 4  #: rotor columns written even for a fleet of cars or smaller airframes (stable schema)


def rotor_columns(n_rotors: int) -> dict[str, tuple[str, int]]:
    """Per-rotor telemetry columns for a fleet whose largest airframe has ``n_rotors`` rotors:
    ``rotor_speed_k`` (rad/s) and ``thrust_k`` (N) for k < max(4, n_rotors) -> (state attribute, column)."""
    r = max(MIN_ROTOR_COLUMNS, n_rotors)
    return {
        **{f"rotor_speed_{k}": ("omega_rotor", k) for k in range(r)},
        **{f"thrust_{k}": ("thrust", k) for k in range(r)},
    }


class Recorder:
    """Writes one run folder.

    Args:
        out_dir: the run folder (created).
        state: the run's state (names, kinds from its model).
        resolved: the resolved scenario as a JSON-able dict.
        telemetry_rate: Hz; flush_interval: simulated seconds per part file.
        overwrite: empty an old run folder (one holding ``scenario.resolved.json``) that no run holds.
    """

    def __init__(
        self,
        out_dir: Path,
        state: WorldState,
        resolved: dict[str, Any],
        telemetry_rate: float,
        flush_interval: float,
        overwrite: bool = False,
    ) -> None:
        self.dir = Path(out_dir)
        # lock + status "running"; SetupError if another run holds it or it is not empty (unless overwrite)
        self.folder = RunFolder(self.dir, overwrite=overwrite)
        self.closed = False
        self._events = None
        self.write_error: OSError | None = None  #: the first failed write (e.g. a full disk)
        try:
            atomic_write_json(self.dir / "scenario.resolved.json", resolved)
            self._events = open(self.dir / "events.jsonl", "w", buffering=1, encoding="utf-8")  # noqa: SIM115
        except BaseException:
            self.folder.remove()
            raise
        self.state = state
        model = state.model
        self.n = model.n
        self.names = np.array(model.names)
        self.kinds = np.array([v.kind for v in model.vehicles])
        self.footprints = Footprints(model.buildings)
        afs = getattr(model, "airframes", None) or []
        rotors = np.array([af.n_rotors for af in afs], dtype=np.int64)  # (D,) rotors per drone
        r_cols = max(MIN_ROTOR_COLUMNS, int(rotors.max()) if rotors.size else 0)
        self.arrays = {
            **{f"omega_b_{a}": ("omega_b", k) for k, a in enumerate("xyz")},
            **rotor_columns(r_cols),
        }
        #: (D, R) True where drone d has no rotor k (its rotor columns are NaN there)
        self._absent = np.arange(r_cols)[None, :] >= rotors.reshape(-1, 1)
        self.rows_per_group = self.n * max(1, round(flush_interval * telemetry_rate))
        self._alloc()
        self._log = PartedParquet(self.dir / "telemetry.parquet")
        self.n_events = 0

    def _alloc(self) -> None:
        r = self.rows_per_group
        self.cols = {c: np.empty(r) for c in (*FLOAT_COLUMNS, *self.arrays)}
        self.t = np.empty(r)
        self.vi = np.empty(r, dtype=np.int32)  # vehicle index
        self.task = np.empty(r, dtype=np.int32)
        self.coll = np.empty(r, dtype=np.int32)
        self.armed = np.empty(r, dtype=np.bool_)
        self.extra: dict[str, list[np.ndarray]] = {}
        self.k = 0

    # ------------------------------------------------------------------------------------- telemetry
    def telemetry(self, t: float, extra: dict[str, np.ndarray] | None = None) -> None:
        """Append one row per vehicle at simulation time ``t`` (s); ``extra`` adds (N,) columns."""
        st = self.state
        nd = st.model.n_drones
        n = self.n
        if self.k + n > self.rows_per_group:
            self.flush()
        s = slice(self.k, self.k + n)
        pos = st.all_pos_w()
        vel = st.all_vel_w()
        quat = st.all_quat_w()
        roll, pitch, yaw = euler_deg(quat)
        c = self.cols
        c["x"][s], c["y"][s], c["z"][s] = pos[:, 0], pos[:, 1], pos[:, 2]
        c["altitude_agl"][s] = self.footprints.height_agl(pos)
        c["vx"][s], c["vy"][s], c["vz"][s] = vel[:, 0], vel[:, 1], vel[:, 2]
        c["qw"][s], c["qx"][s], c["qy"][s], c["qz"][s] = quat[:, 0], quat[:, 1], quat[:, 2], quat[:, 3]
        c["roll_deg"][s], c["pitch_deg"][s], c["yaw_deg"][s] = roll, pitch, yaw
        c["speed"][s] = np.sqrt((vel * vel).sum(axis=1))
        for key, (attr, col) in self.arrays.items():
            v = c[key]
            v[self.k : self.k + nd] = getattr(st, attr)[:, col]
            if attr != "omega_b" and self._absent.shape[0] == nd and self._absent[:, col].any():
                v[self.k : self.k + nd][self._absent[:, col]] = math.nan  # no such rotor on that airframe
            v[self.k + nd : self.k + n] = math.nan
        c["thrust_n"][self.k : self.k + nd] = st.thrust.sum(axis=1)
        c["thrust_n"][self.k + nd : self.k + n] = math.nan
        for key, src in (
            ("battery_pct", st.soc * 100.0),
            ("battery_v", st.voltage_v),
            ("power_w", st.power_w),
            ("payload_kg", st.payload_kg),
        ):
            c[key][self.k : self.k + nd] = src
            c[key][self.k + nd : self.k + n] = math.nan
        if n > nd:  # cars: battery level and power by the same interface (no voltage model)
            c["battery_pct"][self.k + nd : self.k + n] = st.car_soc * 100.0
            c["power_w"][self.k + nd : self.k + n] = st.car_power_w
        c["target_x"][s], c["target_y"][s], c["target_z"][s] = (
            st.target[:, 0],
            st.target[:, 1],
            st.target[:, 2],
        )
        self.t[s] = t
        self.vi[s] = np.arange(n)
        self.task[s] = st.task
        self.coll[s] = st.collisions
        self.armed[self.k : self.k + nd] = st.armed
        self.armed[self.k + nd : self.k + n] = False
        for name, col in (extra or {}).items():
            self.extra.setdefault(name, []).append(np.asarray(col))
        self.k += n

    def flush(self) -> None:
        """Write the buffered rows as one row group."""
        if self.k == 0:
            return
        k = self.k
        names = self.state.task_names
        vi = self.vi[:k]
        cols: dict[str, pa.Array] = {
            "t": pa.array(self.t[:k]),
            "vehicle": pa.array(self.names[vi], type=pa.string()),
            "kind": pa.array(self.kinds[vi], type=pa.string()),
        }
        cols.update({c: pa.array(v[:k]) for c, v in self.cols.items()})
        cols["task"] = pa.array(np.array(names, dtype=object)[self.task[:k]], type=pa.string())
        cols["collisions"] = pa.array(self.coll[:k])
        cols["armed"] = pa.array(self.armed[:k])
        for name, parts in self.extra.items():
            cols[name] = pa.array(np.concatenate(parts))
        table = with_units(pa.table(cols), TELEMETRY)
        self._log.write(table)  # a closed part file: readable from now on, whatever happens to the process
        self.k = 0
        self.extra = {}
        if self._events is not None:
            self._events.flush()

    # ---------------------------------------------------------------------------------------- events
    def event(self, t: float, kind: str, **fields: Any) -> None:
        """Append one event line ``{"t": …, "event": kind, …}``."""
        if self._events is None or self.write_error is not None:
            return  # the first failed write already stopped the run; keep finalising quietly
        rec = {"t": round(t, 6), "event": kind, **fields}
        try:
            self._events.write(json.dumps(rec, default=_jsonable) + "\n")
        except OSError as e:
            self.write_error = e
            raise
        self.n_events += 1

    # ----------------------------------------------------------------------------------------- close
    def abort(self) -> None:
        """The run never started (set-up failed): close files and remove what this run wrote."""
        if self.closed:
            return
        self.closed = True
        if self._events is not None:
            with contextlib.suppress(OSError):
                self._events.close()
        self.folder.remove()

    def close(self, summary: dict[str, Any]) -> None:
        """Flush, merge telemetry, write ``summary.json`` and the final ``status.json``, release the folder
        (idempotent).

        Every step is tried even if an earlier one fails (a full disk): what was flushed stays readable,
        ``summary.json`` is written whole or not at all; the first error is raised at the end.
        """
        if self.closed:
            return
        self.closed = True
        errors: list[BaseException] = []

        def attempt(fn: Any, *args: Any, **kwargs: Any) -> None:
            try:
                fn(*args, **kwargs)
            except OSError as e:
                errors.append(e)

        if self.write_error is None:
            attempt(self.flush)
        if self._events is not None:
            attempt(self._events.close)
        attempt(self._log.close)
        attempt(atomic_write_json, self.dir / "summary.json", summary)
        status = str(summary.get("status", "completed"))
        fields = {k: summary[k] for k in ("t_end_s", "error") if summary.get(k) is not None}
        if errors:
            status, fields["error"] = "failed", f"writing the run folder: {errors[0]}"
        attempt(self.folder.write_status, status, **fields)
        self.folder.release()
        if self.write_error is not None and not errors:
            errors.append(self.write_error)
        if errors:
            raise errors[0]


def _jsonable(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    raise TypeError(f"not JSON serialisable: {type(x)}")
