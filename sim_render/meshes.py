"""Low-polygon meshes for bodies pybullet has no cheap primitive for (the rat).

The tiny renderer's spheres and capsules are finely tessellated and cost frame time even
out of view; these few-dozen-triangle meshes look the same at the camera's resolution.
Each function returns (vertices, indices, normals) lists as `createVisualShape` takes them.
"""

from __future__ import annotations

import math

import numpy as np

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


def quads(faces: list[Face], max_cell_m: float = 0.4) -> tuple[Mesh, list[tuple[float, float]]]:
    """Flat quads as one mesh, each split into a grid of cells at most `max_cell_m` wide.

    The tiny renderer scans every triangle's screen bounding box, so a wall or floor made
    of two huge triangles costs whole-screen scans even where little of it shows; small
    cells keep the scan to what is in view. Normals face the side from which the corners
    turn counter-clockwise; corners and uvs are interpolated bilinearly.

    Returns:
        The mesh (vertices, indices, normals) and the vertices' texture uvs.
    """
    verts: list[tuple[float, float, float]] = []
    idx: list[int] = []
    normals: list[tuple[float, float, float]] = []
    uvs: list[tuple[float, float]] = []
    for corners, face_uvs in faces:
        p = np.asarray(corners, dtype=np.float64)
        t = np.asarray(face_uvs, dtype=np.float64)
        n = np.cross(p[1] - p[0], p[2] - p[0])
        n /= np.linalg.norm(n)
        nu = max(1, math.ceil(np.linalg.norm(p[1] - p[0]) / max_cell_m))
        nv = max(1, math.ceil(np.linalg.norm(p[3] - p[0]) / max_cell_m))
        start = len(verts)
        for j in range(nv + 1):
            b = j / nv
            for i in range(nu + 1):
                a = i / nu
                w = np.array([(1 - a) * (1 - b), a * (1 - b), a * b, (1 - a) * b])
                verts.append(tuple((w @ p).tolist()))
                uvs.append(tuple((w @ t).tolist()))
                normals.append(tuple(n.tolist()))
        for j in range(nv):
            for i in range(nu):
                k = start + j * (nu + 1) + i
                idx += [k, k + 1, k + nu + 2, k, k + nu + 2, k + nu + 1]
    return (verts, idx, normals), uvs
