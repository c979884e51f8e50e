"""Unit meshes (vertices (V, 3) float32, faces (F, 3) uint32) for batched drawing, and small transforms."""

from __future__ import annotations

import math

import numpy as np

from skyemu.frames import quat_from_euler

Mesh = tuple[np.ndarray, np.ndarray]


def box() -> Mesh:
    """Unit cube centred at the origin (side 1 m), 4 vertices per face so flat shading looks right."""
    v: list[list[float]] = []
    f: list[list[int]] = []
    for axis in range(3):
        for sign in (-0.5, 0.5):
            a, b = [i for i in range(3) if i != axis]
            base = len(v)
            for u, w in ((-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)):
                p = [0.0, 0.0, 0.0]
                p[axis], p[a], p[b] = sign, u, w
                v.append(p)
            # outward winding: flip for the negative faces and for the odd permutation (axis 1)
            flip = (sign < 0) != (axis == 1)
            tris = [[0, 1, 2], [0, 2, 3]] if not flip else [[0, 2, 1], [0, 3, 2]]
            f += [[base + t[0], base + t[1], base + t[2]] for t in tris]
    return np.asarray(v, np.float32), np.asarray(f, np.uint32)


def cylinder(segments: int = 16) -> Mesh:
    """Unit cylinder along z: radius 1, from z = −0.5 to 0.5, closed."""
    ang = np.linspace(0, 2 * math.pi, segments, endpoint=False)
    ring = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    bottom = np.column_stack([ring, np.full(segments, -0.5)])
    top = np.column_stack([ring, np.full(segments, 0.5)])
    v = np.vstack([bottom, top, [[0, 0, -0.5], [0, 0, 0.5]]])
    cb, ct = 2 * segments, 2 * segments + 1
    f = []
    for i in range(segments):
        j = (i + 1) % segments
        f += [[i, j, segments + j], [i, segments + j, segments + i]]
        f += [[cb, j, i], [ct, segments + i, segments + j]]
    return v.astype(np.float32), np.asarray(f, np.uint32)


def sphere(subdiv: int = 1) -> Mesh:
    """Unit icosphere (radius 1)."""
    t = (1 + math.sqrt(5)) / 2
    v = [
        [-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
        [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1],
    ]  # fmt: skip
    f = [
        [0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2],
        [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5],
        [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1],
    ]  # fmt: skip
    verts = [np.asarray(p, float) / np.linalg.norm(p) for p in v]
    for _ in range(subdiv):
        cache: dict[tuple[int, int], int] = {}

        def mid(a: int, b: int, cache: dict[tuple[int, int], int] = cache) -> int:
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = verts[a] + verts[b]
                verts.append(m / np.linalg.norm(m))
                cache[key] = len(verts) - 1
            return cache[key]

        nf = []
        for a, b, c in f:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            nf += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
        f = nf
    return np.asarray(verts, np.float32), np.asarray(f, np.uint32)


def merge(*parts: Mesh) -> Mesh:
    """One mesh from several."""
    vs, fs, off = [], [], 0
    for v, f in parts:
        vs.append(v)
        fs.append(f + off)
        off += len(v)
    return np.vstack(vs).astype(np.float32), np.vstack(fs).astype(np.uint32)


def transformed(mesh: Mesh, scale: tuple[float, float, float], offset: tuple[float, float, float]) -> Mesh:
    """``mesh`` scaled per axis then moved by ``offset``."""
    v, f = mesh
    return (v * np.asarray(scale, np.float32) + np.asarray(offset, np.float32)).astype(np.float32), f


def quadrotor(arm: float, rotor_radius: float, half_size: tuple[float, float, float]) -> Mesh:
    """A quad-X drone in its body frame (FLU): body box, two crossed arms, four rotor discs, a nose."""
    hx, hy, hz = half_size
    a = arm / math.sqrt(2)
    parts = [transformed(box(), (2 * hx, 2 * hy, 2 * hz), (0, 0, 0))]
    c, s = math.cos(math.pi / 4), math.sin(math.pi / 4)
    bar = box()[0] * np.array([2 * arm, 0.12 * arm, 0.08 * arm], np.float32)
    for rot in (1.0, -1.0):
        r = np.array([[c, -rot * s, 0], [rot * s, c, 0], [0, 0, 1]], np.float32)
        parts.append(((bar @ r.T).astype(np.float32), box()[1]))
    for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
        parts.append(
            transformed(cylinder(12), (rotor_radius, rotor_radius, 0.03 * arm), (sx * a, sy * a, hz))
        )
    parts.append(transformed(box(), (0.6 * hx, 0.5 * hy, 0.6 * hz), (hx * 1.2, 0, 0)))  # nose: forward
    return merge(*parts)


def car(length: float = 6.0, width: float = 2.4, height: float = 2.2) -> Mesh:
    """A car / truck body whose base is at z = 0, forward along +x: a chassis and a cab."""
    return merge(
        transformed(box(), (length, width, 0.55 * height), (0, 0, 0.2 * height + 0.275 * height)),
        transformed(box(), (0.35 * length, 0.95 * width, 0.45 * height), (0.28 * length, 0, 0.775 * height)),
    )


def yaw_wxyz(yaw: np.ndarray) -> np.ndarray:
    """(K, 4) scalar-first quaternions of rotations by ``yaw`` (K,) rad about +z."""
    yaw = np.asarray(yaw, float)
    out = np.zeros((yaw.size, 4))
    out[:, 0] = np.cos(yaw / 2)
    out[:, 3] = np.sin(yaw / 2)
    return out


def euler_to_wxyz(roll_deg: np.ndarray, pitch_deg: np.ndarray, yaw_deg: np.ndarray) -> np.ndarray:
    """(K, 4) scalar-first quaternions from ZYX Euler angles in degrees (inverse of the recorder's)."""
    return quat_from_euler(*(np.radians(np.asarray(a, float)) for a in (roll_deg, pitch_deg, yaw_deg)))
