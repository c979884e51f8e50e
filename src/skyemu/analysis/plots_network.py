"""Network plots of a run folder (registered with :func:`skyemu.analysis.plots.register_plotter`).

* ``rssi.png``: RSSI to the serving base station over time per vehicle (paper figure 5 right), dotted
  where the vehicle is not associated;
* ``coverage_map.png``: best-station RSSI at flight altitude over the world, buildings drawn on top, base
  stations and their coverage circles (recomputed from ``scenario.resolved.json`` with the channel model);
* ``pdr_vs_distance.png``: delivery ratio of unicast messages vs the sender-receiver distance of their
  first air hop (from ``network_messages.parquet``).

Each returns nothing when its inputs are absent (a run without network).
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.patches as mpatches
import matplotlib.pyplot as plt
import numpy as np
import pyarrow.parquet as pq

from skyemu.analysis.plots import DPI, register_plotter


def _rssi(run: Path, out: Path) -> list[Path]:
    f = run / "network.parquet"
    if not f.exists():
        return []
    t = pq.read_table(f, columns=["t", "node", "rssi_dbm", "connected"]).to_pydict()
    node = np.asarray(t["node"])
    time = np.asarray(t["t"])
    rssi = np.asarray(t["rssi_dbm"], dtype=float)
    conn = np.asarray(t["connected"], dtype=bool)
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for name in dict.fromkeys(node):
        m = node == name
        r = np.where(np.isfinite(rssi[m]), rssi[m], np.nan)
        line = ax.plot(time[m], np.where(conn[m], r, np.nan), lw=1.3, label=name)[0]
        ax.plot(time[m], np.where(conn[m], np.nan, r), lw=1.0, ls=":", color=line.get_color())
    ax.set_xlabel("time (s)")
    ax.set_ylabel("RSSI (dBm)")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    path = out / "rssi.png"
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return [path]


def coverage_grid(resolved: dict, altitude_m: float, cells: int = 120):
    """(xs, ys, best RSSI (cells, cells) dBm, stations, buildings, config) at ``altitude_m``, buildings in."""
    from skyemu.net.channel import compute_links
    from skyemu.net.config import Network, radio_set
    from skyemu.net.simnet.extension import building_grid
    from skyemu.scenario.schema import Building

    world = resolved.get("world") or {}
    net = Network.model_validate(resolved.get("network") or {})
    stations = world.get("baseStations", [])
    sx, sy = world.get("size", [200, 200])
    ox, oy = world.get("origin", [0, 0])
    xs = np.linspace(ox, ox + sx, cells)
    ys = np.linspace(oy, oy + sy, cells)
    gx, gy = np.meshgrid(xs, ys)
    pts = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, altitude_m)])
    sp = np.array([[s["pos"][0], s["pos"][1], s["pos"][2] + s.get("mastHeight", 15.0)] for s in stations])
    group = resolved["players"][0].get("group", "A")
    vr = radio_set([net.vehicle_radio(group)] * len(pts))
    sr = radio_set([net.station_radio(s["name"]) for s in stations])
    blds = [Building.model_validate(b) for b in world.get("buildings", [])]
    grid = building_grid(blds) if net.propagation.buildings else None
    lt = compute_links(pts, sp, vr, sr, net.propagation.to_config(), grid)
    best = lt.rssi_dbm.max(axis=1).reshape(gx.shape)
    return xs, ys, best, stations, blds, net


def _coverage(run: Path, out: Path) -> list[Path]:
    res = run / "scenario.resolved.json"
    if not (run / "network.parquet").exists() or not res.exists():
        return []
    resolved = json.loads(res.read_text())
    if not (resolved.get("world") or {}).get("baseStations"):
        return []
    tel = pq.read_table(run / "telemetry.parquet", columns=["z", "armed"]).to_pydict()
    z = np.asarray(tel["z"])[np.asarray(tel["armed"], dtype=bool)]
    alt = float(np.median(z[z > 2.0])) if np.any(z > 2.0) else 30.0
    xs, ys, best, stations, blds, net = coverage_grid(resolved, alt)
    fig, ax = plt.subplots(figsize=(6.5, 5.5))
    im = ax.pcolormesh(xs, ys, best, cmap="viridis", vmin=-100, vmax=-30, shading="auto")
    fig.colorbar(im, ax=ax, label="best RSSI (dBm)")
    ax.contour(xs, ys, best, levels=[net.association.threshold], colors="w", linewidths=1.0)
    for b in blds:
        w, h = b.size[0], b.size[1]
        rect = mpatches.Rectangle(
            (b.center[0] - w / 2, b.center[1] - h / 2), w, h, angle=b.yaw_deg, rotation_point="center",
            facecolor="0.25", edgecolor="k", lw=0.4, alpha=0.85,
        )  # fmt: skip
        ax.add_patch(rect)
    summary = json.loads((run / "summary.json").read_text()) if (run / "summary.json").exists() else {}
    radii = (summary.get("network") or {}).get("coverage_radius_m", {})
    for s in stations:
        ax.plot(s["pos"][0], s["pos"][1], "r^", ms=8)
        ax.annotate(
            s["name"], (s["pos"][0], s["pos"][1]), color="r", xytext=(4, 4), textcoords="offset points"
        )
        r = radii.get(s["name"])
        if r:
            ax.add_patch(mpatches.Circle((s["pos"][0], s["pos"][1]), r, fill=False, ec="r", ls="--", lw=0.8))
    ax.set_xlim(xs[0], xs[-1])
    ax.set_ylim(ys[0], ys[-1])
    ax.set_aspect("equal")
    ax.set_title(f"coverage at {alt:.0f} m (white: association threshold)", fontsize=9)
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    fig.tight_layout()
    path = out / "coverage_map.png"
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return [path]


def _pdr_distance(run: Path, out: Path) -> list[Path]:
    f = run / "network_messages.parquet"
    if not f.exists():
        return []
    m = pq.read_table(f).to_pydict()
    d = np.asarray(m.get("distance_m", []), dtype=float)
    if d.size == 0 or not np.any(np.isfinite(d)):
        return []
    ok = np.asarray([r == "" for r in m["lost_reason"]])
    fin = np.isfinite(d)
    d, ok = d[fin], ok[fin]
    edges = np.linspace(0, max(d.max(), 1.0), 21)
    k = np.clip(np.digitize(d, edges) - 1, 0, len(edges) - 2)
    cnt = np.bincount(k, minlength=len(edges) - 1)
    good = np.bincount(k, weights=ok, minlength=len(edges) - 1)
    mid = (edges[:-1] + edges[1:]) / 2
    sel = cnt > 0
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(mid[sel], good[sel] / cnt[sel], "o-", lw=1.3)
    ax.set_xlabel("distance of the first air hop (m)")
    ax.set_ylabel("delivery ratio")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path = out / "pdr_vs_distance.png"
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return [path]


@register_plotter
def plot_network(run_dir: Path, plots_dir: Path) -> list[Path]:
    """Every network plot of ``run_dir`` into ``plots_dir``."""
    run, out = Path(run_dir), Path(plots_dir)
    return _rssi(run, out) + _coverage(run, out) + _pdr_distance(run, out)
