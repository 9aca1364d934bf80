"""Pinhole cameras: pose, intrinsics, projection, pybullet matrices and mirroring.

Conventions (OpenCV): camera x to the right, y down, z forward (optical axis). A pose is
the 4×4 camera-to-world transform. Pixel (0, 0) is the top-left corner of the top-left
pixel, so the centre of pixel (i, j) is at (j + 0.5, i + 0.5); boxes are xyxy in these
continuous pixel coordinates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ledcomm.errors import ConfigError
from ledcomm.values import is_integer, is_real

WORLD_UP = np.array([0.0, 0.0, 1.0])

MAX_IMAGE_SIDE = 8192
"""Largest image width or height in pixels a camera renders (pybullet allocates the full frame up front)."""

MAX_HFOV_DEG = 170.0
"""A camera's horizontal field of view lies in (0, MAX_HFOV_DEG) degrees."""


def check_image_size(width: object, height: object, where: str) -> tuple[int, int]:
    """`(width, height)` as ints when both are integers in 1..`MAX_IMAGE_SIDE`.

    Raises:
        ConfigError: `{where}.width must be an integer in 1..8192, got ...` (or `.height`).
    """
    for name, value in (("width", width), ("height", height)):
        if not is_integer(value) or not 1 <= value <= MAX_IMAGE_SIDE:
            raise ConfigError(f"{where}.{name} must be an integer in 1..{MAX_IMAGE_SIDE}, got {value!r}")
    return int(width), int(height)


@dataclass(frozen=True)
class Camera:
    """A pinhole camera in the world.

    Attributes:
        width: image width in pixels, an integer in 1..`MAX_IMAGE_SIDE`.
        height: image height in pixels, an integer in 1..`MAX_IMAGE_SIDE`.
        hfov_deg: horizontal field of view in degrees, in (0, 170).
        pose: (4, 4) float64 camera-to-world transform (OpenCV axes), finite.
        near: near clipping distance in metres (> 0, finite).
        far: far clipping distance in metres (> near, finite).
        focal_px: focal length in pixels (finite, > 0); None derives it from `hfov_deg` and `width`.
        principal: (cx, cy) principal point in pixels (finite; a crop's may lie outside its
            image); None is the image centre.

    Raises:
        ConfigError: a field out of its range, named (`Camera.width must be ...`).
    """

    width: int
    height: int
    hfov_deg: float
    pose: np.ndarray = field(repr=False)
    near: float = 0.02
    far: float = 12.0
    focal_px: float | None = None
    principal: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        width, height = check_image_size(self.width, self.height, "Camera")
        if not is_real(self.hfov_deg) or not 0.0 < self.hfov_deg < MAX_HFOV_DEG:
            raise ConfigError(f"Camera.hfov_deg must be in (0, {MAX_HFOV_DEG:g}), got {self.hfov_deg!r}")
        if not (is_real(self.near) and is_real(self.far) and 0.0 < self.near < self.far):
            raise ConfigError(f"Camera needs finite 0 < near < far, got near={self.near!r}, far={self.far!r}")
        try:
            pose = np.asarray(self.pose, dtype=np.float64)
        except (TypeError, ValueError):
            raise ConfigError(f"Camera.pose must be a 4x4 array of numbers, got {type(self.pose).__name__}") from None
        if pose.shape != (4, 4):
            raise ConfigError(f"Camera.pose must be 4x4, got shape {pose.shape}")
        if not np.isfinite(pose).all():
            raise ConfigError("Camera.pose must be finite (it holds NaN or inf)")
        if self.focal_px is not None and not (is_real(self.focal_px) and self.focal_px > 0.0):
            raise ConfigError(f"Camera.focal_px must be a finite number > 0 or None, got {self.focal_px!r}")
        if self.principal is not None:
            try:
                cx, cy = self.principal
            except (TypeError, ValueError):
                cx = cy = None
            if not (is_real(cx) and is_real(cy)):
                raise ConfigError(f"Camera.principal must be two finite numbers (cx, cy) or None, "
                                  f"got {self.principal!r}")
        object.__setattr__(self, "width", width)
        object.__setattr__(self, "height", height)
        object.__setattr__(self, "pose", pose)

    @property
    def fx(self) -> float:
        """Focal length in pixels (square pixels: fx = fy)."""
        if self.focal_px is not None:
            return self.focal_px
        return 0.5 * self.width / math.tan(math.radians(self.hfov_deg) / 2.0)

    @property
    def centre(self) -> tuple[float, float]:
        """Principal point (cx, cy) in pixels."""
        return self.principal if self.principal is not None else (self.width / 2.0, self.height / 2.0)

    @property
    def vfov_deg(self) -> float:
        """Vertical field of view in degrees (of a centred image of this height)."""
        return math.degrees(2.0 * math.atan(0.5 * self.height / self.fx))

    @property
    def intrinsics(self) -> np.ndarray:
        """(3, 3) camera matrix K."""
        f = self.fx
        cx, cy = self.centre
        return np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])

    def crop(self, x0: int, y0: int, x1: int, y1: int) -> Camera:
        """The camera that renders only pixels [x0, x1) × [y0, y1) of this one, at the same scale."""
        cx, cy = self.centre
        return Camera(x1 - x0, y1 - y0, self.hfov_deg, self.pose, self.near, self.far, self.fx, (cx - x0, cy - y0))

    @property
    def position(self) -> np.ndarray:
        """(3,) camera centre in world metres."""
        return self.pose[:3, 3]

    def view_matrix(self) -> list[float]:
        """pybullet (OpenGL, column-major) view matrix."""
        r = self.pose[:3, :3]
        eye = self.pose[:3, 3]
        # OpenGL camera axes: x right, y up, z backwards.
        gl = np.stack([r[:, 0], -r[:, 1], -r[:, 2]], axis=1)
        view = np.eye(4)
        view[:3, :3] = gl.T
        view[:3, 3] = -gl.T @ eye
        return view.T.reshape(-1).tolist()

    def projection_matrix(self) -> list[float]:
        """pybullet (OpenGL, column-major) projection matrix for this camera's intrinsics."""
        w, h, f_px = self.width, self.height, self.fx
        cx, cy = self.centre
        n, f = self.near, self.far
        proj = np.zeros((4, 4))
        proj[0, 0] = 2.0 * f_px / w
        proj[1, 1] = 2.0 * f_px / h
        # Off-centre terms for the principal point, plus half a pixel: the tiny renderer
        # samples pixel centres half a pixel right of and above the ideal pinhole
        # (measured), and this shift puts its image on `intrinsics` exactly.
        proj[0, 2] = 1.0 - 2.0 * cx / w + 1.0 / w
        proj[1, 2] = 2.0 * cy / h - 1.0 + 1.0 / h
        proj[2, 2] = -(f + n) / (f - n)
        proj[2, 3] = -2.0 * f * n / (f - n)
        proj[3, 2] = -1.0
        return proj.T.reshape(-1).tolist()

    def to_camera(self, points: np.ndarray) -> np.ndarray:
        """World points (..., 3) to camera coordinates (..., 3)."""
        r = self.pose[:3, :3]
        return (np.asarray(points, dtype=np.float64) - self.pose[:3, 3]) @ r

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project world points (..., 3).

        Returns:
            uv: (..., 2) pixel coordinates (meaningless where z <= 0).
            z: (...,) depth along the optical axis in metres.
        """
        pc = self.to_camera(points)
        z = pc[..., 2]
        safe = np.where(np.abs(z) < 1e-9, 1e-9, z)
        f = self.fx
        cx, cy = self.centre
        uv = np.stack([f * pc[..., 0] / safe + cx, f * pc[..., 1] / safe + cy], axis=-1)
        return uv, z

    def mirrored(self, normal: np.ndarray, offset: float) -> Camera:
        """The proper camera whose image, flipped left-right, shows this camera's mirror view.

        The mirror is the plane `normal · x = offset` (unit normal). Reflecting the pose
        flips handedness; negating the x axis makes it a rotation again, which is the
        left-right flip of the image.
        """
        n = np.asarray(normal, dtype=np.float64)
        house = np.eye(3) - 2.0 * np.outer(n, n)
        r = house @ self.pose[:3, :3]
        r[:, 0] = -r[:, 0]
        pose = np.eye(4)
        pose[:3, :3] = r
        eye = self.pose[:3, 3]
        pose[:3, 3] = eye - 2.0 * (n @ eye - offset) * n
        cx, cy = self.centre
        return Camera(self.width, self.height, self.hfov_deg, pose, self.near, self.far, self.fx, (self.width - cx, cy))


def look_pose(eye: np.ndarray, yaw: float, pitch: float) -> np.ndarray:
    """Camera-to-world pose at `eye` looking along heading `yaw`, tilted by `pitch`.

    Args:
        eye: (3,) camera centre, metres.
        yaw: heading in radians (0 = +x, counter-clockwise).
        pitch: radians, positive looks up, in (-pi/2, pi/2).
    """
    cp, sp = math.cos(pitch), math.sin(pitch)
    fwd = np.array([math.cos(yaw) * cp, math.sin(yaw) * cp, sp])
    right = np.array([math.sin(yaw), -math.cos(yaw), 0.0])
    down = np.cross(fwd, right)
    pose = np.eye(4)
    pose[:3, 0] = right
    pose[:3, 1] = down
    pose[:3, 2] = fwd
    pose[:3, 3] = eye
    return pose


def depth_from_buffer(buffer: np.ndarray, near: float, far: float) -> np.ndarray:
    """Convert pybullet's non-linear depth buffer (H, W) in [0, 1] to metres along the optical axis."""
    d = np.asarray(buffer, dtype=np.float32)
    return (far * near / (far - (far - near) * d)).astype(np.float32)
