"""Posture-based retargeting (clonemotion.retarget.posture) on the bundled dances, for bodies
0.8 and 1.25 times the size the choreography was written for."""

from __future__ import annotations

import re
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
    for contact, miss, superseded in zip(result.contacts, result.misses_m, result.superseded):
        if limb_end(contact.part) and limb_end(contact.other) and not superseded:
            assert miss <= MET_TOLERANCE_M, (contact, miss)


@pytest.mark.parametrize("song, scale", CASES)
def test_frames_far_from_contacts_keep_their_joint_angles(retargeted, song, scale):
    # Planted feet move the body over the floor, never a joint angle.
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


def sole_heights(motion) -> np.ndarray:
    soles = [GAME_JOINTS.index(j) for j in ("left_foot", "right_foot", "left_foot_end",
                                           "right_foot_end")]
    return motion.positions_m[:, soles, 1]


@pytest.mark.parametrize("song, scale", CASES)
def test_feet_stay_on_the_floor_and_planted_feet_do_not_slide(retargeted, song, scale):
    reference, result = retargeted[song, scale]
    assert sole_heights(result.motion).min() >= -1e-9
    copied = copy_onto(reference, Body.from_stature(scale * REFERENCE_STATURE_M))
    assert result.plants
    for motion, limit in ((result.motion, 0.003), (copied, None)):
        slides = []
        for foot, start, end in result.plants:
            ground = motion.positions_m[start:end + 1, GAME_JOINTS.index(foot + "_end")][:, [0, 2]]
            slides.append(np.linalg.norm(ground - ground[0], axis=1).max())
        if limit is None:
            assert max(slides) > 0.005  # without the correction the feet would slide
        else:
            assert max(slides) < limit


def test_unreachable_contacts_end_with_the_limb_stretched_toward_them():
    import dataclasses
    import tomllib

    from clonemotion.songs.choreo import compile_choreography

    dance = compile_choreography(tomllib.loads("""
bpm = 60
beats = 4
[[key]]
beat = 0
[[key]]
beat = 2
right_shoulder = [0, 40, -60]
touch = [["right_hand", "left_hip"]]
ease = "hold"
"""))
    measured = dataclasses.asdict(Body.from_stature(REFERENCE_STATURE_M))
    measured["upper_arm_m"] *= 0.55
    measured["forearm_m"] *= 0.55
    result = retarget(dance, Body(**measured))
    contact = next(c for c in result.contacts if (c.part, c.other) == ("right_hand", "left_hip"))
    miss = result.misses_m[result.contacts.index(contact)]
    assert miss > 0.05  # the short arm cannot get there
    frame = contact.end_frame
    at = {name: result.motion.positions_m[frame, GAME_JOINTS.index(name)]
          for name in ("right_shoulder", "right_elbow", "right_hand", "left_hip")}
    upper = at["right_elbow"] - at["right_shoulder"]
    lower = at["right_hand"] - at["right_elbow"]
    toward = at["left_hip"] - at["right_shoulder"]
    cosine = lambda a, b: np.dot(a, b) / np.linalg.norm(a) / np.linalg.norm(b)  # noqa: E731
    assert cosine(upper, lower) > 0.999 and cosine(upper, toward) > 0.99


def test_retarget_command_on_a_bundled_song(tmp_path, capsys):
    from clonemotion.cli import main
    from clonemotion.motion import read_bvh

    output = tmp_path / "small.bvh"
    assert main(["retarget", "thunder-stomp", "--folder", str(SONGS), "--height", "1.45",
                 "--output", str(output)]) == 0
    out = capsys.readouterr().out
    assert f"thunder-stomp on a body 1.45 m tall: 50 of 50 contacts met (within 5 mm); " \
        f"wrote {output}" in out
    motion = read_bvh(output, unit="cm").motion
    assert motion.frame_count == load_choreography(SONGS / "thunder-stomp" /
                                                   "choreo.toml").frame_count


def test_retarget_command_on_an_imported_corpus_dance(corpus, tmp_path, capsys):
    from clonemotion.cli import main

    path = corpus / "bvh" / "cmu_143_34.bvh"
    if not path.is_file():
        pytest.skip(f"{path} is not in this copy of the corpus")
    library = tmp_path / "songs"
    library.mkdir()
    assert main(["songs", "--folder", str(library), "import-bvh", str(path), "--title",
                 "Chicken Dance", "--drop-first-frame"]) == 0
    body = tmp_path / "player.toml"
    body.write_text("\n".join(f"{name} = {value}" for name, value in
                              __import__("dataclasses").asdict(Body.from_stature(1.9)).items()))
    capsys.readouterr()
    assert main(["retarget", "chicken-dance", "--folder", str(library), "--body", str(body),
                 "--output", str(tmp_path / "out.bvh")]) == 0
    out = capsys.readouterr().out
    assert "chicken-dance on a body 1.90 m tall:" in out and (tmp_path / "out.bvh").is_file()
    # the counts add up: met, not met (each listed), not met for another contact's sake
    counts = re.search(r"(\d+) of (\d+) contacts met \(within 5 mm\)"
                       r"(?:, (\d+) not met(?! because))?"
                       r"(?:, (\d+) not met because another contact held the same limbs)?", out)
    met, total, listed, given_up = (int(n or 0) for n in counts.groups())
    assert met + listed + given_up == total and out.count("  not met: ") == listed
    assert (library / "chicken-dance" / ".cache").is_dir()  # contacts kept with the song


def test_a_bad_body_file_is_one_clear_error(tmp_path, capsys):
    from clonemotion.cli import main

    body = tmp_path / "player.toml"
    body.write_text("upper_arm_m = 0.3\n")
    assert main(["retarget", "first-steps", "--folder", str(SONGS), "--body", str(body)]) == 1
    assert "missing" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["cmu_143_34.bvh", "cmu_143_35.bvh",
                                  "bandai_dance-short_normal_001.bvh"])
def test_real_dances_keep_their_contacts_on_other_bodies(corpus, name):
    from clonemotion.kinematics.body import skeleton_stature_m
    from clonemotion.motion import map_to_game, read_bvh

    path = corpus / "bvh" / name
    if not path.is_file():
        pytest.skip(f"{path} is not in this copy of the corpus")
    reference = map_to_game(read_bvh(path, drop_first_frame=name.startswith("cmu")).motion).motion
    stature = skeleton_stature_m(reference.skeleton)
    for scale in (0.8, 1.25):
        result = retarget(reference, Body.from_stature(scale * stature))
        for contact, miss, superseded in zip(result.contacts, result.misses_m,
                                             result.superseded):
            if limb_end(contact.part) and limb_end(contact.other) and not superseded:
                assert miss <= MET_TOLERANCE_M, (contact, miss)
        solved = [met for met, left in zip(result.met, result.superseded) if not left]
        assert sum(solved) >= 0.8 * len(solved)
        assert angular_speed(result.motion).max() <= 1.2 * angular_speed(reference).max()
        assert sole_heights(result.motion).min() >= -1e-9
