"""Route planning: the A* route never enters a building; the original checkpoint route does when one is in
the way; a full A* mission flies round a tower taller than the ceiling without a collision."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from skyemu.behaviors.logistics.extension import LogisticsExtension
from skyemu.behaviors.logistics.missions import checkpoints, loc_point
from skyemu.behaviors.logistics.planner import GridPlanner, Obstacles, PlanningError
from skyemu.model import compile_world
from skyemu.scenario import from_dict
from skyemu.sim import Simulation

CEILING = 30.0


def scenario(route: str = "checkpoint", buildings: list | None = None, duration: float = 120) -> dict:
    return {
        "name": "planner",
        "duration": duration,
        "players": [
            {
                "algorithmScripts": ["DronePIDControlled", "DroneInternalLogistics"],
                "playerFeatures": {
                    "unladenWeight": 14,
                    "maxThrust": 294,
                    "maxAltitude": CEILING,
                    "maxSpeedManufacturer": 15,
                    "maximumTiltAngle": 15,
                },
                "behaviorParams": {"DroneInternalLogistics": {"route": route}},
            }
        ],
        "world": {
            "size": [260, 200],
            "origin": [-30, -100],
            "pads": [
                {"name": "hub", "pos": [0, 0, 0]},
                {"name": "p", "kind": "pickup", "pos": [40, 0, 0]},
                {"name": "c", "kind": "customer", "pos": [160, 0, 0]},
            ],
            # a 50 m tower between pickup and customer, taller than the 30 m ceiling, and a low block
            "buildings": buildings
            if buildings is not None
            else [
                {"name": "tower", "center": [100, 0], "size": [20, 40, 50]},
                {"name": "low", "center": [100, 45], "size": [20, 20, 10]},
            ],
        },
        "logistics": {"firstMissionAt": 1, "missionInterval": 0, "maxMissions": 1, "packageWeight": [1, 1]},
    }


def _inside_any(model, pts: np.ndarray) -> bool:
    for b in model.buildings:
        a = math.radians(b.yaw_deg)
        dx, dy = pts[:, 0] - b.center[0], pts[:, 1] - b.center[1]
        u = math.cos(a) * dx + math.sin(a) * dy
        v = -math.sin(a) * dx + math.cos(a) * dy
        inside = (np.abs(u) <= b.size[0] / 2) & (np.abs(v) <= b.size[1] / 2) & (pts[:, 2] <= b.size[2])
        if inside.any():
            return True
    return False


def _dense(route: list[np.ndarray], step: float = 0.25) -> np.ndarray:
    out = []
    for a, b in itertools.pairwise(route):
        n = max(2, int(np.linalg.norm(b - a) / step))
        out.append(a + (b - a) * np.linspace(0, 1, n)[:, None])
    return np.concatenate(out)


def test_default_route_hits_the_tower_and_astar_does_not():
    scn, _ = from_dict(scenario())
    model = compile_world(scn)
    ob = Obstacles.from_world(model)
    pads = model.pads
    start, pick, cust = (np.array(pads[n].top_w) for n in ("hub", "p", "c"))
    cps = [loc_point(c) for c in checkpoints(start, pick, cust, CEILING)]
    assert ob.route_hits(cps)  # the original route flies straight into the tower
    assert _inside_any(model, _dense(cps))
    planner = GridPlanner(model, res=4.0, res_z=4.0, clearance=3.0, z_top=CEILING + 4)
    for a, b in ((cps[0], cps[2]), (cps[3], cps[5]), (cps[6], cps[8])):
        route = planner.plan(a, b, ceiling=CEILING)
        np.testing.assert_allclose(route[0], a)
        np.testing.assert_allclose(route[-1], b)
        assert not ob.route_hits(route)  # exact test
        assert not ob.route_hits(route, clearance=2.9)  # keeps its clearance
        dense = _dense(route)
        assert not _inside_any(model, dense)  # independent check
        assert dense[:, 2].max() <= CEILING + 1e-6
    detour = planner.plan(cps[3], cps[5], ceiling=CEILING)
    assert len(detour) > 2  # it goes round the tower


def test_no_route_raises():
    walls = [
        {"center": [100, 0], "size": [10, 190, 60]},  # a wall across the whole world, higher than the ceiling
    ]
    scn, _ = from_dict(scenario(buildings=walls))
    model = compile_world(scn)
    planner = GridPlanner(model, res=5.0, res_z=5.0, clearance=2.0, z_top=40)
    with pytest.raises(PlanningError):
        planner.plan(np.array([40.0, 0, 30]), np.array([160.0, 0, 30]), ceiling=CEILING, max_expansions=20000)


def test_astar_mission_flies_round_the_tower():
    # 170 s: the mission takes ≈ 148 s; equal-cost grid routes (A* ties) differ by a few seconds of flight
    scn, _ = from_dict(scenario(route="astar", duration=170))
    sim = Simulation(scn, record=False)
    sim.run()
    assert int(sim.state.collisions.sum()) == 0
    s = sim.extension(LogisticsExtension).summary()
    assert s["missions_completed"] == 1
    steps = next(e["steps"] for e in sim.events if e["event"] == "mission_start")
    assert steps.count("MoveToCheckPoint") > 3  # the A* waypoints


def _work(occ):
    return np.full(occ.size, np.inf), np.full(occ.size, -1, dtype=np.int64)


def test_numba_astar_finds_shortest_grid_routes():
    """The kernel's route costs as much as a brute-force Dijkstra over the same grid (and avoids it)."""
    import heapq

    from skyemu.behaviors.logistics.planner import astar_grid

    rng = np.random.default_rng(3)
    occ = rng.random((14, 12, 6)) < 0.25
    occ[:, :, 0] = True
    start, goal = (1, 1, 1), (12, 10, 4)
    occ[start] = occ[goal] = False
    res, res_z = 3.0, 2.0
    flat = astar_grid(occ, np.ravel_multi_index(start, occ.shape), np.ravel_multi_index(goal, occ.shape), 5,
                      res, res_z, 10**6, *_work(occ))  # fmt: skip
    cells = np.array(np.unravel_index(flat, occ.shape)).T
    assert tuple(cells[0]) == start and tuple(cells[-1]) == goal
    assert not occ[tuple(cells.T)].any() and (np.abs(np.diff(cells, axis=0)) <= 1).all()
    steps = np.diff(cells, axis=0) * [res, res, res_z]
    cost = np.linalg.norm(steps, axis=1).sum()
    dist = {start: 0.0}  # Dijkstra, the reference
    heap = [(0.0, start)]
    while heap:
        d, c = heapq.heappop(heap)
        if c == goal:
            break
        if d > dist[c]:
            continue
        for dx, dy, dz in itertools.product((-1, 0, 1), repeat=3):
            n = (c[0] + dx, c[1] + dy, c[2] + dz)
            if (dx, dy, dz) == (0, 0, 0) or not (0 <= n[0] < 14 and 0 <= n[1] < 12 and 1 <= n[2] <= 5):
                continue
            if occ[n]:
                continue
            nd = d + math.sqrt((dx * res) ** 2 + (dy * res) ** 2 + (dz * res_z) ** 2)
            if nd < dist.get(n, math.inf):
                dist[n] = nd
                heapq.heappush(heap, (nd, n))
    assert cost == pytest.approx(dist[goal], rel=1e-12)
    s_, g_ = np.ravel_multi_index(start, occ.shape), np.ravel_multi_index(goal, occ.shape)
    best, parent = _work(occ)
    cube = astar_grid(
        occ, s_, g_, 5, 2.0, 2.0, 10**6, best, parent
    )  # cubic cells: the exact octile heuristic
    c2 = np.array(np.unravel_index(cube, occ.shape)).T
    assert not occ[tuple(c2.T)].any()
    assert np.isinf(best).all() and (parent == -1).all()  # the work arrays are reset for the next search
    again = astar_grid(occ, s_, g_, 5, 2.0, 2.0, 10**6, best, parent)
    np.testing.assert_array_equal(again, cube)  # reusing them gives the same route
    blocked = occ.copy()
    blocked[6, :, :] = True  # a wall across the grid
    assert astar_grid(blocked, np.ravel_multi_index(start, occ.shape), np.ravel_multi_index(goal, occ.shape),
                      5, res, res_z, 10**6, *_work(occ)).size == 0  # fmt: skip
