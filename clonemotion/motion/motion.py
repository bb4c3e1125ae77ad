"""``Motion``: a skeleton moving over time (conventions: see :mod:`clonemotion.kinematics`)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.spatial.transform import Rotation

from clonemotion.errors import MotionError
from clonemotion.kinematics import Skeleton, forward_kinematics

MAX_FPS = 1000.0  # no tracker or display needs more; a typo must not fill the disk


@dataclass(frozen=True, eq=False)
class Motion:
    """Frames sampled at ``fps``: root positions ``(F, 3)`` and local rotations ``(F, J, 4)``.

    ``joint_offsets_m`` ``(F, J, 3)`` is present only when some joint moves along its bone over
    time (BVH translation channels on non-root joints); otherwise the skeleton's rest offsets
    hold in every frame. Frame ``k`` is at ``t_s = k / fps``.
    """

    skeleton: Skeleton
    fps: float
    root_positions_m: np.ndarray
    local_quats: np.ndarray
    joint_offsets_m: np.ndarray | None = None

    def __post_init__(self) -> None:
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise MotionError(f"a motion needs a positive frame rate, got {self.fps}")
        root = np.asarray(self.root_positions_m, dtype=np.float64)
        quats = np.asarray(self.local_quats, dtype=np.float64)
        frames, joints = len(root), self.skeleton.joint_count
        if root.shape != (frames, 3) or quats.shape != (frames, joints, 4):
            raise MotionError(f"a motion of {joints} joints needs root positions (F, 3) and "
                              f"rotations (F, {joints}, 4); got {root.shape}, {quats.shape}")
        if frames == 0:
            raise MotionError("a motion needs at least one frame")
        object.__setattr__(self, "root_positions_m", root)
        object.__setattr__(self, "local_quats", quats)
        if self.joint_offsets_m is not None:
            offsets = np.asarray(self.joint_offsets_m, dtype=np.float64)
            if offsets.shape != (frames, joints, 3):
                raise MotionError(f"per-frame joint offsets must be ({frames}, {joints}, 3), "
                                  f"got {offsets.shape}")
            object.__setattr__(self, "joint_offsets_m", offsets)

    @property
    def frame_count(self) -> int:
        return len(self.root_positions_m)

    @property
    def duration_s(self) -> float:
        """Time of the last frame (a one-frame motion lasts 0 s)."""
        return (self.frame_count - 1) / self.fps

    @property
    def times_s(self) -> np.ndarray:
        return np.arange(self.frame_count) / self.fps

    @cached_property
    def positions_m(self) -> np.ndarray:
        """World positions of every joint in every frame, ``(F, J, 3)`` (computed once)."""
        return forward_kinematics(self.skeleton, self.root_positions_m, self.local_quats,
                                  self.joint_offsets_m)

    def frames(self, start: int, stop: int | None = None) -> Motion:
        """Frames ``start`` up to (not including) ``stop``, as a new motion."""
        chosen = slice(start, stop)
        if len(range(*chosen.indices(self.frame_count))) == 0:
            raise MotionError(f"frames {start}:{stop} of a {self.frame_count}-frame motion "
                              "leave nothing")
        return Motion(self.skeleton, self.fps, self.root_positions_m[chosen],
                      self.local_quats[chosen],
                      None if self.joint_offsets_m is None else self.joint_offsets_m[chosen])

    def resampled(self, fps: float) -> Motion:
        """The same movement sampled at ``fps``: slerp for rotations, linear for positions.

        The new frames cover the original duration from t = 0; downsampling does not filter,
        so detail faster than the new rate is lost rather than smoothed.
        """
        if not (np.isfinite(fps) and 0 < fps <= MAX_FPS):
            raise MotionError(f"cannot resample to {fps} frames per second; give a rate above "
                              f"0 and at most {MAX_FPS:g}")
        if fps == self.fps:
            return self
        count = int(np.floor(self.duration_s * fps + 1e-9)) + 1
        source_position = np.arange(count) * (self.fps / fps)
        lower = np.minimum(np.floor(source_position).astype(np.intp), self.frame_count - 1)
        upper = np.minimum(lower + 1, self.frame_count - 1)
        fraction = source_position - lower

        def lerp(values: np.ndarray) -> np.ndarray:
            shape = (-1,) + (1,) * (values.ndim - 1)
            weight = fraction.reshape(shape)
            return values[lower] * (1.0 - weight) + values[upper] * weight

        joints = self.skeleton.joint_count
        start = Rotation.from_quat(self.local_quats[lower].reshape(-1, 4))
        end = Rotation.from_quat(self.local_quats[upper].reshape(-1, 4))
        step = (start.inv() * end).as_rotvec() * np.repeat(fraction, joints)[:, None]
        quats = (start * Rotation.from_rotvec(step)).as_quat().reshape(count, joints, 4)
        offsets = None if self.joint_offsets_m is None else lerp(self.joint_offsets_m)
        return Motion(self.skeleton, float(fps), lerp(self.root_positions_m), quats, offsets)
