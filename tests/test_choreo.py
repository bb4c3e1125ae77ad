"""Choreography files compiled to motions (clonemotion.songs.choreo)."""

from __future__ import annotations

import copy
import textwrap
import tomllib

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from clonemotion.errors import FileFormatError
from clonemotion.kinematics.game import GAME_JOINTS, game_skeleton
from clonemotion.motion.bvh import format_bvh, parse_bvh
from clonemotion.songs import choreo
from clonemotion.songs.choreo import (
    compile_choreography,
    load_choreography,
    parse_choreography,
    write_choreography_bvh,
)

J = {name: i for i, name in enumerate(GAME_JOINTS)}
SKELETON = game_skeleton()


def doc(text: str) -> dict:
    return tomllib.loads(textwrap.dedent(text))


BASIC = """
    bpm = 120
    beats = 8
    fps = 30

    [poses.arms_up]
    base = "stand"
    left_shoulder = [0, 0, -70]
    right_shoulder = [0, 0, 70]

    [poses.wave]
    base = "arms_up"
    right_elbow = [0, 0, 45]

    [[key]]
    beat = 0
    pose = "stand"
    ease = "linear"

    [[key]]
    beat = 2
    pose = "arms_up"
    ease = "hold"

    [[key]]
    beat = 4
    pose = "wave"
    neck = [10, 0, -5]
    root = [0.1, -0.02, 0.0]
    turn = 45

    [[key]]
    beat = 6
    pose = "tpose"
"""


def expected_quats(angles: dict[str, list[float]], turn: float = 0.0) -> np.ndarray:
    degrees = np.zeros((len(GAME_JOINTS), 3))
    for name, value in angles.items():
        degrees[J[name]] = value
    quats = Rotation.from_euler("XYZ", degrees, degrees=True)
    quats = quats.as_quat()
    if turn:
        quats[0] = (Rotation.from_euler("Y", turn, degrees=True)
                    * Rotation.from_quat(quats[0])).as_quat()
    return quats


def assert_same_rotations(actual: np.ndarray, expected: np.ndarray, atol: float = 1e-9) -> None:
    dots = np.abs(np.einsum("ji,ji->j", actual, expected))
    assert np.all(np.abs(dots - 1.0) < atol), dots


def distance(motion, frame: int, a: str, b: str) -> float:
    p = motion.positions_m[frame]
    return float(np.linalg.norm(p[J[a]] - p[J[b]]))


STAND = {"left_shoulder": [0, 0, 80], "right_shoulder": [0, 0, -80]}


def test_frame_count_and_rate():
    motion = compile_choreography(doc(BASIC))
    assert motion.fps == 30
    assert motion.frame_count == 4 * 30 + 1  # 8 beats at 120 bpm = 4 s
    assert motion.skeleton.same_as(SKELETON)
    default_fps = doc(BASIC)
    del default_fps["fps"]
    assert compile_choreography(default_fps).frame_count == 4 * 60 + 1


def test_key_frames_hold_the_key_postures():
    motion = compile_choreography(doc(BASIC))
    arms_up = {"left_shoulder": [0, 0, -70], "right_shoulder": [0, 0, 70]}
    wave = {**arms_up, "right_elbow": [0, 0, 45], "neck": [10, 0, -5]}
    # beat b at 120 bpm and 30 fps is frame 15 b
    assert_same_rotations(motion.local_quats[0], expected_quats(STAND))
    assert_same_rotations(motion.local_quats[30], expected_quats(arms_up))
    assert_same_rotations(motion.local_quats[60], expected_quats(wave, turn=45))
    assert_same_rotations(motion.local_quats[90], expected_quats({}))
    assert np.allclose(motion.root_positions_m[0], [0, 0.92, 0], atol=1e-12)
    assert np.allclose(motion.root_positions_m[60], [0.1, 0.90, 0], atol=1e-12)
    assert np.allclose(motion.root_positions_m[90], [0, 0.92, 0], atol=1e-12)
    # after the last key the last posture holds
    assert_same_rotations(motion.local_quats[-1], expected_quats({}))


def test_in_between_frames_slerp_with_the_ease():
    motion = compile_choreography(doc(BASIC))
    # linear from key 1 (stand) to key 2 (arms up): halfway at frame 15
    left = Rotation.from_quat(motion.local_quats[15, J["left_shoulder"]])
    assert np.allclose(left.as_euler("XYZ", degrees=True), [0, 0, 5], atol=1e-9)
    # in_out (default) from key 3 to key 4: halfway is halfway, a quarter is less
    root = motion.root_positions_m
    assert np.allclose(root[75], [0.05, 0.91, 0], atol=1e-12)
    assert 0.1 * (1 - 7 / 30) * 1.001 < root[67, 0] < 0.1


def test_hold_keeps_the_previous_pose_until_the_next_key():
    motion = compile_choreography(doc(BASIC))
    for frame in range(30, 60):
        np.testing.assert_array_equal(motion.local_quats[frame], motion.local_quats[30])
    assert not np.allclose(motion.local_quats[60], motion.local_quats[30])


def test_standing_pose_puts_the_feet_on_the_floor():
    motion = compile_choreography(doc("bpm = 100\nbeats = 1\n[[key]]\nbeat = 0\n"))
    lowest = motion.positions_m[:, :, 1].min(axis=1)
    assert np.all(np.abs(lowest) < 0.01)
    feet = motion.positions_m[0, [J["left_foot_end"], J["right_foot_end"]], 1]
    assert np.allclose(feet, 0.0, atol=1e-9)
    assert choreo.standing_pelvis_height_m(SKELETON) == pytest.approx(0.92)


TOUCHES = """
    bpm = 60
    beats = 4
    fps = 10

    [poses.arms_front]
    left_shoulder = [0, -60, 0]
    right_shoulder = [0, 60, 0]
    left_elbow = [0, -20, 0]

    [[key]]
    beat = 0
    [[key]]
    beat = 1
    pose = "arms_front"
    touch = [["left_hand", "right_hand"]]
    [[key]]
    beat = 2
    touch = [["right_hand", "left_shoulder"]]
    [[key]]
    beat = 3
    spine = [-30, 0, 0]
    right_hip = [100, 0, 0]
    right_knee = [-90, 0, 0]
    touch = [["left_hand", "right_knee"], ["right_hand_end", "right_hip"]]
    ease = "hold"
"""


def test_touches_bring_the_joints_together():
    motion = compile_choreography(doc(TOUCHES))
    assert motion.frame_count == 41
    assert distance(motion, 10, "left_hand", "right_hand") < 0.01
    assert distance(motion, 20, "right_hand", "left_shoulder") < 0.01
    assert distance(motion, 30, "left_hand", "right_knee") < 0.01
    assert distance(motion, 30, "right_hand_end", "right_hip") < 0.01
    # untouched frames and joints are left alone
    assert distance(motion, 0, "left_hand", "right_hand") > 0.3
    assert_same_rotations(motion.local_quats[20, :J["right_shoulder"]],
                          expected_quats(STAND)[:J["right_shoulder"]])


def test_clap_meets_halfway_and_keeps_the_bend_side():
    motion = compile_choreography(doc(TOUCHES))
    p = motion.positions_m[10]
    # both hands at the middle of where the arms_front pose held them
    held = compile_choreography(doc(TOUCHES.replace(
        'touch = [["left_hand", "right_hand"]]', ""))).positions_m[10]
    middle = 0.5 * (held[J["left_hand"]] + held[J["right_hand"]])
    assert np.allclose(p[J["left_hand"]], middle, atol=1e-9)
    assert np.allclose(p[J["right_hand"]], middle, atol=1e-9)
    # the left elbow was bent outward (+Y rotation → elbow toward -X side): it stays so
    shoulder, elbow, hand = p[J["left_shoulder"]], p[J["left_elbow"]], p[J["left_hand"]]
    line = (hand - shoulder) / np.linalg.norm(hand - shoulder)
    bend = (elbow - shoulder) - np.dot(elbow - shoulder, line) * line
    held_bend = held[J["left_elbow"]] - held[J["left_shoulder"]]
    held_line = held[J["left_hand"]] - held[J["left_shoulder"]]
    held_line /= np.linalg.norm(held_line)
    held_bend -= np.dot(held_bend, held_line) * held_line
    assert np.dot(bend, held_bend) > 0


def test_bone_lengths_are_those_of_the_game_skeleton():
    for text in (BASIC, TOUCHES):
        motion = compile_choreography(doc(text))
        p = motion.positions_m
        for joint in range(1, len(GAME_JOINTS)):
            parent = SKELETON.parents[joint]
            lengths = np.linalg.norm(p[:, joint] - p[:, parent], axis=1)
            assert np.allclose(lengths, SKELETON.bone_lengths_m[joint], atol=1e-9)


def test_written_bvh_reads_back(tmp_path):
    source = tmp_path / "dance.toml"
    source.write_text(textwrap.dedent(TOUCHES))
    target = tmp_path / "dance.bvh"
    motion = write_choreography_bvh(source, target)
    back = parse_bvh(target.read_bytes(), unit="cm").motion
    assert back.frame_count == motion.frame_count and back.fps == pytest.approx(motion.fps)
    assert back.skeleton.names == GAME_JOINTS
    assert np.allclose(back.positions_m, motion.positions_m, atol=1e-6, rtol=0)
    text_back = parse_bvh(format_bvh(compile_choreography(doc(BASIC))).encode(), unit="cm")
    assert np.allclose(text_back.motion.positions_m,
                       compile_choreography(doc(BASIC)).positions_m, atol=1e-6, rtol=0)
    loaded = load_choreography(source)
    np.testing.assert_allclose(loaded.local_quats, motion.local_quats)


def test_module_docstring_example_compiles():
    example = textwrap.dedent(choreo.__doc__.split("::", 1)[1].split("Top level:")[0])
    motion = compile_choreography(tomllib.loads(example), "example.toml")
    assert motion.frame_count == 241
    assert distance(motion, 60, "left_hand", "right_hand") < 0.01
    assert len(parse_choreography(tomllib.loads(example)).keys) == 3


# --------------------------------------------------------------------------- bad documents

def broken(change) -> dict:
    document = doc(TOUCHES)
    change(document)
    return document


def _set(path, value):
    def change(document):
        node = document
        for step in path[:-1]:
            node = node[step]
        node[path[-1]] = value
    return change


def _delete(path):
    def change(document):
        node = document
        for step in path[:-1]:
            node = node[step]
        del node[path[-1]]
    return change


BAD = {
    "unknown joint": (_set(("key", 1, "left_hnd"), [0, 0, 1]),
                      "key 2 (beat 1): unknown joint 'left_hnd'"),
    "end point posed": (_set(("key", 1, "head_end"), [0, 0, 1]),
                        "key 2 (beat 1): joint 'head_end' is an end point"),
    "unknown pose": (_set(("key", 2, "pose"), "arms_frnt"),
                     "key 3 (beat 2): unknown pose 'arms_frnt'"),
    "unknown base": (_set(("poses", "arms_front", "base"), "sit"),
                     "pose 'arms_front': unknown pose 'sit'"),
    "pose joint": (_set(("poses", "arms_front", "elbow"), [0, 0, 0]),
                   "pose 'arms_front': unknown joint 'elbow'"),
    "base cycle": (_set(("poses", "arms_front", "base"), "arms_front"),
                   "pose 'arms_front': its bases go round in a circle"),
    "builtin redefined": (_set(("poses", "stand"), {}), "pose 'stand': this name is built in"),
    "beat out of order": (_set(("key", 2, "beat"), 0.5),
                          "key 3 (beat 0.5): beat 0.5 does not come after"),
    "same beat twice": (_set(("key", 2, "beat"), 1), "key 3 (beat 1): beat 1 does not come"),
    "beat beyond": (_set(("key", 3, "beat"), 4.5), "key 4 (beat 4.5): beat 4.5 is outside"),
    "negative beat": (_set(("key", 0, "beat"), -1), "key 1 (beat -1): beat -1 is outside"),
    "beat missing": (_delete(("key", 1, "beat")), "key 2: missing 'beat'"),
    "beat not a number": (_set(("key", 1, "beat"), "one"), "key 2: beat must be a number"),
    "short angles": (_set(("key", 1, "neck"), [0, 10]),
                     "key 2 (beat 1): neck must be a list of three numbers"),
    "text angles": (_set(("poses", "arms_front", "neck"), ["a", 0, 0]),
                    "pose 'arms_front': neck must be a list of three numbers"),
    "bad ease": (_set(("key", 0, "ease"), "bounce"), "key 1 (beat 0): unknown ease 'bounce'"),
    "bad root": (_set(("key", 0, "root"), [0, 1]), "key 1 (beat 0): root must be a list"),
    "bad turn": (_set(("key", 0, "turn"), "left"), "key 1 (beat 0): turn must be a number"),
    "touch not an end": (_set(("key", 1, "touch"), [["left_elbow", "right_hand"]]),
                         "key 2 (beat 1): touch: 'left_elbow' is not the end of an arm"),
    "touch unknown target": (_set(("key", 1, "touch"), [["left_hand", "nose"]]),
                             "key 2 (beat 1): touch: unknown joint 'nose'"),
    "touch own limb": (_set(("key", 1, "touch"), [["left_hand", "left_elbow"]]),
                       "key 2 (beat 1): touch: 'left_hand' cannot touch 'left_elbow'"),
    "touch not a pair": (_set(("key", 1, "touch"), [["left_hand"]]),
                         "key 2 (beat 1): a touch is a pair"),
    "touch out of reach": (_set(("key", 1, "touch"), [["left_foot", "right_hand_end"]]),
                           "key 2 (beat 1): touch: 'left_foot' cannot reach 'right_hand_end'"),
    "bpm missing": (_delete(("bpm",)), "missing 'bpm'"),
    "bpm zero": (_set(("bpm",), 0), "bpm must be a positive number"),
    "beats missing": (_delete(("beats",)), "missing 'beats'"),
    "fps bad": (_set(("fps",), True), "fps must be a positive number"),
    "too long": (_set(("beats",), 1e9), "too long a motion"),
    "unknown setting": (_set(("tempo",), 3), "unknown setting 'tempo'"),
    "no keys": (_delete(("key",)), "no keys"),
    "key not a table": (_set(("key",), [1]), "key 1: must be a table"),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_documents_raise_file_format_errors_naming_the_key(name):
    change, message = BAD[name]
    with pytest.raises(FileFormatError) as caught:
        compile_choreography(broken(change), "songs/x/dance.toml")
    assert caught.value.path == "songs/x/dance.toml"
    assert str(caught.value).startswith("songs/x/dance.toml: ")
    assert message in str(caught.value), str(caught.value)


def test_suggestions_for_misspelt_names():
    with pytest.raises(FileFormatError) as caught:
        compile_choreography(broken(_set(("key", 1, "left_hnd"), [0, 0, 1])), "a.toml")
    assert "left_hand" in (caught.value.hint or "")


def test_file_errors_name_the_file(tmp_path):
    missing = tmp_path / "none.toml"
    with pytest.raises(FileFormatError, match="none.toml: no such file"):
        load_choreography(missing)
    bad = tmp_path / "bad.toml"
    bad.write_text("bpm = 120\nbeats = = 3\n")
    with pytest.raises(FileFormatError) as caught:
        load_choreography(bad)
    assert caught.value.path == str(bad) and caught.value.line == 2
    wrong = tmp_path / "wrong.toml"
    wrong.write_text(textwrap.dedent(TOUCHES).replace('pose = "arms_front"',
                                                      'pose = "arms_frnt"'))
    with pytest.raises(FileFormatError, match=r"wrong\.toml: key 2 \(beat 1\): unknown pose"):
        load_choreography(wrong)


def test_documents_are_not_changed_by_compiling():
    document = doc(TOUCHES)
    before = copy.deepcopy(document)
    compile_choreography(document)
    assert document == before


def test_before_the_first_key_its_posture_holds():
    motion = compile_choreography(doc("""
        bpm = 60
        beats = 3
        fps = 4
        [[key]]
        beat = 1.5
        pose = "tpose"
        turn = -90
        root = [0, 0.05, 0.2]
        [[key]]
        beat = 2.5
    """))
    assert motion.frame_count == 13
    for frame in range(7):
        np.testing.assert_array_equal(motion.local_quats[frame], motion.local_quats[6])
        assert np.allclose(motion.root_positions_m[frame], [0, 0.97, 0.2])
    assert_same_rotations(motion.local_quats[6], expected_quats({}, turn=-90))
    assert_same_rotations(motion.local_quats[10], expected_quats(STAND))
    # turned -90° about Y, the body faces +X: its right hip is toward +Z
    hips = motion.positions_m[6, J["right_hip"]] - motion.positions_m[6, J["pelvis"]]
    assert np.allclose(hips, [0, 0, 0.09], atol=1e-12)


def test_ease_curves():
    u = np.linspace(0, 1, 11)
    for name in choreo.EASES:
        s = choreo.ease(name, u)
        assert s[0] == 0.0 and np.all(np.diff(s) >= 0)
        if name != "hold":
            assert s[-1] == pytest.approx(1.0)
    assert choreo.ease("in", 0.5) < 0.5 < choreo.ease("out", 0.5)
    assert choreo.ease("in_out", 0.5) == pytest.approx(0.5)


PHRASED = """
bpm = 120
beats = 16
[phrases.sway]
beats = 4
[[phrases.sway.key]]
beat = 0
root = [-0.1, 0, 0]
[[phrases.sway.key]]
beat = 2
root = [0.1, 0, 0]
touch = [["left_hand", "right_hand"]]

[[key]]
beat = 0

[[play]]
phrase = "sway"
beat = 4
times = 3
"""


def _phrased(text: str = PHRASED):
    import tomllib

    from clonemotion.songs.choreo import parse_choreography

    return parse_choreography(tomllib.loads(text), "phrased.toml")


def test_phrases_are_danced_where_and_as_often_as_played():
    choreo = _phrased()
    assert [key.beat for key in choreo.keys] == [0, 4, 6, 8, 10, 12, 14]
    assert [round(float(key.root_offset_m[0]), 2) for key in choreo.keys] == [
        0.0, -0.1, 0.1, -0.1, 0.1, -0.1, 0.1]


@pytest.mark.parametrize("old, new, phrase", [
    ('phrase = "sway"', 'phrase = "sawy"', "play 1: unknown phrase 'sawy'"),
    ("beat = 2\nroot = [0.1", "beat = 4\nroot = [0.1", "phrase 'sway' key 2: beat 4 is outside"),
    ("times = 3", "times = 0", "play 1: times must be"),
    ("[[key]]\nbeat = 0", "[[key]]\nbeat = 6", "does not come after"),
    ("times = 3", "times = 3\ncolour = 1", "play 1: unknown field 'colour'"),
])
def test_bad_phrases_and_plays_are_explained(old, new, phrase):
    assert old in PHRASED
    with pytest.raises(FileFormatError) as caught:
        _phrased(PHRASED.replace(old, new, 1))
    assert phrase in str(caught.value)
