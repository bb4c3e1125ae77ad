"""Posture-based retargeting (clonemotion.retarget.posture) on the bundled dances, for bodies
0.8 and 1.25 times the size the choreography was written for."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from clonemotion.kinematics import GAME_JOINTS, Body
from clonemotion.retarget.posture import MET_TOLERANCE_M, copy_onto, retarget
from clonemotion.songs.choreo import load_choreography

SONGS = Path(__file__).resolve().parents[1] / "songs"
REFERENCE_STATURE_M = 1.72  # the default game skeleton the choreographies are written on
CASES = [(song, scale) for song in ("first-steps", "neon-shuffle", "thunder-stomp")
         for scale in (0.8, 1.25)]


@pytest.fixture(scope="module")
def retargeted():
    results = {}
    for song, scale in CASES:
        reference = load_choreography(SONGS / song / "choreo.toml")
        results[song, scale] = (reference,
                                retarget(reference, Body.from_stature(scale * REFERENCE_STATURE_M)))
    return results


def limb_end(part: str) -> bool:
    """Hands, feet, their tips and the fixed parts: the contacts a limb's IK places exactly."""
    return not part.endswith(("_elbow", "_knee")) and part != "head"


@pytest.mark.parametrize("song, scale", CASES)
def test_hand_and_foot_contacts_are_met_within_5_mm(retargeted, song, scale):
    reference, result = retargeted[song, scale]
    assert len(result.contacts) > 20
    for contact, miss in zip(result.contacts, result.misses_m):
        if limb_end(contact.part) and limb_end(contact.other):
            assert miss <= MET_TOLERANCE_M, (contact, miss)


@pytest.mark.parametrize("song, scale", CASES)
def test_frames_far_from_contacts_keep_their_joint_angles(retargeted, song, scale):
    reference, result = retargeted[song, scale]
    near = np.zeros(reference.frame_count, dtype=bool)
    half_second = int(0.5 * reference.fps)
    for contact in result.contacts:
        near[max(0, contact.start_frame - half_second): contact.end_frame + half_second + 1] = True
    far = ~near
    assert far.sum() > 300
    change = (Rotation.from_quat(reference.local_quats[far].reshape(-1, 4)).inv()
              * Rotation.from_quat(result.motion.local_quats[far].reshape(-1, 4))).magnitude()
    assert np.degrees(change.max()) < 1.0


def angular_speed(motion) -> np.ndarray:
    quats = motion.local_quats
    before = Rotation.from_quat(quats[:-1].reshape(-1, 4))
    after = Rotation.from_quat(quats[1:].reshape(-1, 4))
    return (before.inv() * after).magnitude() * motion.fps


@pytest.mark.parametrize("song, scale", CASES)
def test_retargeting_adds_no_jerk(retargeted, song, scale):
    reference, result = retargeted[song, scale]
    assert angular_speed(result.motion).max() <= 1.2 * angular_speed(reference).max()


def test_copying_scales_segments_and_the_path():
    reference = load_choreography(SONGS / "first-steps" / "choreo.toml")
    body = Body.from_stature(1.5)
    copied = copy_onto(reference, body)
    np.testing.assert_array_equal(copied.local_quats, reference.local_quats)
    lengths = dict(zip(GAME_JOINTS, reference.skeleton.bone_lengths_m))
    ratio = (body.thigh_m + body.shin_m) / (lengths["left_knee"] + lengths["left_foot"])
    np.testing.assert_allclose(copied.root_positions_m, reference.root_positions_m * ratio)
    new_lengths = dict(zip(GAME_JOINTS, copied.skeleton.bone_lengths_m))
    assert new_lengths["left_elbow"] == pytest.approx(body.upper_arm_m)
