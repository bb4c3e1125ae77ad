"""Body calibration from a held T-pose or A-pose (clonemotion.body.calibrate)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from benchmarks.body import tennis_take
from clonemotion.body import (
    PLACEMENTS,
    POSTURES,
    Posture,
    calibrate,
    calibration_pose,
    proportioned_body,
)
from clonemotion.errors import CalibrationError
from clonemotion.kinematics import Body

RATE_HZ = 50.0


def _long_armed_body(stature_m: float = 1.66, arm_factor: float = 1.08) -> Body:
    lengths = dataclasses.asdict(Body.from_stature(stature_m))
    lengths["upper_arm_m"] *= arm_factor
    lengths["forearm_m"] *= arm_factor
    return Body(**lengths)


def _hold(markers: np.ndarray, seconds: float = 2.0, noise_m: float = 0.0, seed: int = 0
          ) -> tuple[np.ndarray, np.ndarray]:
    frames = int(seconds * RATE_HZ)
    rng = np.random.default_rng(seed)
    return (np.arange(frames) / RATE_HZ,
            np.tile(markers, (frames, 1, 1)) + rng.normal(0.0, noise_m, (frames, 5, 3)))


def _segment_errors(fitted: Body, truth: Body) -> dict[str, float]:
    return {f.name: abs(getattr(fitted, f.name) / getattr(truth, f.name) - 1)
            for f in dataclasses.fields(Body)}


@pytest.mark.parametrize("elevation_deg", [90.0, 45.0, 110.0])
def test_a_held_pose_gives_the_body_its_markers_measure(elevation_deg):
    truth = _long_armed_body()
    _, markers = calibration_pose(truth, facing_rad=0.4, origin_m=(0.3, 0.0, -1.0),
                                  elevation_rad=math.radians(elevation_deg))
    t_s, held = _hold(markers, noise_m=0.002)
    calibration = calibrate(t_s, held)
    # Arms measured, not taken from the ratios: the 8 % longer arms are found.
    assert max(_segment_errors(calibration.body, truth).values()) < 0.01
    assert calibration.stature_m == pytest.approx(truth.stature_m, rel=0.005)
    assert calibration.facing_rad == pytest.approx(0.4, abs=0.01)
    assert calibration.origin_m == pytest.approx((0.3, 0.0, -1.0), abs=0.01)
    assert calibration.confidence > 0.8 and calibration.notes == ()
    assert calibration.arm_span_m == pytest.approx(
        truth.shoulder_width_m + 2 * (truth.upper_arm_m + truth.forearm_m + truth.hand_m),
        rel=0.01)


def test_marker_offsets_of_the_placement_are_taken_off_and_the_foot_height_measured():
    # Worn markers: a real body, in joint-centre proportions and with a real posture.
    truth = proportioned_body(1.85, joint_centres=True)
    offsets = dataclasses.replace(PLACEMENTS["plug-in-gait"].scaled(1.85 / 1.72),
                                  foot_up_m=-0.02)
    _, markers = calibration_pose(truth, offsets=offsets)
    t_s, held = _hold(markers)
    calibration = calibrate(t_s, held, placement="plug-in-gait")
    assert max(_segment_errors(calibration.body, truth).values()) < 0.01
    assert calibration.offsets.foot_up_m == pytest.approx(-0.02, abs=0.003)
    assert calibration.offsets.hand_along_m == pytest.approx(offsets.hand_along_m, rel=0.01)
    expected = POSTURES["plug-in-gait"].scaled(calibration.stature_m / 1.72)
    assert calibration.posture == expected and expected.pelvis_forward_m > 0.05
    assert calibrate(*_hold(calibration_pose(truth)[1])).posture == Posture()
    # The same markers read as if on the joints make a taller player with longer arms.
    naive = calibrate(t_s, held)
    assert naive.stature_m > truth.stature_m + 0.05


@pytest.mark.parametrize("change, message", [
    ("arms_down", "raise both arms to the sides"),
    ("arms_front", "raise both arms to the sides, not in front"),
    ("arms_up", "lower your arms"),
    ("foot_up", "stand on both feet"),
    ("crouch", "stand up straight"),
    ("swapped", "left and right markers disagree"),
])
def test_a_pose_that_is_not_a_calibration_pose_is_refused_with_what_to_do(change, message):
    body = Body.from_stature(1.7)
    elevation = {"arms_down": 0.15, "arms_up": math.radians(170)}.get(change, math.pi / 2)
    joints, markers = calibration_pose(body, elevation_rad=elevation)
    if change == "arms_front":
        shoulder_y = joints[7, 1]
        markers[1] = [-0.4, shoulder_y, -0.65]
        markers[2] = [0.4, shoulder_y, -0.65]
    elif change == "foot_up":
        markers[3, 1] += 0.4
    elif change == "crouch":
        markers[:3, 1] -= 1.0
    elif change == "swapped":
        markers[[1, 2]] = markers[[2, 1]]
    t_s, held = _hold(markers)
    with pytest.raises(CalibrationError, match=message):
        calibrate(t_s, held)


def test_a_shaky_hold_lowers_the_confidence_not_the_body():
    truth = Body.from_stature(1.7)
    _, markers = calibration_pose(truth)
    t_s, held = _hold(markers, noise_m=0.03, seed=3)
    calibration = calibrate(t_s, held)
    assert calibration.confidence < 0.5
    assert any("shaky" in note for note in calibration.notes)
    assert max(_segment_errors(calibration.body, truth).values()) < 0.03


def test_a_marker_lost_for_part_of_the_hold_lowers_the_confidence():
    truth = Body.from_stature(1.7)
    _, markers = calibration_pose(truth)
    t_s, held = _hold(markers)
    visible = np.ones(held.shape[:2], dtype=bool)
    visible[:30, 2] = False  # 30 % of the frames without the right hand
    held[:30, 2] = np.nan
    calibration = calibrate(t_s, held, visible)
    assert calibration.confidence == pytest.approx(0.7, abs=0.02)
    assert any("right hand" in note for note in calibration.notes)
    assert max(_segment_errors(calibration.body, truth).values()) < 0.005
    visible[:70, 2] = False
    with pytest.raises(CalibrationError, match="right hand in only 30%"):
        calibrate(t_s, held, visible)


def test_the_stillest_two_seconds_are_found_in_a_take_that_moves_first():
    truth = _long_armed_body()
    _, markers = calibration_pose(truth)
    rng = np.random.default_rng(1)
    moving = np.tile(markers, (150, 1, 1)) + rng.normal(0.0, 0.2, (150, 5, 3))
    held = np.concatenate((moving, np.tile(markers, (100, 1, 1))))
    t_s = np.arange(len(held)) / RATE_HZ
    calibration = calibrate(t_s, held)
    assert max(_segment_errors(calibration.body, truth).values()) < 1e-6
    assert calibration.confidence > 0.95
    # Told to start where the player was moving: a body, but a shaky one.
    moved = calibrate(t_s, held, start_s=0.0, hold_s=2.0)
    assert moved.confidence < 0.1 and any("shaky" in note for note in moved.notes)
    with pytest.raises(CalibrationError, match="no marker frames between 9 s and 11 s"):
        calibrate(t_s, held, start_s=9.0)


def test_an_unknown_placement_is_named():
    _, markers = calibration_pose(Body.from_stature(1.7))
    with pytest.raises(CalibrationError, match="no marker placement 'gloves'"):
        calibrate(*_hold(markers), placement="gloves")


def test_the_real_tennis_player_standing_is_refused_then_measured_standing(corpus):
    take = tennis_take(corpus)
    if take is None:
        pytest.skip("the corpus lacks c3d/kinematics_tennis_serve.c3d")
    t_s, markers = take["t_s"][:100], take["markers"][:100]
    # The take starts with the arms hanging: not a calibration pose.
    with pytest.raises(CalibrationError, match="raise both arms to the sides"):
        calibrate(t_s, markers, placement="plug-in-gait")
    calibration = calibrate(t_s, markers, placement="plug-in-gait", standing=True)
    assert 1.6 < calibration.stature_m < 1.8
    assert calibration.confidence <= 0.5 and any("standing" in n for n in calibration.notes)
    # Segments between the joint centres the markers give: within 5 % (measured 1.8 % to
    # 3.9 %). The shoulder width is the game's (acromion to acromion): within 5 % of the
    # shoulder markers.
    for segment in ("upper_arm_m", "forearm_m", "thigh_m", "shin_m", "hip_width_m"):
        measured = take["measured_centres"][segment]
        assert getattr(calibration.body, segment) == pytest.approx(measured, rel=0.05), segment
    assert calibration.body.shoulder_width_m == pytest.approx(
        take["measured"]["shoulder_width_m"], rel=0.05)
    # The player faces +Z in this take: the facing says so.
    assert abs(abs(calibration.facing_rad) - math.pi) < math.radians(25)
