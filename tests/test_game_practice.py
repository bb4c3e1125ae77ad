"""Practice: the stretch of the top advice, half speed then full, judged by the same Session."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from clonemotion.evaluate import Advice, evaluate_performance
from clonemotion.game import Session
from clonemotion.game.practice import LEAD_IN_S, practice_plan
from clonemotion.tracking.frame import MarkerFrame
from clonemotion.tracking.synthetic import perform
from tests.evaluate_players import TRACKER_HZ, late_between, setup, take


def test_the_plan_is_the_labelled_stretch_of_the_top_advice_slow_then_full():
    s = setup("first-steps")
    late = late_between(40.0, 50.0)  # late through the knee tap (40-50 s)
    result = evaluate_performance(s.chart, *take(s, delay_s=late, noise_m=0.005))
    top = next(item for item in result.advice if item.kind == "timing")
    plan = practice_plan(result, s.chart)
    assert [step.speed for step in plan] == [0.5, 1.0]
    assert plan[0].start_s <= top.time_s <= plan[0].end_s
    assert plan[0].title == "Slowly: the knee tap"
    assert (plan[0].start_s, plan[0].end_s) == (40.0 - LEAD_IN_S, 50.0)


def test_a_stretch_with_a_label_is_named_by_it():
    s = setup("first-steps")
    result = evaluate_performance(s.chart, *take(s, delay_s=0.05, noise_m=0.005,
                                                 amplitude={"right_hand": 0.4}))
    plan = practice_plan(result, s.chart)
    label = s.chart.label_at(result.advice[0].time_s)
    if label:
        assert plan[0].title == f"Slowly: the {label}"
    assert plan[1].title.startswith("Now at full speed: ")


def test_nothing_to_practise_without_advice_on_the_dance():
    s = setup("first-steps")
    result = evaluate_performance(s.chart, *take(s, delay_s=0.02, noise_m=0.002))
    assert practice_plan(replace(result, advice=()), s.chart) == ()
    tracker_only = Advice("tracker", "", 0.0, "", 0.0, "The tracker did not see you", 0.0)
    assert practice_plan(replace(result, advice=(tracker_only,)), s.chart) == ()


def test_a_half_speed_step_is_judged_in_music_time():
    """At half speed the music (and the character) take twice as long; a player following
    0.2 s behind in their own time is 0.1 s behind in the music's."""
    s = setup("first-steps")
    step_start, step_end = 15.0, 25.0
    wall_s = np.arange(0.0, 2 * (step_end - step_start), 1.0 / TRACKER_HZ)
    music_s = step_start + 0.5 * wall_s
    markers, visible = perform(s.motion, music_s - s.song.offset_s - 0.5 * 0.2, noise_m=0.005)
    session = Session(s.chart, start_s=step_start, end_s=step_end)
    for t, m, v in zip(music_s, markers, visible):
        session.feed(MarkerFrame(float(t), m, v))
    result = session.finish()
    assert result.score >= 85
    assert session.frames == pytest.approx(len(wall_s), abs=2)
