"""The final evaluation on every bundled song, with constructed players (issue: Evaluation and
advice). These are the experiment the default scales were chosen by: they protect the order
of the scores, the advice each fault gets, and that what the tracker does not see never counts
against the player."""

from __future__ import annotations

import numpy as np
import pytest

from clonemotion.errors import ConfigError, EvaluationError
from clonemotion.evaluate import EvaluationSettings, Tier, evaluate_performance
from clonemotion.evaluate.score import clock, grade_of, sections
from tests.evaluate_players import SONG_IDS, late_between, setup, take

NOISE_M = 0.005


def evaluated(song_id: str, dance: str | None = None, **options):
    s = setup(song_id)
    t_s, markers, visible = take(s, setup(dance) if dance else None, **options)
    return evaluate_performance(s.chart, t_s, markers, visible)


@pytest.fixture(scope="module", params=SONG_IDS)
def song_id(request) -> str:
    return request.param


@pytest.fixture(scope="module")
def close(song_id):
    return evaluated(song_id, delay_s=0.05, noise_m=NOISE_M)


def test_a_close_follower_scores_high_and_gets_no_timing_advice(close):
    assert close.score >= 90
    assert close.moment_score >= 90
    assert close.grade in ("S", "A")
    assert not [item for item in close.advice if item.kind == "timing"]


def test_a_player_late_in_one_stretch_is_told_so_there(song_id, close):
    s = setup(song_id)
    start = s.song.offset_s + round(0.45 * s.duration_s)
    late = evaluated(song_id, delay_s=late_between(start, start + 10), noise_m=NOISE_M)
    timing = [item for item in late.advice if item.kind == "timing"]
    assert timing, [item.text for item in late.advice]
    assert timing[0].direction == "late"
    assert start - 1 <= timing[0].time_s <= start + 2
    assert "too late at" in timing[0].text and clock(timing[0].time_s) in timing[0].text
    assert late.score < close.score


def test_a_right_arm_at_half_amplitude_is_told_it_moves_too_little(song_id, close):
    half = evaluated(song_id, delay_s=0.05, noise_m=NOISE_M, amplitude={"right_hand": 0.5})
    first = half.advice[0]
    assert (first.kind, first.limb, first.direction) == ("posture", "right_hand", "too little")
    assert "right arm" in first.text and "too little" in first.text
    right = next(limb for limb in half.limbs if limb.marker == "right_hand")
    left = next(limb for limb in half.limbs if limb.marker == "left_hand")
    assert right.posture < left.posture - 30
    assert half.score < close.score


def test_a_limb_too_big_is_told_it_moves_too_much(song_id):
    big = evaluated(song_id, delay_s=0.05, noise_m=NOISE_M, amplitude={"left_hand": 1.5})
    first = big.advice[0]
    assert (first.kind, first.limb, first.direction) == ("posture", "left_hand", "too much")


def test_scores_follow_the_order_of_the_faults(song_id, close):
    late = evaluated(song_id, delay_s=0.3, noise_m=NOISE_M)
    half_arm = evaluated(song_id, delay_s=0.05, noise_m=NOISE_M, amplitude={"right_hand": 0.5})
    timid = evaluated(song_id, noise_m=NOISE_M, amplitude=dict.fromkeys(
        ("head", "left_hand", "right_hand", "left_foot", "right_foot"), 0.6))
    other = next(other for other in SONG_IDS if other != song_id)
    different = evaluated(song_id, dance=other, noise_m=NOISE_M)
    scores = [close.score, late.score, half_arm.score, timid.score, different.score]
    assert scores == sorted(scores, reverse=True), scores
    assert different.score < 50
    assert different.grade in ("D", "E")


def test_table_2_a_late_good_shape_beats_an_on_time_wrong_shape_on_curve_fitting(song_id):
    """Paper Table 2: the moment-by-moment score and the curve fitting may disagree, and the
    curve fitting forgives a delay that the moment judge cannot."""
    delayed = evaluated(song_id, delay_s=0.45, noise_m=NOISE_M)
    misshapen = evaluated(song_id, noise_m=NOISE_M, amplitude={"left_hand": 0.7,
                                                                "right_hand": 0.7})
    assert delayed.score > misshapen.score
    assert delayed.moment_score < misshapen.moment_score


def test_markers_the_tracker_loses_never_count_against_the_player(song_id, close):
    dropped = evaluated(song_id, delay_s=0.05, noise_m=NOISE_M, dropout=0.2)
    assert abs(dropped.score - close.score) < 2.0
    s = setup(song_id)
    t_s, markers, visible = take(s, delay_s=0.05, noise_m=NOISE_M)
    hidden = (t_s > s.song.offset_s + 20) & (t_s < s.song.offset_s + 32)
    visible[hidden, 1] = False  # the left hand behind the body for 12 s
    markers[hidden, 1] = np.nan
    occluded = evaluate_performance(s.chart, t_s, markers, visible)
    assert abs(occluded.score - close.score) < 2.0
    assert abs(occluded.moment_score - close.moment_score) < 3.0
    inside = [flash for flash in occluded.flashes if flash.joint == "left_hand"
              and s.song.offset_s + 20.3 < flash.t_s < s.song.offset_s + 31.7]
    assert inside and all(flash.tier is Tier.UNSEEN for flash in inside)
    assert all(flash.text == "left hand not seen" for flash in inside)


def test_a_marker_never_seen_leaves_its_limb_out_of_the_score(song_id, close):
    s = setup(song_id)
    t_s, markers, visible = take(s, delay_s=0.05, noise_m=NOISE_M)
    visible[:, 2] = False
    markers[:, 2] = np.nan
    result = evaluate_performance(s.chart, t_s, markers, visible)
    assert "right_hand" not in [limb.marker for limb in result.limbs]
    assert abs(result.score - close.score) < 3.0


def test_the_result_holds_the_curves_for_the_results_screen(close):
    curves = close.curves
    frames = len(curves.t_s)
    for array in (curves.reference, curves.player, curves.aligned, curves.fitted):
        assert array.shape == (frames, 5, 3)
    assert curves.seen.shape == curves.warp_s.shape == (frames, 5)
    scored = [limb.marker for limb in close.limbs]
    assert set(curves.matches_s) == set(scored)
    assert abs(sum(limb.weight for limb in close.limbs) - 1.0) < 1e-9
    for limb in close.limbs:
        assert 0 <= limb.timing <= 100 and 0 <= limb.posture <= 100
        assert limb.matched <= limb.extremes


def test_nothing_seen_is_a_clear_error_not_a_zero():
    s = setup("first-steps")
    t_s, markers, visible = take(s)
    visible[:] = False
    with pytest.raises(EvaluationError, match="saw none of the judged markers"):
        evaluate_performance(s.chart, t_s, markers * np.nan, visible)


def test_a_take_of_the_wrong_shape_is_refused():
    s = setup("first-steps")
    t_s, markers, visible = take(s)
    with pytest.raises(EvaluationError, match=r"markers \(F, 5, 3\)"):
        evaluate_performance(s.chart, t_s, markers[:, :4], visible)
    with pytest.raises(EvaluationError, match="increase"):
        evaluate_performance(s.chart, t_s[::-1], markers, visible)


def test_settings_out_of_range_are_refused_naming_the_setting():
    with pytest.raises(ConfigError, match="evaluation.timing_weight"):
        EvaluationSettings(timing_weight=1.5)
    with pytest.raises(ConfigError, match="evaluation.match_window_s"):
        EvaluationSettings(match_window_s=0)


def test_at_most_max_advice_items_ordered_by_what_they_are_worth():
    result = evaluated("thunder-stomp", noise_m=NOISE_M, delay_s=0.3,
                       amplitude={"right_hand": 0.5, "left_foot": 0.6})
    assert 1 <= len(result.advice) <= 3
    gains = [item.gain for item in result.advice]
    assert gains == sorted(gains, reverse=True)
    none = evaluate_performance(setup("thunder-stomp").chart,
                                *take(setup("thunder-stomp"), noise_m=NOISE_M, delay_s=0.3),
                                settings=EvaluationSettings(max_advice=0))
    assert none.advice == ()


def test_grades_and_clock_text():
    assert [grade_of(score) for score in (100, 90, 75, 60, 45, 10)] == list("SABCDE")
    assert clock(42.4) == "0:42" and clock(70.0) == "1:10"


def test_sections_are_the_labels_and_pieces_between_them():
    cuts = sections(0.0, 40.0, [("wave", 10.0, 15.0)])
    assert ("wave" in [cut[2] for cut in cuts])
    assert cuts[0][0] == 0.0 and cuts[-1][1] == 40.0
    assert all(b - a <= 8.0 + 1e-9 for a, b, _ in cuts)
    assert all(cuts[i][1] == cuts[i + 1][0] for i in range(len(cuts) - 1))
