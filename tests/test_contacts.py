"""Contacts in reference motions (clonemotion.retarget.contacts), checked against the touches
the bundled choreographies were written with, and on real dances."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from clonemotion.motion import Motion, map_to_game, read_bvh
from clonemotion.retarget import detect_contacts
from clonemotion.retarget.contacts import candidate_pairs
from clonemotion.songs.choreo import key_entries, load_choreography

SONGS = Path(__file__).resolve().parents[1] / "songs"
BUNDLED = ["first-steps", "neon-shuffle", "thunder-stomp"]


def test_pairs_are_typed_and_never_one_bone_apart():
    pairs = candidate_pairs()
    assert (1, "right_hand", "left_shoulder") in pairs
    assert (2, "left_hand", "right_hand") in pairs and (2, "left_hand", "right_knee") in pairs
    names = {(a, b) for _, a, b in pairs} | {(b, a) for _, a, b in pairs}
    assert ("head", "neck") not in names and ("left_hand", "left_elbow") not in names
    assert all(kind == 1 for kind, _, other in pairs if other == "neck")


@pytest.mark.parametrize("song_id", BUNDLED)
def test_every_authored_touch_is_found_at_its_beat(song_id):
    folder = SONGS / song_id
    document = tomllib.loads((folder / "choreo.toml").read_text())
    motion = load_choreography(folder / "choreo.toml")
    contacts = detect_contacts(motion)
    frames_per_beat = 60.0 / document["bpm"] * motion.fps
    for _, entry in key_entries(None, document):
        for joint, target in entry.get("touch", []):
            frame = int(round(entry["beat"] * frames_per_beat))
            found = [c for c in contacts if {c.part, c.other} == {joint, target}
                     and c.start_frame <= frame <= c.end_frame]
            assert found, f"{song_id}: {joint}–{target} at beat {entry['beat']} not found"


def test_standing_still_has_no_contacts():
    motion = load_choreography(SONGS / "first-steps" / "choreo.toml")
    count_in = motion.frames(0, int(4 * 60 / 96 * motion.fps))  # beats 0-4: standing
    assert detect_contacts(count_in) == []


def test_contact_point_is_in_the_body_frame():
    motion = load_choreography(SONGS / "first-steps" / "choreo.toml")
    clap = next(c for c in detect_contacts(motion) if {c.part, c.other} ==
                {"left_hand", "right_hand"})
    x, y, z = clap.point_m
    assert abs(x) < 0.05 and 0.2 < y < 0.7 and z < 0  # in front of the chest, on the midline


def test_only_game_skeleton_motions_are_accepted():
    from clonemotion.kinematics import Skeleton

    skeleton = Skeleton(("a",), np.array([-1]), np.zeros((1, 3)))
    with pytest.raises(ValueError):
        detect_contacts(Motion(skeleton, 30.0, np.zeros((1, 3)), np.tile([0, 0, 0, 1.0],
                                                                          (1, 1, 1))))


def test_real_dances_clap_and_put_a_hand_on_the_hip(corpus):
    found = {}
    for name in ("cmu_143_34.bvh", "cmu_143_35.bvh"):  # the chicken dance, the Macarena
        path = corpus / "bvh" / name
        if not path.is_file():
            pytest.skip(f"{path} is not in this copy of the corpus")
        motion = map_to_game(read_bvh(path, drop_first_frame=True).motion).motion
        found[name] = {(c.part, c.other) for c in detect_contacts(motion, min_duration_s=0.2)}
    assert ("left_hand", "right_hand") in found["cmu_143_34.bvh"]  # the chicken dance's claps
    assert ("right_hand", "right_hip") in found["cmu_143_35.bvh"]  # Macarena: hand on hip
