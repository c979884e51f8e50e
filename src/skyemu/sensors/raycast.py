"""Batched ray casting against the compiled MuJoCo world, in one numba call for every ray of a tick.

``mujoco.mj_multiRay`` casts from one origin at a time and tests every geom of the model; over a city of a
thousand geoms it does about 4·10⁵ rays/s on one core. :class:`RayCaster` does the same job about ten
times faster by exploiting that the world is mostly static:

* **static geoms** (those of the world body: ground, buildings, trees, pads, masts, objects) are binned once
  into a uniform 2-D grid over x, y (the city is 2.5-D), each cell keeping the height range of its geoms;
  planes (the ground) are tested by every ray;
* **moving bodies** (drones, cars, packages: every non-world body) are read at each call from their current
  poses (``MjData.geom_xpos`` / ``geom_xmat``) and culled per origin: their bounding spheres go into
  azimuth bins as seen from it, so a ray tests only the bodies of its bin (body box, then its geoms);
* each ray then walks the grid cells it crosses in order (2-D DDA), skips cells whose height range it passes
  above or below, tests the geoms listed there (a world-frame AABB slab test first, then the exact
  primitive in the geom frame) and stops as soon as the nearest hit is inside the current cell.

Everything inside the hot loop takes scalars only (no array arguments, hence no reference counting).

Primitive types: plane (finite when its size is > 0, hit from its front side only, as MuJoCo), sphere,
capsule, ellipsoid, cylinder, box; other types (meshes, height fields) are approximated by their bounding
box (``MjModel.geom_aabb``). Geoms with zero alpha are invisible to rays, as in ``mj_ray``. Each bundle of
rays excludes one body (the sensor's own vehicle). Objects beyond the grid (world extent plus
``margin``) are not seen, except planes.

Results agree with ``mujoco.mj_ray`` to floating-point precision (``tests/unit/test_sensors_raycast.py``).
"""

from __future__ import annotations

import math

import mujoco
import numba as nb
import numpy as np

from skyemu.model.world import WorldModel

_PLANE = int(mujoco.mjtGeom.mjGEOM_PLANE)
_SPHERE = int(mujoco.mjtGeom.mjGEOM_SPHERE)
_CAPSULE = int(mujoco.mjtGeom.mjGEOM_CAPSULE)
_ELLIPSOID = int(mujoco.mjtGeom.mjGEOM_ELLIPSOID)
_CYLINDER = int(mujoco.mjtGeom.mjGEOM_CYLINDER)
_BOX = int(mujoco.mjtGeom.mjGEOM_BOX)
_AABB = 100  #: internal code: intersect the geom's local bounding box

INF = math.inf
_EPS = 1e-12
CACHE = True

_jit = nb.njit(cache=CACHE, nogil=True, error_model="numpy", boundscheck=False)
_inl = nb.njit(cache=CACHE, nogil=True, error_model="numpy", boundscheck=False, inline="always")


# ------------------------------------------------------------------------------------ primitives (local)
@_inl
def _ray_box_local(ox, oy, oz, dx, dy, dz, hx, hy, hz):
    """Nearest t >= 0 of a ray with the box |x| <= hx, |y| <= hy, |z| <= hz (-1 if none; exit t if inside)."""
    t0 = -INF
    t1 = INF
    for k in range(3):
        if k == 0:
            o, d, h = ox, dx, hx
        elif k == 1:
            o, d, h = oy, dy, hy
        else:
            o, d, h = oz, dz, hz
        if abs(d) < _EPS:
            if o < -h or o > h:
                return -1.0
        else:
            a = (-h - o) / d
            b = (h - o) / d
            if a > b:
                a, b = b, a
            if a > t0:
                t0 = a
            if b < t1:
                t1 = b
            if t0 > t1:
                return -1.0
    if t1 < 0:
        return -1.0
    return t0 if t0 >= 0 else t1


@_inl
def _ray_sphere_local(ox, oy, oz, dx, dy, dz, r):
    a = dx * dx + dy * dy + dz * dz
    b = ox * dx + oy * dy + oz * dz
    c = ox * ox + oy * oy + oz * oz - r * r
    disc = b * b - a * c
    if disc < 0 or a < _EPS:
        return -1.0
    s = math.sqrt(disc)
    t = (-b - s) / a
    if t >= 0:
        return t
    t = (-b + s) / a
    return t if t >= 0 else -1.0


@_inl
def _ray_cyl_local(ox, oy, oz, dx, dy, dz, r, h, caps_spheres):
    """Cylinder (caps_spheres False) or capsule (True) of radius r, half-length h along z."""
    best = INF
    # side
    a = dx * dx + dy * dy
    if a > _EPS:
        b = ox * dx + oy * dy
        c = ox * ox + oy * oy - r * r
        disc = b * b - a * c
        if disc >= 0:
            s = math.sqrt(disc)
            for sg in (-1.0, 1.0):
                t = (-b + sg * s) / a
                if t >= 0 and t < best:
                    z = oz + t * dz
                    if -h <= z <= h:
                        best = t
    if caps_spheres:
        for zc in (-h, h):
            t = _ray_sphere_local(ox, oy, oz - zc, dx, dy, dz, r)
            if t >= 0 and t < best:
                best = t
    elif abs(dz) > _EPS:
        for zc in (-h, h):
            t = (zc - oz) / dz
            if t >= 0 and t < best:
                x = ox + t * dx
                y = oy + t * dy
                if x * x + y * y <= r * r:
                    best = t
    return best if best < INF else -1.0


@_inl
def _ray_prim(
    typ, s0, s1, s2, c0, c1, c2, h0, h1, h2, qx, qy, qz, m0, m1, m2, m3, m4, m5, m6, m7, m8,
    ox, oy, oz, dx, dy, dz,
):  # fmt: skip
    """Distance along the (unit) world ray to a geom (-1: no hit): type, size, local aabb (centre, half),
    world position and row-major rotation — scalars only, so the hot loop does no array refcounting."""
    # into the geom frame: l = R^T (o - p)
    px = ox - qx
    py = oy - qy
    pz = oz - qz
    lox = m0 * px + m3 * py + m6 * pz
    loy = m1 * px + m4 * py + m7 * pz
    loz = m2 * px + m5 * py + m8 * pz
    ldx = m0 * dx + m3 * dy + m6 * dz
    ldy = m1 * dx + m4 * dy + m7 * dz
    ldz = m2 * dx + m5 * dy + m8 * dz
    if typ == _BOX:
        return _ray_box_local(lox, loy, loz, ldx, ldy, ldz, s0, s1, s2)
    if typ == _SPHERE:
        return _ray_sphere_local(lox, loy, loz, ldx, ldy, ldz, s0)
    if typ == _CYLINDER:
        return _ray_cyl_local(lox, loy, loz, ldx, ldy, ldz, s0, s1, False)
    if typ == _CAPSULE:
        return _ray_cyl_local(lox, loy, loz, ldx, ldy, ldz, s0, s1, True)
    if typ == _ELLIPSOID:
        return _ray_sphere_local(lox / s0, loy / s1, loz / s2, ldx / s0, ldy / s1, ldz / s2, 1.0)
    if typ == _PLANE:
        if ldz > -1e-15:
            return -1.0
        t = -loz / ldz
        if t < 0:
            return -1.0
        x = lox + t * ldx
        y = loy + t * ldy
        if (s0 <= 0 or abs(x) <= s0) and (s1 <= 0 or abs(y) <= s1):
            return t
        return -1.0
    # bounding box of other types
    return _ray_box_local(lox - c0, loy - c1, loz - c2, ldx, ldy, ldz, h0, h1, h2)


@_inl
def _slab(xmin, ymin, zmin, xmax, ymax, zmax, ox, oy, oz, ix, iy, iz, tmax):
    """Entry t of the ray into an AABB, clipped to [0, tmax], or INF (scalars only: no array refcounts in
    the hot loop). ``ix`` etc. are inverse direction components (INF when parallel)."""
    t0 = 0.0
    t1 = tmax
    if iz == INF:  # z first: rejects most candidates in a city
        if oz < zmin or oz > zmax:
            return INF
    else:
        a = (zmin - oz) * iz
        b = (zmax - oz) * iz
        if a > b:
            a, b = b, a
        t0 = max(t0, a)
        t1 = min(t1, b)
        if t0 > t1:
            return INF
    if ix == INF:
        if ox < xmin or ox > xmax:
            return INF
    else:
        a = (xmin - ox) * ix
        b = (xmax - ox) * ix
        if a > b:
            a, b = b, a
        t0 = max(t0, a)
        t1 = min(t1, b)
        if t0 > t1:
            return INF
    if iy == INF:
        if oy < ymin or oy > ymax:
            return INF
    else:
        a = (ymin - oy) * iy
        b = (ymax - oy) * iy
        if a > b:
            a, b = b, a
        t0 = max(t0, a)
        t1 = min(t1, b)
        if t0 > t1:
            return INF
    return t0


@_jit
def _world_aabb(typ, size, lbox, pos, mat, out):
    """World AABB of a geom from its local AABB (centre, half) and pose."""
    cx, cy, cz, hx, hy, hz = lbox[0], lbox[1], lbox[2], lbox[3], lbox[4], lbox[5]
    for r in range(3):
        c = pos[r] + mat[3 * r] * cx + mat[3 * r + 1] * cy + mat[3 * r + 2] * cz
        e = abs(mat[3 * r]) * hx + abs(mat[3 * r + 1]) * hy + abs(mat[3 * r + 2]) * hz
        out[r] = c - e
        out[r + 3] = c + e


# --------------------------------------------------------------------------------------------- grid
@_jit
def _bin(aabbs, ids, x0, y0, cell, nx, ny, start, items, zlo, zhi):
    """CSR binning of AABBs (M, 6) into the grid: items of cell c are items[start[c]:start[c+1]] (ids);
    zlo[c], zhi[c]: the z range the cell's items span (a ray passing above or below skips the cell)."""
    ncell = nx * ny
    for c in range(ncell + 1):
        start[c] = 0
    for c in range(ncell):
        zlo[c] = INF
        zhi[c] = -INF
    m = aabbs.shape[0]
    for k in range(m):
        i0 = max(0, min(nx - 1, math.floor((aabbs[k, 0] - x0) / cell)))
        i1 = max(0, min(nx - 1, math.floor((aabbs[k, 3] - x0) / cell)))
        j0 = max(0, min(ny - 1, math.floor((aabbs[k, 1] - y0) / cell)))
        j1 = max(0, min(ny - 1, math.floor((aabbs[k, 4] - y0) / cell)))
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                start[j * nx + i + 1] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    n = start[ncell]
    if items.shape[0] < n:
        return n  # caller grows the buffer and retries
    fill = start[:ncell].copy()
    for k in range(m):
        i0 = max(0, min(nx - 1, math.floor((aabbs[k, 0] - x0) / cell)))
        i1 = max(0, min(nx - 1, math.floor((aabbs[k, 3] - x0) / cell)))
        j0 = max(0, min(ny - 1, math.floor((aabbs[k, 1] - y0) / cell)))
        j1 = max(0, min(ny - 1, math.floor((aabbs[k, 4] - y0) / cell)))
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                c = j * nx + i
                items[fill[c]] = ids[k]
                fill[c] += 1
                zlo[c] = min(zlo[c], aabbs[k, 2])
                zhi[c] = max(zhi[c], aabbs[k, 5])
    return n


@_jit
def _dyn_update(dyn_geoms, body_start, gtype, gsize, glbox, gxpos, gxmat, T, gaabb, baabb, bsph):
    """Current poses of the moving geoms (into the table ``T``), their world AABBs (``gaabb``), those of
    their bodies (``baabb``, (B, 6)) and the bodies' bounding spheres (``bsph``, (B, 4): centre, radius)."""
    for b in range(body_start.shape[0] - 1):
        for k in range(3):
            baabb[b, k] = INF
            baabb[b, k + 3] = -INF
        for q in range(body_start[b], body_start[b + 1]):
            g = dyn_geoms[q]
            for k in range(3):
                T[g, 10 + k] = gxpos[g, k]
            for k in range(9):
                T[g, 13 + k] = gxmat[g, k]
            _world_aabb(gtype[g], gsize[g], glbox[g], gxpos[g], gxmat[g], gaabb[g])
            for k in range(3):
                baabb[b, k] = min(baabb[b, k], gaabb[g, k])
                baabb[b, k + 3] = max(baabb[b, k + 3], gaabb[g, k + 3])
        r2 = 0.0
        for k in range(3):
            bsph[b, k] = 0.5 * (baabb[b, k] + baabb[b, k + 3])
            r2 += (0.5 * (baabb[b, k + 3] - baabb[b, k])) ** 2
        bsph[b, 3] = math.sqrt(r2)


NBINS = 256  #: azimuth bins of the per-bundle culling of moving bodies (in diamond-angle units)
BIN_CAP = 24  #: bodies per bin before they go to the bundle's "test always" list


@_inl
def _diamond(x, y):
    """Diamond angle of the direction (x, y): a monotonic stand-in for its azimuth in [0, 4) (no trig)."""
    if y >= 0:
        if x >= 0:
            return y / (x + y) if x + y > 0 else 0.0
        return 1.0 - x / (y - x)
    if x < 0:
        return 2.0 - y / (-x - y)
    return 3.0 + x / (x - y)


@_jit
def _cast(
    origins, rots, pattern, pat_start, pat_count, out_start, max_dist, excl_body,
    T, gaabb, gbody, planes,
    x0, y0, cell, nx, ny, s_start, s_items, s_zlo, s_zhi, baabb, bsph, bid, body_start, dyn_geoms,
    out_dist, out_geom, out_hit, out_dir, stats, normalise,
):  # fmt: skip
    """Cast every ray of every bundle. Bundle s: origin (3,), rotation (3, 3) applied to
    pattern[pat_start[s] : pat_start[s] + pat_count[s]], results at out_start[s]...

    Moving bodies are culled per bundle: each body in range (bounding sphere ``bsph``) goes into the azimuth
    bins its sphere covers as seen from the origin (any ray that hits a sphere at horizontal distance
    d > r has an azimuth within asin(r/d) of the sphere's), so a ray only tests the few bodies of its bin.
    Static geoms are found by walking the grid (2-D DDA)."""
    xmax = x0 + nx * cell
    ymax = y0 + ny * cell
    nbody = bsph.shape[0]
    bin_n = np.zeros(NBINS, dtype=np.int64)
    bin_items = np.zeros((NBINS, BIN_CAP), dtype=np.int64)
    always = np.zeros(max(nbody, 1), dtype=np.int64)
    dnear = np.zeros(max(nbody, 1))
    dscale = NBINS / 4.0
    for s in range(origins.shape[0]):
        ox = origins[s, 0]
        oy = origins[s, 1]
        oz = origins[s, 2]
        r00, r01, r02 = rots[s, 0, 0], rots[s, 0, 1], rots[s, 0, 2]
        r10, r11, r12 = rots[s, 1, 0], rots[s, 1, 1], rots[s, 1, 2]
        r20, r21, r22 = rots[s, 2, 0], rots[s, 2, 1], rots[s, 2, 2]
        p0 = pat_start[s]
        excl = excl_body[s]
        rmax = max_dist[s]
        # ---- moving bodies in range, binned by azimuth
        for k in range(NBINS):
            bin_n[k] = 0
        n_always = 0
        for k in range(nbody):
            if bid[k] == excl:
                continue
            cx = bsph[k, 0] - ox
            cy = bsph[k, 1] - oy
            cz = bsph[k, 2] - oz
            rad = bsph[k, 3]
            dh = math.sqrt(cx * cx + cy * cy)
            d3 = math.sqrt(dh * dh + cz * cz)
            dnear[k] = d3 - rad
            if dnear[k] > rmax:
                continue
            if dh <= rad * 1.0001:
                always[n_always] = k
                n_always += 1
                continue
            phi = math.atan2(cy, cx)
            half = math.asin(rad / dh)  # < π/2
            b0 = int(_diamond(math.cos(phi - half), math.sin(phi - half)) * dscale)
            b1 = int(_diamond(math.cos(phi + half), math.sin(phi + half)) * dscale)
            if b1 < b0:  # the interval wraps through azimuth 0
                b1 += NBINS
            for bb in range(b0, b1 + 1):
                q = bb % NBINS
                if bin_n[q] < BIN_CAP:
                    bin_items[q, bin_n[q]] = k
                    bin_n[q] += 1
                else:
                    always[n_always] = k  # rare: a crowded bin; tested by every ray of the bundle
                    n_always += 1
                    break
        for r in range(pat_count[s]):
            px = pattern[p0 + r, 0]
            py = pattern[p0 + r, 1]
            pz = pattern[p0 + r, 2]
            dx = r00 * px + r01 * py + r02 * pz
            dy = r10 * px + r11 * py + r12 * pz
            dz = r20 * px + r21 * py + r22 * pz
            if normalise:
                nrm = math.sqrt(dx * dx + dy * dy + dz * dz)
                dx /= nrm
                dy /= nrm
                dz /= nrm
            ix = 1.0 / dx if abs(dx) > _EPS else INF
            iy = 1.0 / dy if abs(dy) > _EPS else INF
            iz = 1.0 / dz if abs(dz) > _EPS else INF
            best = rmax
            bestg = -1
            for q in range(planes.shape[0]):
                g = planes[q]
                if gbody[g] == excl:
                    continue
                t = _ray_prim(
                    T[g, 0], T[g, 1], T[g, 2], T[g, 3], T[g, 4], T[g, 5], T[g, 6], T[g, 7], T[g, 8], T[g, 9],
                    T[g, 10], T[g, 11], T[g, 12], T[g, 13], T[g, 14], T[g, 15], T[g, 16], T[g, 17], T[g, 18],
                    T[g, 19], T[g, 20], T[g, 21], ox, oy, oz, dx, dy, dz,
                )  # fmt: skip
                if 0 <= t < best:
                    best = t
                    bestg = g
            # ---- moving bodies first: a near hit shortens the grid walk
            horiz = dx * dx + dy * dy > 1e-18
            rb = min(int(_diamond(dx, dy) * dscale), NBINS - 1) if horiz else 0
            nb_ = bin_n[rb] if horiz else 0
            for q in range(nb_ + n_always):
                k = bin_items[rb, q] if q < nb_ else always[q - nb_]
                stats[2] += 1
                if dnear[k] >= best:
                    continue
                if (
                    _slab(baabb[k, 0], baabb[k, 1], baabb[k, 2], baabb[k, 3], baabb[k, 4], baabb[k, 5],
                          ox, oy, oz, ix, iy, iz, best)
                    >= best
                ):  # fmt: skip
                    continue
                for u in range(body_start[k], body_start[k + 1]):
                    g = dyn_geoms[u]
                    if (
                        _slab(gaabb[g, 0], gaabb[g, 1], gaabb[g, 2], gaabb[g, 3], gaabb[g, 4], gaabb[g, 5],
                              ox, oy, oz, ix, iy, iz, best)
                        >= best
                    ):  # fmt: skip
                        continue
                    t = _ray_prim(
                        T[g, 0], T[g, 1], T[g, 2], T[g, 3], T[g, 4], T[g, 5], T[g, 6], T[g, 7], T[g, 8],
                        T[g, 9], T[g, 10], T[g, 11], T[g, 12], T[g, 13], T[g, 14], T[g, 15], T[g, 16],
                        T[g, 17], T[g, 18], T[g, 19], T[g, 20], T[g, 21], ox, oy, oz, dx, dy, dz,
                    )  # fmt: skip
                    if 0 <= t < best:
                        best = t
                        bestg = g
            # ---- static geoms: clip the ray (xy) to the grid rectangle, walk its cells
            t0 = 0.0
            t1 = best
            ok = True
            for k in range(2):
                o = ox if k == 0 else oy
                inv = ix if k == 0 else iy
                lo = x0 if k == 0 else y0
                hi = xmax if k == 0 else ymax
                if inv == INF:
                    if o < lo or o > hi:
                        ok = False
                else:
                    a = (lo - o) * inv
                    b = (hi - o) * inv
                    if a > b:
                        a, b = b, a
                    t0 = max(t0, a)
                    t1 = min(t1, b)
            if ok and t0 <= t1:
                sx = ox + dx * t0
                sy = oy + dy * t0
                ci = max(0, min(nx - 1, math.floor((sx - x0) / cell)))
                cj = max(0, min(ny - 1, math.floor((sy - y0) / cell)))
                if ix == INF:
                    stx = 0
                    tmx = INF
                    tdx = INF
                elif dx > 0:
                    stx = 1
                    tmx = (x0 + (ci + 1) * cell - ox) * ix
                    tdx = cell * ix
                else:
                    stx = -1
                    tmx = (x0 + ci * cell - ox) * ix
                    tdx = -cell * ix
                if iy == INF:
                    sty = 0
                    tmy = INF
                    tdy = INF
                elif dy > 0:
                    sty = 1
                    tmy = (y0 + (cj + 1) * cell - oy) * iy
                    tdy = cell * iy
                else:
                    sty = -1
                    tmy = (y0 + cj * cell - oy) * iy
                    tdy = -cell * iy
                tin = t0
                while True:
                    c = cj * nx + ci
                    stats[0] += 1
                    texit = min(tmx, tmy)
                    za = oz + dz * tin
                    zb = oz + dz * min(texit, best)
                    if za > zb:
                        za, zb = zb, za
                    if zb >= s_zlo[c] and za <= s_zhi[c]:  # the ray's height range meets the cell's
                        for q in range(s_start[c], s_start[c + 1]):
                            g = s_items[q]
                            stats[1] += 1
                            if (
                                _slab(gaabb[g, 0], gaabb[g, 1], gaabb[g, 2], gaabb[g, 3], gaabb[g, 4],
                                      gaabb[g, 5], ox, oy, oz, ix, iy, iz, best)
                                >= best
                            ):  # fmt: skip
                                continue
                            t = _ray_prim(
                                T[g, 0], T[g, 1], T[g, 2], T[g, 3], T[g, 4], T[g, 5], T[g, 6], T[g, 7],
                                T[g, 8], T[g, 9], T[g, 10], T[g, 11], T[g, 12], T[g, 13], T[g, 14],
                                T[g, 15], T[g, 16], T[g, 17], T[g, 18], T[g, 19], T[g, 20], T[g, 21],
                                ox, oy, oz, dx, dy, dz,
                            )  # fmt: skip
                            if 0 <= t < best:
                                best = t
                                bestg = g
                    if texit >= best:
                        break
                    tin = texit
                    if tmx < tmy:
                        ci += stx
                        tmx += tdx
                        if ci < 0 or ci >= nx:
                            break
                    else:
                        cj += sty
                        tmy += tdy
                        if cj < 0 or cj >= ny:
                            break
            o_ = out_start[s] + r
            out_dir[o_, 0] = dx
            out_dir[o_, 1] = dy
            out_dir[o_, 2] = dz
            if bestg >= 0:
                out_dist[o_] = best
                out_geom[o_] = bestg
                out_hit[o_, 0] = ox + dx * best
                out_hit[o_, 1] = oy + dy * best
                out_hit[o_, 2] = oz + dz * best
            else:
                out_dist[o_] = INF
                out_geom[o_] = -1
                out_hit[o_, 0] = np.nan
                out_hit[o_, 1] = np.nan
                out_hit[o_, 2] = np.nan


# ------------------------------------------------------------------------------------------ caster
class RayCaster:
    """Ray casts against a compiled world (static geoms binned once; moving geoms re-binned per call).

    Args:
        model: the compiled world. data: its ``MjData``, forwarded (``mj_forward``) at least once; the
            poses of moving geoms are read from it at each cast.
        cell: grid cell side, m. margin: m of grid beyond the ground extent on each side.
    """

    def __init__(self, model: WorldModel, data: mujoco.MjData, cell: float = 10.0, margin: float = 100.0):
        m = model.mj
        self.model = model
        self.data = data
        self.gtype = np.where(
            np.isin(m.geom_type, (_PLANE, _SPHERE, _CAPSULE, _ELLIPSOID, _CYLINDER, _BOX)), m.geom_type, _AABB
        ).astype(np.int32)
        self.gsize = np.ascontiguousarray(m.geom_size, dtype=np.float64)
        self.glbox = np.ascontiguousarray(m.geom_aabb, dtype=np.float64)  # (ngeom, 6) centre, half
        self.gbody = np.ascontiguousarray(m.geom_bodyid, dtype=np.int32)
        visible = m.geom_rgba[:, 3] > 0
        static = (m.geom_bodyid == 0) & visible
        self.planes = np.nonzero(static & (m.geom_type == _PLANE))[0].astype(np.int32)
        self.static_geoms = np.nonzero(static & (m.geom_type != _PLANE))[0].astype(np.int32)
        self.dyn_geoms = np.nonzero((m.geom_bodyid != 0) & visible)[0].astype(np.int32)  # sorted by body
        bodies = m.geom_bodyid[self.dyn_geoms]
        self.dyn_bodies, first = np.unique(bodies, return_index=True)
        self.dyn_bodies = self.dyn_bodies.astype(np.int32)
        self.body_start = np.append(first, len(self.dyn_geoms)).astype(np.int64)
        assert np.all(np.diff(bodies) >= 0)
        w = model.scenario.world
        assert w is not None
        self.x0 = float(w.origin[0] - margin)
        self.y0 = float(w.origin[1] - margin)
        self.cell = float(cell)
        self.nx = max(1, math.ceil((w.size[0] + 2 * margin) / cell))
        self.ny = max(1, math.ceil((w.size[1] + 2 * margin) / cell))
        ncell = self.nx * self.ny
        #: per geom: type, size (3), local aabb (6), world position (3), world rotation (9)
        self.T = np.concatenate(
            [self.gtype[:, None], self.gsize, self.glbox, data.geom_xpos, data.geom_xmat], axis=1
        ).astype(np.float64)
        self.gaabb = np.zeros((m.ngeom, 6))
        for g in range(m.ngeom):
            _world_aabb(self.gtype[g], self.gsize[g], self.glbox[g], data.geom_xpos[g], data.geom_xmat[g],
                        self.gaabb[g])  # fmt: skip
        self.s_start = np.zeros(ncell + 1, dtype=np.int32)
        self.s_items = np.zeros(max(16, 4 * len(self.static_geoms)), dtype=np.int32)
        self.s_zlo, self.s_zhi = np.zeros(ncell), np.zeros(ncell)
        self.s_items = self._bin(
            self.gaabb[self.static_geoms],
            self.static_geoms,
            self.s_start,
            self.s_items,
            self.s_zlo,
            self.s_zhi,
        )
        self.baabb = np.zeros((len(self.dyn_bodies), 6))
        self.bsph = np.zeros((len(self.dyn_bodies), 4))
        self.n_rays = 0  #: rays cast so far
        self.stats = np.zeros(4, dtype=np.int64)  #: cells visited, static and moving items tested

    def _bin(
        self, aabbs: np.ndarray, ids: np.ndarray, start: np.ndarray, items: np.ndarray, zlo: np.ndarray,
        zhi: np.ndarray,
    ) -> np.ndarray:  # fmt: skip
        args = (self.x0, self.y0, self.cell, self.nx, self.ny)
        n = _bin(aabbs, ids, *args, start, items, zlo, zhi)
        if n > items.shape[0]:
            items = np.zeros(2 * n, dtype=np.int32)
            _bin(aabbs, ids, *args, start, items, zlo, zhi)
        return items

    def refresh(self) -> None:
        """Read the moving geoms' current poses: AABBs and bounding spheres (done by :meth:`cast_bundles`)."""
        d = self.data
        _dyn_update(self.dyn_geoms, self.body_start, self.gtype, self.gsize, self.glbox, d.geom_xpos,
                    d.geom_xmat, self.T, self.gaabb, self.baabb, self.bsph)  # fmt: skip

    def cast_bundles(
        self,
        origins: np.ndarray,
        rots: np.ndarray,
        pattern: np.ndarray,
        pat_start: np.ndarray,
        pat_count: np.ndarray,
        max_dist: np.ndarray,
        exclude_body: np.ndarray,
        out: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None,
        unit: bool = False,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Cast S bundles of rays in one call.

        Args:
            origins: (S, 3) ENU m. rots: (S, 3, 3) sensor-to-world rotations.
            pattern: (P, 3) ray directions in sensor frames; bundle s uses rows
                ``pat_start[s] : pat_start[s] + pat_count[s]``.
            max_dist: (S,) m. exclude_body: (S,) MuJoCo body id each bundle ignores (−1: none).
            out: optional preallocated (dist, geom, hit, dir) of the total ray count.
            unit: the pattern rows are unit vectors and ``rots`` orthonormal (skips normalising each ray).

        Returns:
            dist (R,) m (``inf`` = no hit within range), geom (R,) geom id (−1), hit (R, 3) world points
            (NaN),
            dir (R, 3) unit world directions.
            Rays of bundle s are at ``sum(pat_count[:s])`` onwards.
        """
        pat_count = np.asarray(pat_count, dtype=np.int64)
        total = int(pat_count.sum())
        out_start = np.zeros(len(pat_count), dtype=np.int64)
        if len(pat_count) > 1:
            out_start[1:] = np.cumsum(pat_count)[:-1]
        if out is None:
            out = (
                np.empty(total),
                np.empty(total, dtype=np.int32),
                np.empty((total, 3)),
                np.empty((total, 3)),
            )
        self.refresh()
        _cast(
            np.ascontiguousarray(origins, dtype=np.float64),
            np.ascontiguousarray(rots, dtype=np.float64),
            np.ascontiguousarray(pattern, dtype=np.float64),
            np.asarray(pat_start, dtype=np.int64),
            pat_count,
            out_start,
            np.asarray(max_dist, dtype=np.float64),
            np.asarray(exclude_body, dtype=np.int32),
            self.T, self.gaabb, self.gbody, self.planes,
            self.x0, self.y0, self.cell, self.nx, self.ny, self.s_start, self.s_items, self.s_zlo, self.s_zhi,
            self.baabb, self.bsph, self.dyn_bodies, self.body_start, self.dyn_geoms, out[0], out[1], out[2],
            out[3], self.stats, not unit,
        )  # fmt: skip
        self.n_rays += total
        return out

    def cast(
        self, origin: np.ndarray, dirs_w: np.ndarray, max_dist: float, exclude_body: int = -1
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Rays from one origin (3,) along world directions ``dirs_w`` (R, 3): (dist, geom, hit, dir)."""
        dirs_w = np.asarray(dirs_w, dtype=np.float64).reshape(-1, 3)
        return self.cast_bundles(
            np.asarray(origin, dtype=np.float64).reshape(1, 3),
            np.eye(3).reshape(1, 3, 3),
            dirs_w,
            np.zeros(1, dtype=np.int64),
            np.array([len(dirs_w)]),
            np.array([max_dist]),
            np.array([exclude_body]),
        )
