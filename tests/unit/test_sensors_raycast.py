"""The batched ray caster agrees with MuJoCo's own ``mj_ray`` and excludes the sensor's own body."""

from __future__ import annotations

import math

import mujoco
import numpy as np
from tests.conftest import make_scenario

from skyemu.model.world import compile_world
from skyemu.sensors.raycast import RayCaster


def _world():
    """Every primitive the compiler makes: yawed boxes, trees (cylinder + sphere), pads, masts, objects,
    the ground plane, and four drones (box + rotor cylinders), one of them tilted and moved."""
    pads = [{"name": f"p{k}", "kind": "hub", "pos": [k * 8.0, 0, 0]} for k in range(4)]
    scn = make_scenario(
        world={
            "size": [200, 200],
            "origin": [-100, -100],
            "pads": pads,
            "buildings": [
                {"center": [30, 20], "size": [12, 8, 25], "yaw_deg": 30},
                {"center": [-25, -30], "size": [10, 10, 40]},
                {"center": [0, 45], "size": [30, 6, 12], "yaw_deg": -70},
            ],
            "trees": [{"pos": [15, -15]}, {"pos": [-10, 20], "height": 12, "crownRadius": 3}],
            "baseStations": [{"name": "bs", "pos": [-40, 10, 0]}],
            "objects": [
                {"kind": "cylinder", "pos": [20, -35, 0], "size": [3, 3, 6]},
                {"kind": "car", "pos": [-15, 5, 0], "size": [4.5, 1.8, 1.5], "yaw_deg": 45},
            ],
        },
        spawn=[{"group": "A", "pads": [p["name"] for p in pads]}],
    )
    wm = compile_world(scn)
    d = mujoco.MjData(wm.mj)
    q = d.qpos[7:14]  # drone 1: up in the air, tilted and yawed
    q[0:3] = (8.0, 3.0, 6.0)
    q[3:7] = np.array([math.cos(0.3), math.sin(0.3) * 0.6, 0.0, math.sin(0.3) * 0.8])
    mujoco.mj_forward(wm.mj, d)
    return wm, d


def _mj_ray(m, d, o, v, excl, rmax):
    gid = np.zeros(1, dtype=np.int32)
    t = mujoco.mj_ray(m, d, o, v, None, 1, excl, gid)
    return (t, int(gid[0])) if 0 <= t < rmax else (math.inf, -1)


def test_random_rays_match_mj_ray():
    wm, d = _world()
    rc = RayCaster(wm, d, cell=7.0)
    rng = np.random.default_rng(3)
    n = 4000
    o = rng.uniform([-60, -60, 0.05], [60, 60, 45], size=(n, 3))
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    rmax = 80.0
    out = rc.cast_bundles(  # one bundle per origin, all in one call
        o,
        np.tile(np.eye(3), (n, 1, 1)),
        v,
        np.arange(n),
        np.ones(n, dtype=np.int64),
        np.full(n, rmax),
        np.full(n, -1),
    )
    dist, geom = out[0], out[1]
    hits = 0
    for k in range(n):
        ref, gref = _mj_ray(wm.mj, d, o[k], v[k], -1, rmax)
        if math.isinf(ref):
            assert math.isinf(dist[k]), (k, dist[k])
        else:
            hits += 1
            assert abs(dist[k] - ref) < 1e-7, (k, ref, dist[k], gref, geom[k])
            np.testing.assert_allclose(out[2][k], o[k] + v[k] * ref, atol=1e-6)
    assert hits > n // 3  # the test exercises many hits (ground, buildings, trees, drones)
    kinds = set(wm.geom_kind[geom[geom >= 0]].tolist())
    assert len(kinds) >= 5


def test_own_body_is_excluded_and_moving_geoms_follow_the_state():
    wm, d = _world()
    rc = RayCaster(wm, d)
    b1 = wm.drone_body0 + 1
    o = d.xpos[b1].copy()
    down = np.array([[0.0, 0.0, -1.0]])
    _t_self, g_self, _, _ = rc.cast(o, down, 50.0, -1)
    assert wm.geom_vehicle[g_self[0]] == 1  # without exclusion the ray starts inside its own body
    t, g, _, _ = rc.cast(o, down, 50.0, b1)
    assert wm.geom_kind[g[0]] == 0 and abs(t[0] - o[2]) < 1e-9  # the ground, straight below
    # a ray from drone 0 towards drone 1's new position sees it, matching mj_ray
    o0 = d.xpos[wm.drone_body0].copy()
    v = o - o0
    v /= np.linalg.norm(v)
    t, g, _, _ = rc.cast(o0, v[None], 50.0, wm.drone_body0)
    ref, _gref = _mj_ray(wm.mj, d, o0, v, wm.drone_body0, 50.0)
    assert wm.geom_vehicle[g[0]] == 1 and abs(t[0] - ref) < 1e-9
    # move drone 1 away: the ray now misses it
    d.qpos[7:10] = (8.0, 3.0, 30.0)
    mujoco.mj_forward(wm.mj, d)
    t, g, _, _ = rc.cast(o0, v[None], 50.0, wm.drone_body0)
    assert g[0] < 0 or wm.geom_vehicle[g[0]] != 1


def test_fans_of_rays_at_drones_in_every_direction_match_mj_ray():
    """Moving bodies are culled by azimuth bins per origin: check the bin edges, the wrap-around at
    azimuth 0 and bodies straight above, with fans of rays from drone 0 at the others."""
    wm, d = _world()
    m = wm.mj
    b0 = wm.drone_body0
    rc = RayCaster(wm, d)
    for k, (x, y, z) in enumerate([(12.0, 0.0, 3.0), (-12.0, 0.01, 3.0), (0.0, 0.0, 9.0)]):
        d.qpos[7 * (k + 1) : 7 * (k + 1) + 3] = (x, y, z)
    d.qpos[0:3] = (0.0, 0.0, 3.0)
    mujoco.mj_forward(m, d)
    o = d.xpos[b0].copy()
    az = np.radians(np.linspace(-180, 180, 721))
    el = np.radians([-3.0, 0.0, 2.0, 60.0, 89.0, 90.0])
    A, E = np.meshgrid(az, el)
    v = np.stack([np.cos(E) * np.cos(A), np.cos(E) * np.sin(A), np.sin(E)], axis=-1).reshape(-1, 3)
    dist, geom, _, _ = rc.cast(o, v, 60.0, b0)
    seen = set()
    for r in range(len(v)):
        ref, _ = _mj_ray(m, d, o, v[r], b0, 60.0)
        assert (math.isinf(ref) and math.isinf(dist[r])) or abs(dist[r] - ref) < 1e-7, (r, ref, dist[r])
        if geom[r] >= 0 and wm.geom_vehicle[geom[r]] > 0:
            seen.add(int(wm.geom_vehicle[geom[r]]))
    assert seen == {1, 2, 3}
