"""Labeling unlabelled points as the five markers (clonemotion.tracking.labeling): assignment on
predictions, ghost rejection, live gap filling, re-acquisition with body priors, seeding, and
the real tennis serve with noise, dropouts and ghosts."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter1d

from clonemotion.config import parse_config
from clonemotion.kinematics.markers import MARKERS
from clonemotion.tracking import MarkerFrame
from clonemotion.tracking.labeling import (
    LabeledSource,
    Labeler,
    LabelingOptions,
    labeling_accuracy,
)
from clonemotion.tracking.source import PointCloud, SourceStatus, StatusEvent
from clonemotion.tracking.synthetic import (
    SyntheticSource,
    labeling_trial,
    sample_markers,
    scramble,
)

SONG = Path(__file__).resolve().parents[1] / "songs" / "thunder-stomp" / "choreo.toml"
TENNIS_MAP = ("head=LFHD+RFHD+LBHD+RBHD,left_hand=LFIN,right_hand=RFIN,left_foot=LANK,"
              "right_foot=RANK")
RATE_HZ = 60.0
# 31 s of the bundled Thunder Stomp in which the hands stay 15 cm or more apart: where the
# choreography claps, the two wrist joints coincide exactly, and no labeler can tell which
# hand left the clap to which side from points alone.
CLIP_S = (1185 / 60, 3078 / 60)


@pytest.fixture(scope="module")
def motion():
    from clonemotion.songs.choreo import load_choreography

    return load_choreography(SONG)


@pytest.fixture(scope="module")
def dance(motion):
    """Five markers of the clip at 60 Hz: ``(t_s, positions_m)``, time from 0.

    The choreography moves linearly between key postures, so its limbs change speed in no
    time at each key (a hand from 6 m/s to rest in one sample); a body cannot. Smoothed over
    50 ms, the limbs move as a person's do (peaks of 6 m/s, as in the real dances).
    """
    t_s = np.arange(CLIP_S[0], CLIP_S[1], 1 / RATE_HZ)
    positions = gaussian_filter1d(sample_markers(motion, t_s), 0.05 * RATE_HZ, axis=0)
    return t_s - t_s[0], positions


def run(labeler, clouds):
    frames, assignments = [], []
    for cloud in clouds:
        frames.append(labeler.label(cloud))
        assignments.append(labeler.assignment.copy())
    return frames, np.array(assignments)


def test_shuffled_clean_markers_are_all_labelled(dance):
    t_s, positions = dance
    scrambled = scramble(t_s, positions, np.ones(positions.shape[:2], bool), seed=1)
    frames, assignments = run(Labeler(RATE_HZ, seed=positions[0]), scrambled.clouds)
    assert labeling_accuracy(assignments, scrambled.truth)[0] == 1.0
    np.testing.assert_allclose(np.stack([f.positions_m for f in frames]), positions, atol=1e-9)
    assert all(f.visible.all() and not f.estimated.any() for f in frames)
    assert [f.sequence for f in frames[:3]] == [0, 1, 2] and frames[5].t_s == t_s[5]


def test_noise_dropouts_and_ghosts_on_the_dance_are_labelled(dance):
    t_s, positions = dance
    trial = labeling_trial(t_s, positions, noise_m=0.003, dropout=0.1, ghosts_per_frame=2,
                           seed=3)
    _, assignments = run(Labeler(RATE_HZ, seed=positions[0]), trial.clouds)
    accuracy, right, counted = labeling_accuracy(assignments, trial.truth)
    assert accuracy >= 0.999, f"{counted - right} of {counted} wrong"


def test_ghosts_far_from_every_marker_are_never_taken(dance):
    t_s, positions = dance
    visible = np.ones(positions.shape[:2], bool)
    scrambled = scramble(t_s[:300], positions[:300], visible[:300])
    rng = np.random.default_rng(0)
    clouds = [PointCloud(c.t_s, np.vstack([c.points_m, rng.uniform([3, 0, 3], [4, 2, 4],
                                                                   (3, 3))]), np.full(8, -1))
              for c in scrambled.clouds]
    truth = [np.concatenate([t, [-1, -1, -1]]) for t in scrambled.truth]
    _, assignments = run(Labeler(RATE_HZ, seed=positions[0]), clouds)
    assert labeling_accuracy(assignments, truth)[0] == 1.0


def hidden(positions, marker, frames):
    visible = np.ones(positions.shape[:2], bool)
    visible[frames, marker] = False
    shown = positions.copy()
    shown[~visible] = np.nan
    return shown, visible


def test_a_short_occlusion_is_filled_by_prediction_and_marked_estimated(dance):
    t_s, positions = dance
    hand = MARKERS.index("right_hand")
    shown, visible = hidden(positions, hand, slice(100, 104))  # 4 samples: 67 ms
    frames, _ = run(Labeler(RATE_HZ, seed=positions[0]),
                    scramble(t_s, shown, visible, seed=2).clouds)
    for k in range(100, 104):
        assert frames[k].visible[hand] and frames[k].estimated[hand]
        assert np.linalg.norm(frames[k].positions_m[hand] - positions[k, hand]) < 0.05
        assert not frames[k].estimated[[i for i in range(5) if i != hand]].any()
    assert not frames[104].estimated[hand] and frames[104].visible[hand]


def test_a_long_occlusion_is_reported_invisible_then_the_marker_is_found_again(dance):
    t_s, positions = dance
    foot = MARKERS.index("left_foot")
    shown, visible = hidden(positions, foot, slice(200, 260))  # one second behind the body
    scrambled = scramble(t_s, shown, visible, ghosts_per_frame=1, seed=4)
    labeler = Labeler(RATE_HZ, seed=positions[0])
    frames, assignments = run(labeler, scrambled.clouds)
    predicted_for = int(labeler.options.max_predict_s * RATE_HZ)
    assert all(frames[k].estimated[foot] for k in range(200, 200 + predicted_for))
    assert not any(frames[k].visible[foot] for k in range(200 + predicted_for + 1, 260))
    assert np.isnan(frames[230].positions_m[foot]).all()
    # back within the persistence it needs
    back = 260 + labeler.options.confirm_frames
    assert all(frames[k].visible[foot] and not frames[k].estimated[foot]
               for k in range(back, back + 20))
    assert labeling_accuracy(assignments[back:], scrambled.truth[back:])[0] == 1.0


def test_a_lost_foot_is_not_taken_from_a_ghost_that_stays_at_hand_height(dance):
    t_s, positions = dance
    foot = MARKERS.index("right_foot")
    shown, visible = hidden(positions, foot, slice(200, 400))
    scrambled = scramble(t_s[:400], shown[:400], visible[:400], seed=5)
    reflection = positions[300, 0] + [0.3, -0.5, 0.0]  # a still reflection at chest height
    clouds = [PointCloud(c.t_s, np.vstack([c.points_m, reflection]), np.full(5, -1))
              for c in scrambled.clouds]
    labeler = Labeler(RATE_HZ, seed=positions[0])
    frames, _ = run(labeler, clouds)
    assert not any(frames[k].visible[foot] for k in range(220, 400))


def test_without_a_seed_the_body_standing_still_seeds_the_labels(motion):
    t_s = np.arange(0, 4.0, 1 / RATE_HZ)  # the song opens standing, arms down, facing -Z
    positions = sample_markers(motion, t_s)
    visible = np.ones(positions.shape[:2], bool)
    lying = scramble(t_s[:4], positions[:4] * [1, 0, 1] + [0, 0.1, 0], visible[:4], seed=5)
    standing = scramble(t_s[4:], positions[4:], visible[4:], ghosts_per_frame=2, seed=6)
    labeler = Labeler(RATE_HZ)
    frames, assignments = run(labeler, list(lying.clouds) + list(standing.clouds))
    assert not any(f.visible.any() for f in frames[:4])  # lying down: no standing pose
    confirmed = 4 + labeler.options.confirm_frames - 1
    assert not any(f.visible.any() for f in frames[:confirmed])  # held for a few samples
    assert frames[confirmed].visible.all() and labeler.seeded
    assert labeling_accuracy(assignments[confirmed:], standing.truth[confirmed - 4:])[0] == 1.0
    upside_down = Labeler(RATE_HZ)
    for k in range(5):
        upside_down.label(PointCloud(k / RATE_HZ, positions[0] * [1, -1, 1] + [0, 2, 0],
                                     np.full(5, -1)))
    assert not upside_down.seeded  # the head lowest: not a pose to seed from


def test_labeled_source_labels_clouds_and_passes_events_through(motion):
    class Clouds:
        name = "blobs"

        def __init__(self):
            self.inner = SyntheticSource(motion.frames(0, 120), rate_hz=RATE_HZ, paced=False,
                                         point_clouds=True, ghosts_per_frame=1)

        def open(self):
            self.inner.open()

        def poll(self):
            return [StatusEvent(0.0, SourceStatus.CONNECTED, "hello"), *self.inner.poll()]

        def close(self):
            self.inner.close()

    source = Clouds()
    labelled = LabeledSource(source, Labeler(RATE_HZ, seed=source.inner.positions_m[0]))
    labelled.open()
    items = labelled.poll()
    assert isinstance(items[0], StatusEvent)
    frames = [item for item in items[1:] if isinstance(item, MarkerFrame)]
    assert len(frames) == len(source.inner.t_s)
    np.testing.assert_allclose(np.stack([f.positions_m for f in frames]),
                               source.inner.positions_m, atol=1e-9)
    labelled.close()


def test_accuracy_counts_wrong_missed_and_ghost_labels():
    # truth: each point's marker, -1 for a ghost. Frame 1: the right foot is hidden.
    truth = [np.array([0, 1, 2, 3, 4]), np.array([1, 0, -1, 2, 3])]
    perfect = np.array([[0, 1, 2, 3, 4], [1, 0, 3, 4, -1]])
    assert labeling_accuracy(perfect, truth) == (1.0, 9, 9)
    ghosted = np.array([[0, 1, 2, 3, 4], [1, 0, 3, 4, 2]])  # the hidden foot took the ghost
    assert labeling_accuracy(ghosted, truth)[1:] == (9, 10)
    missed = np.array([[0, 1, -1, 3, 4], [1, 0, 3, 4, -1]])  # a visible hand got nothing
    assert labeling_accuracy(missed, truth)[1:] == (8, 9)
    swapped = np.array([[1, 0, 2, 3, 4], [1, 0, 3, 4, -1]])
    assert labeling_accuracy(swapped, truth)[1:] == (7, 9)


def test_the_real_tennis_serve_shuffled_with_noise_dropouts_and_ghosts(corpus):
    from clonemotion.tracking.c3d import read_marker_c3d

    path = corpus / "c3d" / "kinematics_tennis_serve.c3d"
    if not path.is_file():
        pytest.skip(f"{path} is not in this copy of the corpus")
    take = read_marker_c3d(path, TENNIS_MAP)
    trial = labeling_trial(take.t_s, take.positions_m, seed=0)  # as the benchmark builds it
    _, assignments = run(Labeler(take.rate_hz, seed=take.positions_m[0]), trial.clouds)
    accuracy, right, counted = labeling_accuracy(assignments, trial.truth)
    assert accuracy >= 0.999, f"{counted - right} of {counted} wrong"


def test_perform_and_scramble_make_the_trial_the_benchmark_uses(dance):
    t_s, positions = dance
    first = labeling_trial(t_s[:50], positions[:50], seed=9)
    again = labeling_trial(t_s[:50], positions[:50], seed=9)
    assert all(np.array_equal(a.points_m, b.points_m) for a, b in zip(first.clouds,
                                                                       again.clouds))
    assert sum(len(c.points_m) for c in first.clouds) < 50 * 7  # some markers dropped


def test_the_labeling_settings_reach_the_options(dance):
    config = parse_config("[labeling]\nnoise_mm = 1.5\nmax_predict_s = 0.05\n"
                          "confirm_frames = 5\n")
    options = LabelingOptions.from_config(config)
    assert (options.noise_m, options.max_predict_s, options.confirm_frames) == (0.0015, 0.05, 5)
    t_s, positions = dance
    hand = MARKERS.index("left_hand")
    shown, visible = hidden(positions, hand, slice(100, 110))
    frames, _ = run(Labeler(RATE_HZ, seed=positions[0], options=options),
                    scramble(t_s, shown, visible, seed=2).clouds)
    assert frames[102].estimated[hand] and not frames[104].visible[hand]  # 50 ms, not 100


def test_a_marker_missing_from_the_seed_is_found_by_the_body_priors(dance):
    t_s, positions = dance
    seed = positions[0].copy()
    hand = MARKERS.index("right_hand")
    seed[hand] = np.nan  # not seen in the calibration pose
    scrambled = scramble(t_s[:200], positions[:200], np.ones((200, 5), bool),
                         ghosts_per_frame=1, seed=8)
    labeler = Labeler(RATE_HZ, seed=seed)
    frames, assignments = run(labeler, scrambled.clouds)
    assert not frames[0].visible[hand]
    found = labeler.options.confirm_frames + 1
    assert labeling_accuracy(assignments[found:], scrambled.truth[found:])[0] == 1.0


def test_when_the_player_steps_out_and_back_every_marker_is_found_again(dance):
    t_s, positions = dance
    visible = np.ones(positions.shape[:2], bool)
    visible[300:360] = False  # a second with nobody in view
    shown = positions.copy()
    shown[~visible] = np.nan
    scrambled = scramble(t_s[:500], shown[:500], visible[:500], seed=9)
    labeler = Labeler(RATE_HZ, seed=positions[0])
    frames, assignments = run(labeler, scrambled.clouds)
    assert not any(frames[k].visible.any() for k in range(310, 360))
    back = 360 + labeler.options.confirm_frames
    assert all(f.visible.all() for f in frames[back:])
    assert labeling_accuracy(assignments[back:], scrambled.truth[back:])[0] == 1.0


def test_hands_seeded_the_wrong_way_round_are_swapped_back(dance):
    t_s, positions = dance
    seed = positions[0].copy()
    seed[[1, 2]] = seed[[2, 1]]  # a calibration that took the left hand for the right
    scrambled = scramble(t_s[:600], positions[:600], np.ones((600, 5), bool), seed=10)
    labeler = Labeler(RATE_HZ, seed=seed)
    _, assignments = run(labeler, scrambled.clouds)
    assert labeling_accuracy(assignments[:30], scrambled.truth[:30])[0] < 0.7  # swapped
    fixed = int((labeler.options.swap_after_s + 1.5) * RATE_HZ)
    assert labeling_accuracy(assignments[fixed:], scrambled.truth[fixed:])[0] == 1.0


def test_arms_crossed_in_the_real_macarena_are_not_taken_for_a_swap(corpus):
    from clonemotion.kinematics.markers import markers_from_positions
    from clonemotion.motion import map_to_game, read_bvh

    path = corpus / "bvh" / "cmu_143_35.bvh"  # hands on the opposite shoulders, then the hips
    if not path.is_file():
        pytest.skip(f"{path} is not in this copy of the corpus")
    motion = map_to_game(read_bvh(path, drop_first_frame=True).motion).motion
    positions = markers_from_positions(motion.skeleton, motion.positions_m)
    t_s = np.arange(len(positions)) / motion.fps
    scrambled = scramble(t_s, positions, np.ones(positions.shape[:2], bool), seed=11)
    _, assignments = run(Labeler(motion.fps, seed=positions[0]), scrambled.clouds)
    assert labeling_accuracy(assignments, scrambled.truth)[0] == 1.0


def test_after_a_break_in_the_stream_the_markers_are_labelled_where_they_are(dance):
    t_s, positions = dance
    scrambled = scramble(t_s, positions, np.ones(positions.shape[:2], bool), seed=12)
    clouds = list(scrambled.clouds[:200]) + list(scrambled.clouds[320:500])  # 2 s missing
    truth = list(scrambled.truth[:200]) + list(scrambled.truth[320:500])
    frames, assignments = run(Labeler(RATE_HZ, seed=positions[0]), clouds)
    assert labeling_accuracy(assignments, truth)[0] == 1.0
    assert not frames[200].estimated.any()


# --- pairs that meet, feet that hide each other, a player found again after the dark ---------

def standing_pose() -> np.ndarray:
    """Head, hands, feet of a player standing for calibration, facing -Z (left at -X)."""
    from clonemotion.body import calibration_pose
    from clonemotion.kinematics import Body

    return calibration_pose(Body.from_stature(1.70))[1]


def test_hands_that_meet_in_a_clap_leave_it_on_their_own_sides():
    # The hands come together from the sides at 1.2 m/s, touch for a moment and go back: the
    # filter, which expects them to go on, would send each on to the other's side.
    pose = standing_pose()
    t_s = np.arange(90) / RATE_HZ
    positions = np.tile(pose, (len(t_s), 1, 1))
    left, right = MARKERS.index("left_hand"), MARKERS.index("right_hand")
    centre = 0.5 * (pose[left] + pose[right])
    half_m = 0.5 * np.linalg.norm(pose[right] - pose[left])
    # half the distance between them: down to 5 mm at frame 40, and back
    apart_m = np.maximum(half_m * np.abs(t_s - t_s[40]) / t_s[40], 0.005)
    positions[:, left] = centre - apart_m[:, None] * [1.0, 0.0, 0.0]
    positions[:, right] = centre + apart_m[:, None] * [1.0, 0.0, 0.0]
    scrambled = scramble(t_s, positions, np.ones((len(t_s), 5), bool), seed=12)
    labeler = Labeler(RATE_HZ, seed=pose)
    frames, assignments = run(labeler, scrambled.clouds)
    apart = int(np.flatnonzero((np.arange(len(t_s)) > 40) & (2 * apart_m > 0.1))[0])
    assert labeling_accuracy(assignments[apart:], scrambled.truth[apart:])[0] == 1.0
    assert frames[-1].positions_m[left][0] < frames[-1].positions_m[right][0]


def test_feet_hidden_together_as_they_meet_come_back_on_their_own_sides():
    # The left foot slides 40 cm toward the right one at 2 m/s and stops beside it; a camera
    # loses both as one hides the other. On its prediction the moving foot would pass the
    # standing one and take its point.
    pose = standing_pose()
    t_s = np.arange(90) / RATE_HZ
    left, right = MARKERS.index("left_foot"), MARKERS.index("right_foot")
    stop_x = pose[right, 0] - 0.06
    positions = np.tile(pose, (len(t_s), 1, 1))
    positions[:, left, 0] = np.minimum(stop_x - 0.4 + 2.0 * np.maximum(t_s - 0.3, 0.0), stop_x)
    stopped = int(np.flatnonzero(positions[:, left, 0] >= stop_x)[0])
    visible = np.ones((len(t_s), 5), bool)
    visible[stopped - 1:stopped + 4, [left, right]] = False
    shown = positions.copy()
    shown[~visible] = np.nan
    scrambled = scramble(t_s, shown, visible, seed=13)
    labeler = Labeler(RATE_HZ, seed=positions[0])
    frames, assignments = run(labeler, scrambled.clouds)
    back = stopped + 4
    assert all(frame.visible.all() for frame in frames[back:])
    assert labeling_accuracy(assignments[back:], scrambled.truth[back:])[0] == 1.0


def dark_then_raised_hands(first_back: str | None = None):
    """Every marker is lost for a second while the player steps half a metre to the right and
    raises both hands to head height, 40 cm either side of it: the left hand is then about
    where the head was in the room. ``first_back`` comes back 0.1 s before the others."""
    pose = standing_pose()
    t_s = np.arange(120) / RATE_HZ
    step = np.clip((t_s - 0.4) / 0.8, 0.0, 1.0)[:, None] * [0.5, 0.0, 0.0]
    positions = np.tile(pose, (len(t_s), 1, 1)) + step[:, None, :]
    head = MARKERS.index("head")
    for hand, out_m in (("left_hand", -0.4), ("right_hand", 0.4)):
        positions[66:, MARKERS.index(hand)] = positions[66:, head] + [out_m, 0.0, 0.0]
    visible = np.ones((len(t_s), 5), bool)
    visible[12:72] = False
    if first_back is not None:
        visible[66:72, MARKERS.index(first_back)] = True
    shown = positions.copy()
    shown[~visible] = np.nan
    scrambled = scramble(t_s, shown, visible, seed=14)
    labeler = Labeler(RATE_HZ, seed=pose)
    frames, assignments = run(labeler, scrambled.clouds)
    return labeler, frames, assignments, scrambled.truth


def test_after_a_second_in_the_dark_the_head_is_not_taken_for_a_raised_hand():
    labeler, frames, assignments, truth = dark_then_raised_hands()
    back = 72 + labeler.options.confirm_frames
    assert all(frame.visible.all() for frame in frames[back:])
    assert labeling_accuracy(assignments[back:], truth[back:])[0] == 1.0


def test_after_the_dark_a_hand_seen_first_waits_for_the_body_before_it_is_named():
    # The raised left hand comes into view 0.1 s before the rest, where the head was: alone,
    # nothing says the player moved, and it would be named the head for the rest of the song.
    labeler, frames, assignments, truth = dark_then_raised_hands(first_back="left_hand")
    back = 72 + labeler.options.confirm_frames
    assert not any(frame.visible[MARKERS.index("head")] for frame in frames[66:72])
    assert all(frame.visible.all() for frame in frames[back:])
    assert labeling_accuracy(assignments[back:], truth[back:])[0] == 1.0


@pytest.mark.parametrize(("name", "minimum"), [("cmu_143_34.bvh", 0.95),
                                               ("bandai_dance-short_normal_001.bvh", 0.98)])
def test_the_real_dances_that_clap_and_cross_keep_their_hands_apart(corpus, name, minimum):
    # The chicken dance claps its hands and holds them together at the face (measured 76 % of
    # the labels right before hands that met were parted by the body's sides, 96.7 % after);
    # the Bandai dance swapped its hands for 5 s after they passed 7 cm apart (95.6 %, 99.2 %
    # once hidden markers slow down and time with the hands near each other stops counting).
    from clonemotion.kinematics.markers import markers_from_positions
    from clonemotion.motion import map_to_game, read_bvh

    path = corpus / "bvh" / name
    if not path.is_file():
        pytest.skip(f"{path} is not in this copy of the corpus")
    motion = map_to_game(read_bvh(path, drop_first_frame=name.startswith("cmu")).motion).motion
    positions = markers_from_positions(motion.skeleton, motion.positions_m)
    t_s = np.arange(len(positions)) / motion.fps
    trial = labeling_trial(t_s, positions, seed=0)
    _, assignments = run(Labeler(motion.fps, seed=positions[0]), trial.clouds)
    assert labeling_accuracy(assignments, trial.truth)[0] > minimum
