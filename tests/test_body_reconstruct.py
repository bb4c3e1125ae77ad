"""Full-pose reconstruction from five markers (clonemotion.body.reconstruct)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from benchmarks.body import (
    TRUTH_JOINTS,
    _body_of,
    given_true_trunk,
    pose_errors,
    take_errors,
    tennis_take,
)
from clonemotion.body import POSTURES, Posture, calibrate, calibration_of_body, calibration_pose
from clonemotion.body.reconstruct import (
    HELD,
    JOINT_ANGLES,
    SEEN,
    J,
    Reconstructor,
    joint_angles,
    reconstruct,
)
from clonemotion.kinematics import GAME_JOINTS, Body, forward_kinematics
from clonemotion.kinematics.markers import markers_from_positions
from clonemotion.songs import load_song
from clonemotion.songs.derived import reference_motion
from clonemotion.tracking.frame import MarkerFrame

SONGS = ("first-steps", "neon-shuffle", "thunder-stomp")


def _song(song_id: str):
    from benchmarks.body import SONGS_FOLDER

    motion = reference_motion(load_song(SONGS_FOLDER / song_id, check_media=False))
    return motion, markers_from_positions(motion.skeleton, motion.positions_m)


def _calibration_of_dancer(motion):
    _, tpose = calibration_pose(_body_of(motion.skeleton))
    return calibrate(np.arange(100) / 50, np.tile(tpose, (100, 1, 1)))


def _live(calibration, t_s, positions, visible, estimated=None):
    live = Reconstructor(calibration)
    estimated = np.zeros_like(visible) if estimated is None else estimated
    return [live.update(MarkerFrame(float(t), p, v, estimated=e))
            for t, p, v, e in zip(t_s, positions, visible, estimated)]


@pytest.fixture(scope="module")
def first_steps():
    return _song("first-steps")


def test_the_calibration_pose_reconstructs_itself():
    body = Body.from_stature(1.78)
    joints, markers = calibration_pose(body, facing_rad=-0.7, origin_m=(0.5, 0.0, 0.2))
    calibration = calibrate(np.arange(100) / 50, np.tile(markers, (100, 1, 1)))
    poses = reconstruct(calibration, np.arange(3) / 60, np.tile(markers, (3, 1, 1)))
    assert np.abs(poses.positions_m - joints).max() < 1e-3
    assert np.all(poses.confidence == SEEN)


def test_a_real_bodys_posture_puts_pelvis_and_shoulders_ahead_of_the_trunk_line():
    body = Body.from_stature(1.78)
    facing = -0.7
    _, markers = calibration_pose(body, facing_rad=facing)
    plain = calibrate(np.arange(100) / 50, np.tile(markers, (100, 1, 1)))
    posture = Posture(pelvis_forward_m=0.05, shoulder_protraction_rad=0.4)
    real = dataclasses.replace(plain, posture=posture)
    still = np.tile(markers, (3, 1, 1))
    before = reconstruct(plain, np.arange(3) / 60, still).positions_m[-1]
    after = reconstruct(real, np.arange(3) / 60, still).positions_m[-1]
    forward = plain.forward
    # Standing over its feet, the pelvis stands its posture's offset ahead of the head joint.
    moved = after[J["pelvis"]] - before[J["pelvis"]]
    assert moved @ forward == pytest.approx(0.05, abs=2e-3)
    assert np.linalg.norm(moved - (moved @ forward) * forward) < 0.01
    for side in ("left", "right"):
        shoulder = after[J[f"{side}_shoulder"]] - after[J["chest"]]
        assert np.linalg.norm(shoulder) == pytest.approx(body.shoulder_width_m / 2)
        assert shoulder @ forward == pytest.approx(body.shoulder_width_m / 2 * math.sin(0.4),
                                                   abs=0.01)


@pytest.mark.parametrize("song_id", SONGS)
def test_a_songs_own_markers_give_its_pose_back(song_id):
    motion, markers = _song(song_id)
    poses = reconstruct(_calibration_of_dancer(motion), motion.times_s, markers)
    error_m = np.linalg.norm(poses.positions_m - motion.positions_m, axis=2)
    # Measured 1.7, 3.4 and 3.4 cm over all 22 joints (the goal: 4 cm); 2.3, 5.2 and
    # 4.7 cm over the pelvis, shoulders, elbows and knees (the pelvis model fitted to a real
    # player costs these synthetic dancers about a centimetre there).
    assert error_m.mean() < 0.036
    assert error_m[:, [J[name] for name in TRUTH_JOINTS]].mean() < 0.055
    assert error_m[:, J["head"]].mean() < 0.01  # the marker joints are on their markers
    # Wrists and ankles sit on their markers, except a hand the estimated shoulder cannot
    # reach: the arm then points at it.
    assert np.median(error_m[:, [J["left_hand"], J["right_foot"]]]) < 1e-9
    assert error_m[:, [J["left_hand"], J["right_foot"]]].max() < 0.06


def test_the_real_tennis_serve_is_reconstructed_within_what_was_measured(corpus):
    take = tennis_take(corpus)
    if take is None:
        pytest.skip("the corpus lacks c3d/kinematics_tennis_serve.c3d")
    # Against joint centres: measured 7.7 cm (7.9 on the first half the constants were fitted
    # on, 7.4 on the second; the goal is 8 cm), no joint over 8.8 cm.
    errors = take_errors(take, "centres")
    assert np.mean(list(errors.values())) < 0.08
    assert max(errors.values()) < 0.095
    second_half = take_errors(take, "centres", slice(len(take["t_s"]) // 2, None))
    assert np.mean(list(second_half.values())) < 0.08
    # Against the skin markers themselves (the pelvis markers 9 cm above the hip joints):
    # measured 9.1 cm.
    assert np.mean(list(take_errors(take, "truth").values())) < 0.095


def test_the_limbs_hung_from_the_true_trunk_measure_what_the_trunk_costs(corpus):
    # The benchmark's ceiling figures: the same limbs hung from the true pelvis and heading
    # (measured 5.6 cm against joint centres, 8.0 against the skin markers), and the skin
    # figure of a pose exactly on the joint centres (6.0 cm).
    take = tennis_take(corpus)
    if take is None:
        pytest.skip("the corpus lacks c3d/kinematics_tennis_serve.c3d")
    positions = given_true_trunk(take)
    assert np.isfinite(positions).all()
    assert np.allclose(positions[:, J["pelvis"]], take["centres"]["pelvis"])
    hip_line = positions[:, J["right_hip"]] - positions[:, J["left_hip"]]
    hip_line[:, 1] = 0.0
    along = np.einsum("fi,fi->f", hip_line / np.linalg.norm(hip_line, axis=1, keepdims=True),
                      take["right"])
    assert np.median(along) > np.cos(np.radians(3.0))  # the hips tilt with the trunk
    given = pose_errors(take, positions, "centres")
    assert np.mean(list(given.values())) < np.mean(list(take_errors(take, "centres").values()))
    assert 0.05 < np.mean(list(pose_errors(take, positions, "truth").values())) < 0.09
    exact = {name: take["centres"][name] for name in TRUTH_JOINTS}
    floor_m = np.mean([np.linalg.norm(exact[name] - take["truth"][name], axis=1).mean()
                       for name in TRUTH_JOINTS])
    assert 0.05 < floor_m < 0.07


def test_joint_centres_of_the_tennis_take_sit_where_anatomy_has_them(corpus):
    take = tennis_take(corpus)
    if take is None:
        pytest.skip("the corpus lacks c3d/kinematics_tennis_serve.c3d")
    skin, centres = take["truth"], take["centres"]
    # The hip joint centres' midpoint 6 to 12 cm below the ASIS/PSIS centroid; the knee and
    # elbow centres half a joint width (plus the marker) inside their lateral markers; the
    # shoulder centres a few centimetres below the acromion markers.
    drop_m = np.median(skin["pelvis"][:, 1] - centres["pelvis"][:, 1])
    assert 0.06 < drop_m < 0.12
    for side in ("left", "right"):
        knee = np.linalg.norm(skin[f"{side}_knee"] - centres[f"{side}_knee"], axis=1)
        assert np.allclose(knee, 0.057)
        below_m = np.median(skin[f"{side}_shoulder"][:, 1] - centres[f"{side}_shoulder"][:, 1])
        assert 0.02 < below_m < 0.09
        inward = centres[f"{side}_knee"] - skin[f"{side}_knee"]
        other = "right" if side == "left" else "left"
        toward = skin[f"{other}_knee"] - skin[f"{side}_knee"]
        assert np.median(np.einsum("fi,fi->f", inward, toward)) > 0  # medial, not lateral
    assert 0.15 < np.median(np.linalg.norm(centres["left_shoulder"] - centres["right_shoulder"],
                                           axis=1)) * 0.5 < 0.2


@pytest.mark.parametrize("posture", ["joints", "plug-in-gait"])
def test_batch_and_live_paths_give_the_same_poses(first_steps, posture):
    motion, markers = first_steps
    frames = slice(0, 400)
    t_s, positions = motion.times_s[frames], markers[frames].copy()
    rng = np.random.default_rng(5)
    visible = rng.random(positions.shape[:2]) > 0.2
    visible[:10, 1] = False  # never seen at first: the calibration pose stands in
    estimated = visible & (rng.random(visible.shape) > 0.9)
    positions[~visible] = np.nan
    calibration = dataclasses.replace(_calibration_of_dancer(motion),
                                      posture=POSTURES[posture])
    batch = reconstruct(calibration, t_s, positions, visible, estimated)
    live = _live(calibration, t_s, positions, visible, estimated)
    live_positions = np.stack([pose.positions_m for pose in live])
    assert np.abs(live_positions - batch.positions_m).max() < 1e-9
    assert np.array_equal(np.stack([pose.confidence for pose in live]), batch.confidence)
    assert np.abs(live[123].local_quats - batch.local_quats[123]).max() < 1e-9
    assert np.abs(live[77].joint_angles - batch.joint_angles[77]).max() < 1e-9
    assert batch[50].t_s == t_s[50] and len(batch) == 400


def test_a_lost_marker_holds_its_last_good_position_with_low_confidence(first_steps):
    motion, markers = first_steps
    positions = markers[:120].copy()
    visible = np.ones(positions.shape[:2], dtype=bool)
    visible[60:, 2] = False  # the right hand goes out of view at frame 60
    positions[60:, 2] = np.nan
    poses = reconstruct(_calibration_of_dancer(motion), motion.times_s[:120], positions,
                        visible)
    hand = poses.positions_m[:, J["right_hand"]]
    assert np.abs(hand[60:] - hand[59]).max() < 0.08  # it stays by the last sighting
    assert np.all(poses.marker_confidence[60:, 2] == HELD)
    assert np.all(poses.confidence[60:, J["right_elbow"]] == HELD)
    assert np.all(poses.confidence[60:, J["left_elbow"]] == SEEN)
    assert np.all(poses.confidence[:60] == SEEN)


@given(visible=arrays(bool, (30, 5)), noise=st.floats(0.0, 0.5), seed=st.integers(0, 2 ** 16))
def test_no_nan_ever_leaves_the_reconstruction(visible, noise, seed):
    body = Body.from_stature(1.7)
    _, markers = calibration_pose(body)
    rng = np.random.default_rng(seed)
    positions = np.tile(markers, (30, 1, 1)) + rng.normal(0.0, noise, (30, 5, 3))
    positions[~visible] = np.nan
    positions[rng.random(positions.shape) < 0.05] = np.inf  # a broken sample is not seen
    calibration = calibration_of_body(body)
    batch = reconstruct(calibration, np.arange(30) / 60, positions, visible)
    for values in (batch.positions_m, batch.local_quats, batch.joint_angles, batch.confidence):
        assert np.isfinite(values).all()
    assert np.all((batch.confidence > 0) & (batch.confidence <= 1))
    live = _live(calibration, np.arange(30) / 60, positions, visible)
    assert np.abs(np.stack([p.positions_m for p in live]) - batch.positions_m).max() < 1e-9


def test_the_pose_rotations_put_the_game_skeleton_on_the_positions(first_steps):
    motion, markers = first_steps
    poses = reconstruct(_calibration_of_dancer(motion), motion.times_s[:300], markers[:300])
    again = forward_kinematics(poses.skeleton, poses.positions_m[:, 0], poses.local_quats)
    assert np.abs(again - poses.positions_m).max() < 1e-6


def test_the_heading_filter_lags_one_frame_at_most(monkeypatch):
    """A player turning steadily: the smoothed heading trails the true one by one frame (the
    pull toward the calibrated facing is switched off to see the filter alone)."""
    import clonemotion.body.reconstruct as reconstruct_module

    monkeypatch.setattr(reconstruct_module, "FACING_PRIOR", 0.0)
    body = Body.from_stature(1.7)
    rate_rad = math.radians(3.0)  # per frame
    frames = 60
    markers = np.stack([calibration_pose(body, facing_rad=k * rate_rad)[1]
                        for k in range(frames)])
    poses = reconstruct(calibration_of_body(body), np.arange(frames) / 60, markers)
    hips = poses.positions_m[:, J["right_hip"]] - poses.positions_m[:, J["left_hip"]]
    yaw = np.unwrap(np.arctan2(hips[:, 2], hips[:, 0]) * -1.0)
    lag_frames = (np.arange(frames) * rate_rad - yaw)[20:] / rate_rad
    assert np.all(lag_frames < 1.0 + 0.01) and np.all(lag_frames > 0.9)


def test_joint_angles_of_a_t_pose_and_of_a_bent_elbow():
    body = Body.from_stature(1.7)
    joints, _ = calibration_pose(body)
    angles = dict(zip(JOINT_ANGLES, joint_angles(joints[None])[0]))
    for side in ("left", "right"):
        assert angles[f"{side}_elbow_flexion"] == pytest.approx(0.0, abs=1e-9)
        assert angles[f"{side}_knee_flexion"] == pytest.approx(0.0, abs=1e-9)
        assert angles[f"{side}_shoulder_elevation"] == pytest.approx(math.pi / 2)
        assert angles[f"{side}_shoulder_swing"] == pytest.approx(math.pi / 2)
        assert angles[f"{side}_hip_elevation"] == pytest.approx(0.0, abs=1e-9)
    assert angles["trunk_lean"] == pytest.approx(0.0, abs=1e-9)
    assert angles["trunk_twist"] == pytest.approx(0.0, abs=1e-9)
    bent = joints.copy()
    elbow = bent[J["right_elbow"]]
    # Forearm turned forward (-Z): a 90° elbow, and the hand end follows.
    bent[J["right_hand"]] = elbow + [0.0, 0.0, -body.forearm_m]
    lean = bent.copy()
    lean[J["chest"]] = lean[J["pelvis"]] + body.spine_m * np.array([0.0, 0.5 ** 0.5, -0.5 ** 0.5])
    both = dict(zip(JOINT_ANGLES, joint_angles(np.stack((bent, lean)))[1]))
    assert dict(zip(JOINT_ANGLES, joint_angles(bent[None])[0]))["right_elbow_flexion"] \
        == pytest.approx(math.pi / 2)
    assert both["trunk_lean"] == pytest.approx(math.pi / 4)


def test_the_output_is_the_game_skeleton_of_the_calibrated_body():
    body = Body.from_stature(1.6)
    poses = reconstruct(calibration_of_body(body), np.zeros(1),
                        calibration_pose(body)[1][None])
    assert poses.skeleton.names == GAME_JOINTS
    assert poses.skeleton.same_as(body.skeleton())
    assert poses.positions_m.shape == (1, 22, 3) and poses.local_quats.shape == (1, 22, 4)
    empty = reconstruct(calibration_of_body(body), np.zeros(0), np.zeros((0, 5, 3)))
    assert empty.positions_m.shape == (0, 22, 3)


@given(positions=arrays(float, (12, 5, 3), elements=st.floats(-3.0, 3.0)),
       visible=arrays(bool, (12, 5)))
def test_no_nan_from_markers_anywhere_even_all_on_one_point(positions, visible):
    """Markers in impossible places (crossed, on top of each other, under the floor) still
    give a finite pose, the same on both paths."""
    positions = positions.copy()
    positions[3] = positions[3, 0]  # every marker on one point
    calibration = calibration_of_body(Body.from_stature(1.7))
    batch = reconstruct(calibration, np.arange(12) / 60, positions, visible)
    assert np.isfinite(batch.positions_m).all() and np.isfinite(batch.joint_angles).all()
    assert np.isfinite(batch.local_quats).all()
    live = _live(calibration, np.arange(12) / 60, positions, visible)
    assert np.abs(np.stack([p.positions_m for p in live]) - batch.positions_m).max() < 1e-9
