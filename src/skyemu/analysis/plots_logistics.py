"""Logistics plots of a run folder (registered with :func:`skyemu.analysis.plots.register_plotter`).

Drawn when the run has ``missions.csv`` (a logistics run):

* ``battery_per_task.png``: battery consumption (percentage points of capacity) per drone per mission state,
  grouped bars with one fixed colour per state (paper figure 7 right; the original's Fig 3);
* ``battery_missions.png``: battery level over time of every vehicle (cars included), with the pick-up (▲)
  and delivery (▼) instants of each drone;
* ``mission_timeline.png``: the state of every vehicle over time (one bar row per vehicle).
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pyarrow.parquet as pq

from skyemu.analysis.plots import DPI, register_plotter

#: fixed colour per state (the original used one colour per state across drones)
STATE_COLOURS = {
    "StandBy": "#9e9e9e",
    "TakeOff": "#1f77b4",
    "MoveToCheckPoint": "#17becf",
    "MoveToPickupPackage": "#ff7f0e",
    "Land": "#8c564b",
    "PickUpPackage": "#e377c2",
    "MoveToDelivery": "#d62728",
    "DeliverPackage": "#9467bd",
    "ReturnToHub": "#2ca02c",
    "MoveToTruck": "#bcbd22",
    "LandOnTruck": "#7f7f00",
    "RideTruck": "#393b79",
    "Drive": "#1f77b4",
    "Arrived": "#2ca02c",
}
ORDER = list(STATE_COLOURS)


def _colour(state: str) -> str:
    return STATE_COLOURS.get(state, "#444444")


def _load(run: Path) -> dict[str, np.ndarray]:
    tel = pq.read_table(run / "telemetry.parquet", columns=["t", "vehicle", "kind", "task", "battery_pct"])
    return {k: np.asarray(v) for k, v in tel.to_pydict().items()}


def battery_per_task(cols: dict[str, np.ndarray]) -> dict[str, dict[str, float]]:
    """Battery used (percentage points) per drone per task label, from telemetry: Σ of the drops of
    ``battery_pct`` between consecutive rows, booked to the task of the earlier row."""
    out: dict[str, dict[str, float]] = {}
    for name in dict.fromkeys(cols["vehicle"][cols["kind"] == "drone"]):
        m = cols["vehicle"] == name
        b, task = cols["battery_pct"][m], cols["task"][m]
        drop = np.clip(-np.diff(b), 0.0, None)
        acc: dict[str, float] = {}
        for k in np.unique(task[:-1]):
            acc[str(k)] = float(drop[task[:-1] == k].sum())
        out[str(name)] = acc
    return out


@register_plotter
def plot_logistics(run_dir: Path, plots_dir: Path) -> list[Path]:
    """Draw the logistics plots of ``run_dir`` into ``plots_dir``; [] when it is not a logistics run."""
    run = Path(run_dir)
    if not (run / "missions.csv").is_file() or not (run / "telemetry.parquet").is_file():
        return []
    cols = _load(run)
    events = []
    if (run / "events.jsonl").is_file():
        events = [json.loads(x) for x in (run / "events.jsonl").read_text().splitlines() if x.strip()]
    return [
        _per_task(cols, plots_dir / "battery_per_task.png"),
        _battery(cols, events, plots_dir / "battery_missions.png"),
        _timeline(cols, plots_dir / "mission_timeline.png"),
    ]


def _per_task(cols: dict[str, np.ndarray], path: Path) -> Path:
    use = battery_per_task(cols)
    states = [s for s in ORDER if any(s in v for v in use.values())]
    states += sorted({s for v in use.values() for s in v} - set(states))
    drones = list(use)
    fig, ax = plt.subplots(figsize=(7.5, 3.8))
    width = 0.8 / max(1, len(states))
    x = np.arange(len(drones))
    for k, s in enumerate(states):
        ax.bar(x + k * width, [use[d].get(s, 0.0) for d in drones], width, label=s, color=_colour(s))
    ax.set_xticks(x + width * (len(states) - 1) / 2, drones)
    ax.set_ylabel("battery consumption (%)")
    ax.grid(alpha=0.3, axis="y")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _battery(cols: dict[str, np.ndarray], events: list[dict], path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(7.5, 3.6))
    for name in dict.fromkeys(cols["vehicle"]):
        m = cols["vehicle"] == name
        b = cols["battery_pct"][m]
        if np.all(np.isnan(b)):
            continue
        (line,) = ax.plot(cols["t"][m], b, lw=1.4, label=str(name))
        ax.fill_between(cols["t"][m], b, alpha=0.08, color=line.get_color())
        for kind, marker in (("package_attached", "^"), ("package_released", "v")):
            ts = [e["t"] for e in events if e.get("event") == kind and e.get("vehicle") == name]
            if ts:
                ax.plot(ts, np.interp(ts, cols["t"][m], b), marker, color=line.get_color(), ms=7)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("battery (%)")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _timeline(cols: dict[str, np.ndarray], path: Path) -> Path:
    names = list(dict.fromkeys(cols["vehicle"]))
    fig, ax = plt.subplots(figsize=(8, 0.6 * len(names) + 1.6))
    seen: set[str] = set()
    for row, name in enumerate(names):
        m = cols["vehicle"] == name
        t, task = cols["t"][m], cols["task"][m]
        if t.size == 0:
            continue
        cut = np.nonzero(task[1:] != task[:-1])[0] + 1
        starts = np.concatenate([[0], cut])
        ends = np.concatenate([cut, [t.size - 1]])
        for a, b in zip(starts, ends, strict=True):
            s = str(task[a])
            ax.barh(row, t[b] - t[a], left=t[a], color=_colour(s), label=None if s in seen else s, height=0.6)
            seen.add(s)
    ax.set_yticks(range(len(names)), names)
    ax.invert_yaxis()
    ax.set_xlabel("time (s)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path
