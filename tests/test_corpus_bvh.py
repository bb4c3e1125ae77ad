"""Real BVH files made by others with real equipment (../shared/corpus/bvh): every one loads,
maps onto the game skeleton, and our FK and writer agree with the file."""

from __future__ import annotations

import numpy as np
import pytest

from clonemotion.kinematics import GAME_JOINTS
from clonemotion.motion import format_bvh, map_to_game, parse_bvh, read_bvh

# file, frames in the file, frames per second, unit the reader should guess, CMU T-pose frame
FILES = [
    ("cmu_93_03.bvh", 443, 120.0, "cmu", True),
    ("cmu_143_34.bvh", 784, 120.0, "cmu", True),
    ("cmu_143_35.bvh", 1280, 60.0, "cmu", True),
    ("bandai_dance-short_normal_001.bvh", 1901, 30.0, "cm", False),
]


@pytest.fixture(scope="module", params=FILES, ids=[f[0] for f in FILES])
def loaded(request, corpus):
    name, frames, fps, unit, tpose = request.param
    path = corpus / "bvh" / name
    if not path.is_file():
        pytest.skip(f"{path} is not in this copy of the corpus")
    return request.param, read_bvh(path, drop_first_frame=tpose)


def test_frame_rate_unit_and_frame_count_are_read_not_assumed(loaded):
    (name, frames, fps, unit, tpose), bvh = loaded
    assert bvh.motion.fps == fps
    assert bvh.unit == unit and bvh.unit_guessed
    assert bvh.motion.frame_count == frames - (1 if tpose else 0)


def test_bone_lengths_stay_constant_in_every_frame(loaded):
    _, bvh = loaded
    motion = bvh.motion
    skeleton = motion.skeleton
    positions = motion.positions_m
    lengths = np.linalg.norm(positions[:, 1:] - positions[:, skeleton.parents[1:]], axis=-1)
    # A joint whose translation channels carry the body through the room is not a bone.
    carried = np.zeros(skeleton.joint_count, dtype=bool)
    if motion.joint_offsets_m is not None:
        carried = np.ptp(motion.joint_offsets_m, axis=0).max(axis=1) > 1e-6
    bones = ~carried[1:]
    assert np.ptp(lengths[:, bones], axis=0).max() < 1e-6
    if "bandai" in bvh.source:
        assert [skeleton.names[j] for j in np.flatnonzero(carried)] == ["Hips"]


def test_joints_move_at_human_speeds_even_where_euler_angles_flip(loaded):
    # The Charleston's root Euler angles flip near ±90° around frame 260; positions must not.
    _, bvh = loaded
    motion = bvh.motion
    speeds = np.linalg.norm(np.diff(motion.positions_m, axis=0), axis=-1) * motion.fps
    assert speeds.max() < 15.0  # m/s: faster than any dancer's hand


def test_mapped_dancer_stands_like_a_person(loaded):
    (name, *_), bvh = loaded
    mapped = map_to_game(bvh.motion)
    assert mapped.rig == ("bandai" if "bandai" in name else "cmu")
    positions = mapped.motion.positions_m
    pelvis_height = np.median(positions[:, GAME_JOINTS.index("pelvis"), 1])
    head_top = np.percentile(positions[:, GAME_JOINTS.index("head_end"), 1], 95)
    assert 0.6 < pelvis_height < 1.15
    assert 1.2 < head_top < 2.0
    assert mapped.error_max_m < 0.10
    assert max(mapped.error_rms_m.values()) < 0.025


def test_bandai_dancer_hips_are_at_a_plausible_height(corpus):
    path = corpus / "bvh" / "bandai_dance-short_normal_001.bvh"
    if not path.is_file():
        pytest.skip(f"{path} is not in this copy of the corpus")
    motion = read_bvh(path).motion
    hips = motion.positions_m[:, motion.skeleton.index("Hips"), 1]
    assert 0.85 < np.median(hips) < 1.05  # metres: an adult standing or dancing upright


def test_our_writer_reads_back_to_the_same_joint_positions(loaded):
    _, bvh = loaded
    for channels in (bvh.channels, None):
        text = format_bvh(bvh.motion, unit="cm", channels=channels)
        again = parse_bvh(text.encode(), unit="cm").motion
        assert again.skeleton.names == bvh.motion.skeleton.names
        np.testing.assert_allclose(again.positions_m, bvh.motion.positions_m, atol=1e-6)
