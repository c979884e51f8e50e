"""Coverage map: best-station RSSI over the world from the run's own channel and building model.

The world is compiled from the resolved scenario (:func:`skyemu.model.world.compile_world`), so a ``city``
world has exactly the buildings the run flew among; the link table comes from
:class:`skyemu.net.simnet.network.SimNetwork` built with the run's radios, propagation model, building grid
and ``compat`` setting, i.e. the same :meth:`SimNetwork.update` the run called every network tick. Shadowing
is a random field drawn along the flown paths, so the map shows its median (no shadowing term).

Heights are above the surface below (``agl=True``: street level = a few metres above the ground, over roofs
above the roof) or absolute (``agl=False``: one horizontal plane, z in m).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from skyemu.model.ground import Footprints
from skyemu.scenario.schema import Building, Scenario

STREET_LEVEL_M = 1.5  #: m above the ground: a person, a parked car, a landed drone


@dataclass
class CoverageGrid:
    """Best-station RSSI on a regular grid.

    Attributes:
        xs (nx,), ys (ny,): cell centres, m (ENU). rssi_dbm (ny, nx): best station's RSSI (NaN inside a
        building at that height). serving (ny, nx): index of the best station. z_m (ny, nx): query height, m.
        stations: names, station_xy (M, 2) m; buildings: the compiled world's buildings;
        threshold_dbm: association threshold; coverage_radius_m: per station (Mininet-WiFi's definition).
    """

    xs: np.ndarray
    ys: np.ndarray
    rssi_dbm: np.ndarray
    serving: np.ndarray
    z_m: np.ndarray
    stations: list[str]
    station_xy: np.ndarray
    buildings: list[Building]
    threshold_dbm: float
    coverage_radius_m: dict[str, float]
    label: str


def station_rssi_dbm(scn: Scenario, pts: np.ndarray, model=None) -> tuple[np.ndarray, Any]:
    """(RSSI (K, M) dBm from every base station, the :class:`~skyemu.net.linkstate.LinkState` used) at
    positions ``pts`` (K, 3) m, as the run's network tick computes it (the shared link state of both network
    modes: its radios, propagation, building grid, ``compat``; no shadowing)."""
    from skyemu.model.world import compile_world
    from skyemu.net.config import Network, building_grid, radio_set
    from skyemu.net.linkstate import LinkParams, LinkState

    model = model if model is not None else compile_world(scn)
    stations = list(model.base_stations)
    pts = np.asarray(pts, dtype=float).reshape(-1, 3)
    cfg = getattr(scn, "network", None) or Network()
    group = model.player(0).group if model.n else "A"
    vradio = radio_set([cfg.vehicle_radio(group)] * len(pts))
    sradio = radio_set([cfg.station_radio(b.name) for b in stations])
    prop = cfg.propagation
    use_grid = prop.buildings and cfg.compat is None and bool(model.buildings)
    grid = building_grid(model.buildings) if use_grid else None
    a = cfg.association
    links = LinkState(
        [f"p{k}" for k in range(len(pts))],
        [b.name for b in stations],
        np.array([b.antenna_pos() for b in stations], dtype=float).reshape(-1, 3),
        vradio,
        sradio,
        prop.to_config(),
        grid,
        LinkParams(a.threshold, a.hysteresis, a.minDwell, cfg.compat, shadowing=False),
    )  # fmt: skip  (the median map: shadowing is drawn along the flown paths only)
    links.update(0.0, pts)
    return links.down_rssi.copy(), links


def coverage_grid(
    scenario: Scenario | dict[str, Any], height_m: float, *, agl: bool = True, cells: int = 120
) -> CoverageGrid | None:
    """Best-station RSSI at ``height_m`` over the world (None when the scenario has no base station).

    Args:
        scenario: the resolved scenario (a :class:`Scenario` or ``scenario.resolved.json`` as a dict).
        height_m: query height, m; above the surface below when ``agl`` (else absolute z).
        cells: grid cells along the longer side.
    """
    from skyemu.model.world import compile_world

    scn = scenario if isinstance(scenario, Scenario) else Scenario.model_validate(scenario)
    model = compile_world(scn)
    stations = list(model.base_stations)
    if not stations:
        return None
    (ox, oy), (sx, sy) = scn.world.origin, scn.world.size
    step = max(sx, sy) / cells
    xs = ox + step * (np.arange(max(2, round(sx / step))) + 0.5)
    ys = oy + step * (np.arange(max(2, round(sy / step))) + 0.5)
    gx, gy = np.meshgrid(xs, ys)
    xy = np.column_stack([gx.ravel(), gy.ravel()])
    roof = Footprints(model.buildings).roof_m(xy)
    z = roof + height_m if agl else np.full(len(xy), float(height_m))
    inside = z < roof  # below a roof at this absolute height: inside the building
    rssi, net = station_rssi_dbm(scn, np.column_stack([xy, z]), model)
    best = rssi.max(axis=1)
    best[inside] = np.nan
    names = [b.name for b in stations]
    radii = {n: float(r) for n, r in zip(names, net.coverage_radius_m, strict=True) if np.isfinite(r)}
    threshold = net.p.threshold_dbm
    where = "above the surface" if agl else "(z)"
    return CoverageGrid(
        xs, ys, best.reshape(gx.shape), rssi.argmax(axis=1).reshape(gx.shape), z.reshape(gx.shape), names,
        np.array([b.pos[:2] for b in stations], dtype=float), list(model.buildings), threshold, radii,
        f"{height_m:.1f} m {where}",
    )  # fmt: skip
