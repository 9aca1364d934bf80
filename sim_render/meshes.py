"""Low-polygon meshes for bodies pybullet has no cheap primitive for (the rat).

The tiny renderer's spheres and capsules are finely tessellated and cost frame time even
out of view; these few-dozen-triangle meshes look the same at the camera's resolution.
Each function returns (vertices, indices, normals) lists as `createVisualShape` takes them.
"""

from __future__ import annotations

import math

Mesh = tuple[list[tuple[float, float, float]], list[int], list[tuple[float, float, float]]]
Face = tuple[list[tuple[float, float, float]], list[tuple[float, float]]]
"""A flat quad: 4 corners (counter-clockwise seen from the front) and their 4 texture uvs."""


def ellipsoid(rx: float, ry: float, rz: float, n_lat: int = 6, n_lon: int = 10) -> Mesh:
    """An ellipsoid with semi-axes (rx, ry, rz) metres, centred at the origin."""
    verts = [(0.0, 0.0, rz)]
    for i in range(1, n_lat):
        th = math.pi * i / n_lat
        for j in range(n_lon):
            ph = 2.0 * math.pi * j / n_lon
            verts.append((rx * math.sin(th) * math.cos(ph), ry * math.sin(th) * math.sin(ph), rz * math.cos(th)))
    verts.append((0.0, 0.0, -rz))
    idx: list[int] = []
    for j in range(n_lon):
        idx += [0, 1 + j, 1 + (j + 1) % n_lon]
    for i in range(n_lat - 2):
        for j in range(n_lon):
            a, b = 1 + i * n_lon + j, 1 + i * n_lon + (j + 1) % n_lon
            idx += [a, a + n_lon, b, b, a + n_lon, b + n_lon]
    last, ring = len(verts) - 1, 1 + (n_lat - 2) * n_lon
    for j in range(n_lon):
        idx += [ring + j, last, ring + (j + 1) % n_lon]
    normals = []
    for x, y, z in verts:
        nx, ny, nz = x / rx**2, y / ry**2, z / rz**2
        n = math.sqrt(nx * nx + ny * ny + nz * nz)
        normals.append((nx / n, ny / n, nz / n))
    return verts, idx, normals


def tapered_tube(length: float, r0: float, r1: float, sides: int = 5) -> Mesh:
    """A tube along -x from the origin, radius r0 at the root tapering to r1 (a tail)."""
    verts, normals = [], []
    for x, r in ((0.0, r0), (-length, r1)):
        for j in range(sides):
            a = 2.0 * math.pi * j / sides
            verts.append((x, r * math.cos(a), r * math.sin(a)))
            normals.append((0.0, math.cos(a), math.sin(a)))
    idx: list[int] = []
    for j in range(sides):
        a, b = j, (j + 1) % sides
        idx += [a, b, a + sides, b, b + sides, a + sides]
    return verts, idx, normals


def quads(faces: list[Face]) -> Mesh:
    """Flat quads as one mesh (normals face the side the corners turn counter-clockwise)."""
    verts: list[tuple[float, float, float]] = []
    idx: list[int] = []
    normals: list[tuple[float, float, float]] = []
    for corners, _uvs in faces:
        a, b, c = (tuple(map(float, p)) for p in corners[:3])
        u = (b[0] - a[0], b[1] - a[1], b[2] - a[2])
        v = (c[0] - a[0], c[1] - a[1], c[2] - a[2])
        n = (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])
        length = math.sqrt(sum(x * x for x in n))
        start = len(verts)
        verts += [tuple(map(float, p)) for p in corners]
        normals += [(n[0] / length, n[1] / length, n[2] / length)] * 4
        idx += [start, start + 1, start + 2, start, start + 2, start + 3]
    return verts, idx, normals


def quad_uvs(
    faces: list[tuple[list[tuple[float, float, float]], list[tuple[float, float]]]],
) -> list[tuple[float, float]]:
    """The texture coordinates of `quads(faces)`, in vertex order."""
    return [tuple(map(float, uv)) for _, uvs in faces for uv in uvs]
