"""A calibrated camera: how a point of the world lands on its image.

Conventions (OpenCV's pinhole model): pixel coordinates ``(u, v)`` with the origin at the top
left of the image, ``u`` to the right, ``v`` down; the camera's own frame has +Z forward
(along the optical axis), +X right, +Y down. A world point ``x_world`` (metres, the game's world
frame: Y up, floor at Y = 0, the player facing -Z) is in camera coordinates
``x_cam = rotation @ x_world + translation_m``; then the intrinsic ``matrix`` (3x3) and the
``distortion`` coefficients (OpenCV's order: k1, k2, p1, p2, k3, ...) take it to pixels.

Shapes: points ``(N, 3)`` metres, pixels ``(N, 2)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CameraModel:
    """One camera's intrinsics and its pose in the world."""

    name: str
    image_size: tuple[int, int]  # (width, height) in pixels
    matrix: np.ndarray
    distortion: np.ndarray
    rotation: np.ndarray
    translation_m: np.ndarray

    def __post_init__(self) -> None:
        for field, shape in (("matrix", (3, 3)), ("rotation", (3, 3)), ("translation_m", (3,))):
            value = np.array(getattr(self, field), dtype=float)
            if value.shape != shape or not np.isfinite(value).all():
                raise ValueError(f"camera {self.name!r}: {field} must be finite {shape}, got "
                                 f"{value.shape}")
            value.setflags(write=False)
            object.__setattr__(self, field, value)
        distortion = np.array(self.distortion, dtype=float).reshape(-1)
        distortion.setflags(write=False)
        object.__setattr__(self, "distortion", distortion)
        if not np.allclose(self.rotation @ self.rotation.T, np.eye(3), atol=1e-6):
            raise ValueError(f"camera {self.name!r}: rotation is not a rotation matrix")

    @property
    def projection(self) -> np.ndarray:
        """``(3, 4)`` ``matrix @ [rotation | translation]`` (for undistorted pixels)."""
        return self.matrix @ np.hstack([self.rotation, self.translation_m[:, None]])

    @property
    def centre_m(self) -> np.ndarray:
        """Where the camera is in the world."""
        return -self.rotation.T @ self.translation_m

    def project(self, points_m: np.ndarray) -> np.ndarray:
        """Pixels ``(N, 2)`` of world points ``(N, 3)``, lens distortion included."""
        import cv2

        points = np.asarray(points_m, dtype=float).reshape(-1, 3)
        rvec, _ = cv2.Rodrigues(self.rotation)
        pixels, _ = cv2.projectPoints(points, rvec, self.translation_m, self.matrix,
                                      self.distortion)
        return pixels.reshape(-1, 2)

    def undistort(self, pixels: np.ndarray) -> np.ndarray:
        """Pixels ``(N, 2)`` as an ideal pinhole camera with the same ``matrix`` would see
        them (what the projection matrix and triangulation work with)."""
        import cv2

        points = np.asarray(pixels, dtype=float).reshape(-1, 1, 2)
        if not len(points):
            return np.empty((0, 2))
        return cv2.undistortPoints(points, self.matrix, self.distortion,
                                   P=self.matrix).reshape(-1, 2)
