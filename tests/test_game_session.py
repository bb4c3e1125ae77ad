"""The Session on explicit timelines and whole songs: what it returns for each frame, what it
never does (raise, read a clock), and that it gives the batch evaluation's result."""

from __future__ import annotations

import numpy as np
import pytest

from clonemotion.evaluate import evaluate_performance, judge_take
from clonemotion.game import Session
from clonemotion.tracking.frame import MarkerFrame
from tests.evaluate_players import setup, take


def frames(t_s, markers, visible):
    return [MarkerFrame(t, m, v) for t, m, v in zip(t_s, markers, visible)]


@pytest.fixture(scope="module")
def played():
    s = setup("first-steps")
    take_arrays = take(s, delay_s=0.05, noise_m=0.005, dropout=0.05)
    session = Session(s.chart)
    events = [event for frame in frames(*take_arrays) for event in session.feed(frame)]
    return s, take_arrays, session, events


def test_each_key_posture_gives_a_key_event_and_a_flash_per_judged_marker(played):
    s, _, session, events = played
    keys = [event for event in events if event.kind == "key"]
    assert [event.key_index for event in keys] == list(range(len(s.chart.keys)))
    assert [event.t_s for event in keys] == [key.t_s for key in s.chart.keys]
    flashes = [event for event in events if event.kind == "flash"]
    result = session.finish()
    judged = sum(len(key.markers) for key in s.chart.keys)
    assert len(result.flashes) == judged
    # The last keys' windows close only when the song ends.
    assert judged - 2 * len(s.chart.keys[-1].markers) <= len(flashes) <= judged
    assert {event.tier for event in flashes} <= {"Perfect", "Good", "OK", "Miss", "Unseen"}


def test_the_result_is_the_batch_evaluation_of_what_the_session_took(played):
    s, _, session, _ = played
    t_s, markers, visible = session.recorded()
    batch = evaluate_performance(s.chart, t_s, markers, visible,
                                 flashes=judge_take(s.chart, t_s, markers, visible))
    live = session.finish()
    assert live.score == batch.score and live.moment_score == batch.moment_score
    assert [item.text for item in live.advice] == [item.text for item in batch.advice]
    assert live.score >= 90
    assert session.finish() is live  # asked again, the same result


def test_frames_are_kept_as_a_recording_keeps_them(played):
    _, (t_s, markers, _), session, _ = played
    kept_t, kept_markers, _ = session.recorded()
    assert np.array_equal(kept_t, t_s.astype(np.float32).astype(float))
    seen = np.isfinite(kept_markers)
    assert np.array_equal(kept_markers[seen], kept_markers[seen].astype(np.float32))


def test_frames_out_of_order_or_broken_are_left_out_never_raised():
    s = setup("first-steps")
    session = Session(s.chart)
    still = np.tile([[0.0, 1.5, 0.0], [-0.6, 1.4, 0], [0.6, 1.4, 0], [-0.1, 0.08, 0],
                     [0.1, 0.08, 0.0]], (1, 1))
    seen = np.ones(5, dtype=bool)
    assert session.feed(MarkerFrame(1.0, still, seen)) == []
    assert session.feed(MarkerFrame(0.5, still, seen)) == []  # older than the last one
    assert session.feed(MarkerFrame(1.0, still, seen)) == []  # the same time again
    assert session.feed(MarkerFrame(float("nan"), still, seen)) == []
    session.feed(MarkerFrame(1.1, np.full((5, 3), np.nan), seen))  # nothing really seen
    assert session.late_frames == 3
    assert session.frames == 2
    assert not session.recorded()[2][1].any()


def test_a_marker_lost_for_half_a_second_warns_once_and_again_when_back():
    s = setup("first-steps")
    session = Session(s.chart)
    t_s, markers, visible = take(s)
    hidden = (t_s >= 10.0) & (t_s < 11.0)
    visible[hidden, 3] = False
    markers[hidden, 3] = np.nan
    events = [e for frame in frames(t_s, markers, visible) for e in session.feed(frame)
              if e.kind in ("lost", "found")]
    assert [(e.kind, e.joint) for e in events] == [("lost", "left_foot"), ("found", "left_foot")]
    assert events[0].t_s == pytest.approx(10.5, abs=0.01)
    assert events[0].text == "left foot not seen: check the marker"
    assert events[1].t_s == pytest.approx(11.0, abs=0.01)


def test_a_practice_range_judges_and_scores_that_part_only():
    s = setup("first-steps")
    session = Session(s.chart, start_s=15.0, end_s=25.0)
    assert session.chart.keys and all(15.0 <= key.t_s <= 25.0 for key in session.chart.keys)
    for frame in frames(*take(s, delay_s=0.05, noise_m=0.005)):
        session.feed(frame)
    t_s = session.recorded()[0]
    assert t_s.min() >= 15.0 and t_s.max() <= 25.0
    result = session.finish()
    assert result.score >= 85
    assert all(15.0 <= flash.t_s <= 25.0 for flash in result.flashes)


def test_a_play_the_tracker_never_saw_ends_with_advice_to_check_it():
    s = setup("first-steps")
    session = Session(s.chart)
    t_s, markers, visible = take(s)
    visible[:] = False
    for frame in frames(t_s, markers, visible):
        session.feed(frame)
    result = session.finish()
    assert result.score == 0 and result.advice[0].kind == "tracker"
    assert "did not see your markers" in result.advice[0].text
    assert session.feed(MarkerFrame(t_s[-1] + 1, markers[0], visible[0])) == []  # after finish


def test_a_range_that_covers_no_time_is_refused():
    from clonemotion.errors import EvaluationError

    with pytest.raises(EvaluationError, match="covers no time"):
        Session(setup("first-steps").chart, start_s=30.0, end_s=20.0)


def test_a_practice_stretch_does_not_count_its_edges_against_the_player():
    """The last turn of a stretch may be matched by a move just after it, which the session
    does not see: it is not a missed turn (it once cost the feet a third of their timing)."""
    s = setup("neon-shuffle")
    session = Session(s.chart, start_s=57.05, end_s=65.8)
    for frame in frames(*take(s, delay_s=0.12, noise_m=0.004)):
        session.feed(frame)
    limbs = {limb.marker: limb for limb in session.finish().limbs}
    assert {"left_foot", "right_foot"} <= set(limbs)
    assert all(limb.timing >= 85 for limb in limbs.values()), limbs


def test_a_marker_the_tracker_only_predicted_is_not_judged():
    # The labeling fills a short occlusion with predictions (``estimated``); they are where the
    # tracker guessed the marker went, not where the player put it. Here the guesses are 40 cm
    # off around one key of the left hand: the key is judged on the seen moments of its
    # window, and a key whose whole window was predicted is unseen, never a Miss.
    s = setup("first-steps")
    t_s, markers, visible = take(s, delay_s=0.0)
    hand = 1  # left_hand
    keys = [key for key in s.chart.keys if "left_hand" in key.markers]
    window_s = Session(s.chart).settings.judge_window_s
    partly, wholly = keys[0], keys[1]
    estimated = np.zeros_like(visible)
    for key, start_s in ((partly, partly.t_s - 0.05), (wholly, wholly.t_s - window_s - 0.02)):
        guessed = (t_s >= start_s) & (t_s <= key.t_s + window_s + 0.02)
        estimated[guessed, hand] = True
        markers[guessed, hand] += [0.4, 0.0, 0.0]
    session = Session(s.chart)
    for t, m, v, e in zip(t_s, markers, visible, estimated):
        session.feed(MarkerFrame(t, m, v, estimated=e))
    flashes = {(f.t_s, f.joint): f for f in session.finish().flashes}
    assert flashes[(partly.t_s, "left_hand")].tier.title in ("Perfect", "Good")
    assert flashes[(wholly.t_s, "left_hand")].tier.title == "Unseen"
    assert not session.recorded()[2][estimated[:, hand], hand].any()
