"""Important joints and key postures (paper section 5.1) on the bundled songs and on motions
made to have known turning points."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from clonemotion.errors import EvaluationError
from clonemotion.evaluate import Chart, build_chart
from clonemotion.evaluate.chart import MIN_GAP_S
from clonemotion.evaluate.curvefit import reference_curves
from clonemotion.kinematics import game_skeleton
from clonemotion.kinematics.markers import MARKERS
from clonemotion.motion import Motion
from clonemotion.songs import Label
from tests.evaluate_players import SONG_IDS, setup


def chart_of(keys, stature_m=1.7) -> Chart:
    """A chart holding just ``keys`` (for judging tests on explicit timelines)."""
    still = np.zeros((2, len(MARKERS), 3))
    return Chart(tuple(keys), tuple(MARKERS), dict.fromkeys(MARKERS, 0.0), (), 0.0, 60.0,
                 stature_m, reference_curves(still, 60.0, 0.0, stature_m))


def swinging_arm(fps=60.0, seconds=6.0, hz=1.0) -> Motion:
    """The right arm swings up and down about the shoulder at ``hz``; all else is still."""
    skeleton = game_skeleton()
    frames = int(seconds * fps)
    t_s = np.arange(frames) / fps
    quats = np.zeros((frames, skeleton.joint_count, 4))
    quats[..., 3] = 1.0
    angle = np.radians(60.0) * np.sin(2 * np.pi * hz * t_s)
    quats[:, skeleton.index("right_shoulder")] = Rotation.from_euler("z", angle[:, None]).as_quat()
    root = np.tile([0.0, 0.95, 0.0], (frames, 1))
    return Motion(skeleton, fps, root, quats)


def test_the_swinging_arm_is_judged_at_its_turning_points():
    motion = swinging_arm()
    chart = build_chart(motion, offset_s=2.0, labels=[Label("swing", 4.0, 6.0)])
    assert chart.important == ("right_hand",)
    times = np.array([key.t_s for key in chart.keys]) - 2.0
    # sin turns at 0.25 s + k * 0.5 s; the filter's edges may lose the first and last.
    expected = 0.25 + 0.5 * np.arange(12)
    assert len(times) >= 10
    assert np.abs(times[:, None] - expected[None, :]).min(axis=1).max() <= 1.5 / motion.fps
    assert all(key.markers == ("right_hand",) for key in chart.keys)
    assert [key.label for key in chart.keys if 4.0 <= key.t_s < 6.0] == ["swing"] * sum(
        4.0 <= key.t_s < 6.0 for key in chart.keys)
    assert all(key.label is None for key in chart.keys if key.t_s < 4.0)


def test_targets_are_the_reference_markers_in_the_body_frame():
    motion = swinging_arm()
    chart = build_chart(motion)
    key = chart.keys[3]
    hand = motion.positions_m[key.frame, motion.skeleton.index("right_hand")]
    # The still body's origin is midway between its feet under the head: x = z = 0.
    assert key.targets_m[0] == pytest.approx([hand[0], hand[1], hand[2]], abs=1e-9)


@pytest.mark.parametrize("song_id", SONG_IDS)
def test_the_bundled_songs_judge_what_their_dances_move(song_id):
    chart = setup(song_id).chart
    assert {"left_hand", "right_hand"} <= set(chart.important)
    assert "head" not in chart.important
    times = np.array([key.t_s for key in chart.keys])
    assert np.all(np.diff(times) >= MIN_GAP_S - 1e-9)
    per_minute = len(times) / (setup(song_id).duration_s / 60)
    assert 40 <= per_minute <= 150  # a dance game judges about one move a second
    assert all(set(key.markers) <= set(chart.important) for key in chart.keys)
    assert all(key.targets_m.shape == (len(key.markers), 3) for key in chart.keys)
    assert chart.stature_m == pytest.approx(1.62, abs=0.01)


def test_the_stomping_song_judges_the_feet():
    assert {"left_foot", "right_foot"} <= set(setup("thunder-stomp").chart.important)
    assert any("left_foot" in key.markers for key in setup("thunder-stomp").chart.keys)


def test_labels_name_the_keys_in_their_ranges():
    s = setup("first-steps")
    labelled = [key for key in s.chart.keys if key.label == "wave"]
    assert labelled and all(15.0 <= key.t_s < 25.0 for key in labelled)


def test_upcoming_gives_the_next_key_postures_for_the_ghosts():
    chart = setup("first-steps").chart
    middle = chart.keys[10].t_s
    upcoming = chart.upcoming(middle - 1e-6, 4)
    assert upcoming == chart.keys[10:14]
    assert chart.upcoming(1e9) == ()


def test_a_motion_not_on_the_game_skeleton_is_refused():
    from clonemotion.kinematics import Skeleton

    skeleton = Skeleton(("root", "tip"), np.array([-1, 0]), np.array([[0, 0, 0], [0, 1, 0.0]]))
    quats = np.zeros((10, 2, 4))
    quats[..., 3] = 1
    with pytest.raises(EvaluationError, match="game skeleton"):
        build_chart(Motion(skeleton, 60.0, np.zeros((10, 3)), quats))
