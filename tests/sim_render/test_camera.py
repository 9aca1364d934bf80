"""Tests for sim_render.camera: intrinsics, pybullet matrices, projection, mirroring."""

import math

import numpy as np
import pybullet as pb
import pytest

from ledcomm.errors import ConfigError
from sim_render.camera import MAX_IMAGE_SIDE, Camera, depth_from_buffer, look_pose
from sim_render.config import CameraConfig


def _camera(yaw: float = 0.3, pitch: float = -0.2) -> Camera:
    return Camera(320, 240, 60.0, look_pose(np.array([0.1, -0.2, 0.15]), yaw, pitch))


class TestCamera:
    def test_intrinsics(self) -> None:
        cam = _camera()
        k = cam.intrinsics
        assert k[0, 0] == pytest.approx(160.0 / math.tan(math.radians(30.0)))
        assert (k[0, 2], k[1, 2]) == (160.0, 120.0)
        assert cam.vfov_deg < cam.hfov_deg

    def test_view_matrix_matches_pybullet(self) -> None:
        cam = _camera()
        eye = cam.position
        ours = np.array(cam.view_matrix())
        theirs = np.array(
            pb.computeViewMatrix(eye.tolist(), (eye + cam.pose[:3, 2]).tolist(), (-cam.pose[:3, 1]).tolist())
        )
        np.testing.assert_allclose(ours, theirs, atol=1e-6)

    def test_projection_of_optical_axis_is_centre(self) -> None:
        cam = _camera()
        uv, z = cam.project(cam.position + 2.0 * cam.pose[:3, 2])
        np.testing.assert_allclose(uv, [160.0, 120.0], atol=1e-9)
        assert z == pytest.approx(2.0)

    def test_mirror_flips_image(self) -> None:
        cam = _camera(yaw=0.2)
        normal, offset = np.array([-1.0, 0.0, 0.0]), -1.5  # the plane x = 1.5
        mirror = cam.mirrored(normal, offset)
        point = np.array([0.6, 0.1, 0.1])
        image_of_point = point - 2.0 * (normal @ point - offset) * normal
        uv_direct, _ = cam.project(image_of_point)
        uv_mirror, _ = mirror.project(point)
        assert uv_mirror[0] == pytest.approx(cam.width - uv_direct[0])
        assert uv_mirror[1] == pytest.approx(uv_direct[1])
        assert np.linalg.det(mirror.pose[:3, :3]) == pytest.approx(1.0)

    def test_depth_buffer_conversion(self) -> None:
        near, far = 0.1, 10.0
        z = np.array([[0.5, 2.0]])
        buf = (far + near - 2 * far * near / z) / (far - near) * 0.5 + 0.5
        np.testing.assert_allclose(depth_from_buffer(buf, near, far), z, rtol=1e-5)

    @pytest.mark.parametrize(
        ("kwargs", "message"),
        [
            ({"width": 0}, r"Camera\.width must be an integer in 1\.\.8192, got 0"),
            ({"width": 100000, "height": 100000}, r"Camera\.width must be an integer in 1\.\.8192, got 100000"),
            ({"height": 8193}, r"Camera\.height must be an integer in 1\.\.8192, got 8193"),
            ({"width": 32.5}, r"Camera\.width must be an integer in 1\.\.8192, got 32\.5"),
            ({"width": math.nan}, r"Camera\.width must be an integer in 1\.\.8192, got nan"),
            ({"width": True}, r"Camera\.width must be an integer"),
            ({"hfov_deg": 180.0}, r"hfov_deg must be in \(0, 170\), got 180\.0"),
            ({"hfov_deg": math.nan}, r"Camera\.hfov_deg must be in \(0, 170\), got nan"),
            ({"hfov_deg": "60"}, r"Camera\.hfov_deg must be in \(0, 170\), got '60'"),
            ({"near": 2.0, "far": 1.0}, r"0 < near < far"),
            ({"far": math.inf}, r"finite 0 < near < far, got near=0\.02, far=inf"),
            ({"pose": np.full((4, 4), math.nan)}, r"Camera\.pose must be finite"),
            ({"pose": np.eye(3)}, r"Camera\.pose must be 4x4, got shape \(3, 3\)"),
            ({"pose": "eye"}, r"Camera\.pose must be a 4x4 array of numbers, got str"),
            ({"focal_px": math.nan}, r"Camera\.focal_px must be a finite number > 0 or None, got nan"),
            ({"focal_px": -5.0}, r"Camera\.focal_px must be a finite number > 0 or None, got -5\.0"),
            ({"principal": (math.nan, 120.0)}, r"Camera\.principal must be two finite numbers"),
            ({"principal": 160.0}, r"Camera\.principal must be two finite numbers \(cx, cy\) or None, got 160\.0"),
        ],
    )
    def test_invalid(self, kwargs: dict, message: str) -> None:
        args = {"width": 320, "height": 240, "hfov_deg": 60.0, "pose": np.eye(4)} | kwargs
        with pytest.raises(ConfigError, match=message):
            Camera(**args)

    def test_size_bound_is_the_render_config_s(self) -> None:
        """One bound for both: a config that validates builds cameras that do."""
        assert CameraConfig.bounds("width") == CameraConfig.bounds("height") == (1, MAX_IMAGE_SIDE)
        Camera(MAX_IMAGE_SIDE, 1, 60.0, np.eye(4))  # built, never rendered

    def test_numpy_sizes_become_ints(self) -> None:
        cam = Camera(np.int64(320), np.int64(240), 60.0, np.eye(4))
        assert type(cam.width) is int and type(cam.height) is int

    def test_crop_may_put_the_principal_point_outside(self) -> None:
        """A crop away from the centre (a mirror view's columns) has its principal point outside its pixels."""
        crop = _camera().crop(200, 0, 300, 240)
        assert crop.centre == (-40.0, 120.0)
