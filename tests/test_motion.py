"""The Motion type: slicing and resampling (clonemotion.motion.motion)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from clonemotion.errors import MotionError
from clonemotion.kinematics import Skeleton
from clonemotion.motion import Motion


def turning(frames: int, fps: float) -> Motion:
    """A two-joint motion whose root turns about Y at 90° a second and slides along X."""
    skeleton = Skeleton(("root", "tip"), np.array([-1, 0]), np.array([[0, 0, 0], [1.0, 0, 0]]))
    times = np.arange(frames) / fps
    quats = np.tile([0, 0, 0, 1.0], (frames, 2, 1))
    quats[:, 0] = Rotation.from_euler("Y", 90 * times[:, None], degrees=True).as_quat()
    root = np.zeros((frames, 3))
    root[:, 0] = times
    return Motion(skeleton, fps, root, quats)


def test_timing_properties():
    motion = turning(121, 120.0)
    assert motion.duration_s == pytest.approx(1.0)
    assert motion.times_s[-1] == pytest.approx(1.0)


def test_downsampling_keeps_the_frames_on_the_new_grid():
    motion = turning(121, 120.0)
    half = motion.resampled(60.0)
    assert half.frame_count == 61 and half.fps == 60.0
    np.testing.assert_allclose(half.positions_m, motion.positions_m[::2], atol=1e-12)


def test_upsampling_slerps_rotations_and_interpolates_positions():
    motion = turning(3, 1.0)  # 0°, 90°, 180° at 0, 1, 2 s
    double = motion.resampled(2.0)
    assert double.frame_count == 5
    angle = np.degrees(Rotation.from_quat(double.local_quats[1, 0]).magnitude())
    assert angle == pytest.approx(45.0)
    assert double.root_positions_m[1, 0] == pytest.approx(0.5)
    np.testing.assert_allclose(double.positions_m[1, 1], [0.5 + np.cos(np.pi / 4), 0,
                                                          -np.sin(np.pi / 4)], atol=1e-12)


def test_resampling_to_a_bad_rate_is_refused():
    with pytest.raises(MotionError):
        turning(4, 30.0).resampled(0.0)


def test_frames_slices_and_refuses_empty_slices():
    motion = turning(10, 30.0)
    part = motion.frames(2, 5)
    assert part.frame_count == 3
    np.testing.assert_allclose(part.root_positions_m, motion.root_positions_m[2:5])
    with pytest.raises(MotionError):
        motion.frames(5, 5)


def test_motion_checks_its_arrays():
    skeleton = Skeleton(("root",), np.array([-1]), np.zeros((1, 3)))
    with pytest.raises(MotionError):
        Motion(skeleton, 30.0, np.zeros((2, 3)), np.zeros((3, 1, 4)))
    with pytest.raises(MotionError):
        Motion(skeleton, 0.0, np.zeros((1, 3)), np.zeros((1, 1, 4)))
    with pytest.raises(MotionError):
        Motion(skeleton, 30.0, np.zeros((0, 3)), np.zeros((0, 1, 4)))
