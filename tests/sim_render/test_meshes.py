"""Tests for sim_render.meshes and sim_render.textures: valid meshes, seeded textures."""

import numpy as np
import pytest

from sim_render.meshes import ellipsoid, quads, tapered_tube
from sim_render.textures import ceiling, concrete_floor, hall_wall, painted_wall


class TestMeshes:
    @pytest.mark.parametrize("mesh", [ellipsoid(0.06, 0.03, 0.02), tapered_tube(0.1, 0.01, 0.002)])
    def test_valid_triangles(self, mesh) -> None:
        verts, idx, normals = mesh
        assert len(idx) % 3 == 0 and max(idx) < len(verts) and min(idx) >= 0
        np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-9)

    def test_ellipsoid_extent(self) -> None:
        verts = np.array(ellipsoid(0.06, 0.03, 0.02)[0])
        np.testing.assert_allclose(np.abs(verts).max(axis=0), [0.06, 0.03, 0.02], rtol=0.05)

    def test_quads_subdivide_and_interpolate(self) -> None:
        face = ([(0, 0, 0), (2, 0, 0), (2, 1, 0), (0, 1, 0)], [(0, 0), (1, 0), (1, 1), (0, 1)])
        (verts, idx, normals), uvs = quads([face], max_cell_m=0.5)
        assert len(verts) == 5 * 3 and len(idx) == 3 * 2 * 4 * 2
        np.testing.assert_allclose(normals, [(0.0, 0.0, 1.0)] * len(verts))
        for (x, y, _), (u, v) in zip(verts, uvs, strict=True):
            assert u == pytest.approx(x / 2) and v == pytest.approx(y)


class TestTextures:
    @pytest.mark.parametrize("make", [concrete_floor, painted_wall, hall_wall, ceiling])
    def test_seeded_rgb(self, make) -> None:
        a, b = make(np.random.default_rng(3)), make(np.random.default_rng(3))
        assert a.dtype == np.uint8 and a.ndim == 3 and a.shape[2] == 3
        assert a.tobytes() == b.tobytes()
        assert a.std() > 3.0  # not a flat colour

    @pytest.mark.parametrize("make", [concrete_floor, painted_wall, hall_wall, ceiling])
    def test_global_random_state_is_refused(self, make) -> None:
        with pytest.raises(TypeError, match=r"rng must be a numpy\.random\.Generator .* got module"):
            make(np.random, 16)
