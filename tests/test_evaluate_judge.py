"""Moment-by-moment judgement on explicit timelines: windows, tiers, texts, unseen markers, and
the live path giving exactly the batch path's flashes."""

from __future__ import annotations

import numpy as np
import pytest

from clonemotion.evaluate import KeyPosture, MomentJudge, Tier, judge_take
from clonemotion.evaluate.judge import WINDOW_S, flash_text, moment_score, tier_of
from tests.evaluate_players import setup, take
from tests.test_evaluate_chart import chart_of

# The player stands on the spot: head at 1.5 m, feet apart; the origin is then (0, 0, 0).
STANDING = np.array([[0.0, 1.5, 0.0], [-0.6, 1.4, 0.0], [0.6, 1.4, 0.0],
                     [-0.1, 0.08, 0.0], [0.1, 0.08, 0.0]])
KEY_S = 10.0


def one_key(markers=("left_hand",), target=(-0.6, 1.8, 0.0), stature_m=1.7):
    """A chart with one key posture at 10 s: the left hand raised to 1.8 m."""
    key = KeyPosture(KEY_S, 600, tuple(markers), np.array([target] * len(markers)))
    return chart_of((key,), stature_m)


def timeline(raise_at_s: float | None, *, rate_hz=100.0, hand=(-0.6, 1.8, 0.0), hidden=()):
    """Frames from 9 s to 11 s; the left hand is at ``hand`` from ``raise_at_s`` on."""
    t_s = np.arange(9.0, 11.0, 1.0 / rate_hz)
    markers = np.repeat(STANDING[None], len(t_s), axis=0)
    if raise_at_s is not None:
        markers[t_s >= raise_at_s, 1] = hand
    visible = np.ones((len(t_s), 5), dtype=bool)
    for start_s, end_s, marker in hidden:
        visible[(t_s >= start_s) & (t_s < end_s), marker] = False
    return t_s, markers, visible


def live(chart, t_s, markers, visible):
    judge = MomentJudge(chart)
    flashes = []
    for frame in range(len(t_s)):
        flashes += judge.feed(t_s[frame], markers[frame], visible[frame])
    return flashes + judge.finish(), judge


@pytest.mark.parametrize("late_s", [0.0, 0.1, 0.19, -0.15])
def test_a_pose_within_one_reaction_time_of_the_key_is_perfect(late_s):
    flashes = judge_take(one_key(), *timeline(KEY_S + late_s))
    assert [(f.tier, f.text) for f in flashes] == [(Tier.PERFECT, "Perfect")]
    assert flashes[0].offset_s == pytest.approx(max(late_s, -WINDOW_S), abs=0.011)


def test_a_pose_reached_after_the_window_counts_what_the_window_saw():
    flashes = judge_take(one_key(), *timeline(KEY_S + 0.3))
    assert flashes[0].tier is Tier.MISS
    assert flashes[0].text == "left hand too low"  # 1.4 m instead of 1.8 m
    assert flashes[0].error_m == pytest.approx([0.0, -0.4, 0.0])


@pytest.mark.parametrize(("hand", "text", "tier"), [
    ((-0.6, 1.8 - 0.12, 0.0), "Good", Tier.GOOD),
    ((-0.6 - 0.2, 1.8, 0.0), "left hand a little left", Tier.OK),
    ((-0.6 + 0.5, 1.8, 0.0), "left hand too far right", Tier.MISS),
    ((-0.6, 1.8, -0.5), "left hand too far forward", Tier.MISS),
    ((-0.6 + 0.25, 1.8 + 0.25, 0.25), "left hand is off", Tier.MISS),
])
def test_tiers_and_texts_say_how_far_and_which_way(hand, text, tier):
    flashes = judge_take(one_key(), *timeline(9.5, hand=hand))
    assert (flashes[0].tier, flashes[0].text) == (tier, text)


def test_distances_are_judged_as_a_share_of_the_players_stature():
    """The same 15 cm is good enough for an adult and a miss for a child."""
    adult = judge_take(one_key(stature_m=1.9), *timeline(9.5, hand=(-0.6, 1.65, 0.0)))
    child = judge_take(one_key(stature_m=1.0), *timeline(9.5, hand=(-0.6, 1.65, 0.0)))
    assert adult[0].tier is Tier.GOOD and child[0].tier is Tier.MISS
    assert tier_of(0.0) is Tier.PERFECT and tier_of(1.0) is Tier.MISS


def test_a_marker_hidden_for_the_whole_window_is_unseen_never_a_miss():
    window = (KEY_S - 0.3, KEY_S + 0.3, 1)
    flashes = judge_take(one_key(("left_hand", "right_hand")), *timeline(None, hidden=[window]))
    assert flashes[0].tier is Tier.UNSEEN and flashes[0].text == "left hand not seen"
    assert np.isnan(flashes[0].distance)
    assert flashes[1].tier is Tier.MISS
    assert moment_score(flashes) == 0.0  # the right hand's miss alone
    assert moment_score([flashes[0]]) == 100.0


def test_a_marker_seen_for_part_of_the_window_is_judged_on_that_part():
    window = (KEY_S - 0.3, KEY_S + 0.05, 1)
    flashes = judge_take(one_key(), *timeline(KEY_S, hidden=[window]))
    assert flashes[0].tier is Tier.PERFECT
    assert flashes[0].offset_s == pytest.approx(0.05, abs=0.011)


def test_live_judging_decides_a_key_when_its_window_closes():
    chart = one_key()
    judge = MomentJudge(chart)
    t_s, markers, visible = timeline(KEY_S)
    decided_at = None
    for frame in range(len(t_s)):
        if judge.feed(t_s[frame], markers[frame], visible[frame]):
            decided_at = t_s[frame]
    assert decided_at == pytest.approx(KEY_S + WINDOW_S + 0.01, abs=1e-6)
    assert judge.finish() == []
    assert judge.moment_score == 100.0


def test_keys_never_reached_are_unseen_when_the_song_ends():
    judge = MomentJudge(one_key())
    judge.feed(1.0, STANDING, np.ones(5, dtype=bool))
    flashes = judge.finish()
    assert [f.tier for f in flashes] == [Tier.UNSEEN]


def test_live_and_batch_give_the_same_flashes_on_a_whole_song():
    s = setup("neon-shuffle")
    t_s, markers, visible = take(s, delay_s=0.12, noise_m=0.01, dropout=0.1,
                                 amplitude={"left_hand": 0.7}, seed=3)
    batch = judge_take(s.chart, t_s, markers, visible)
    streamed, judge = live(s.chart, t_s, markers, visible)
    assert len(batch) == len(streamed) == sum(len(key.markers) for key in s.chart.keys)
    for one, other in zip(batch, streamed):
        assert (one.t_s, one.joint, one.tier, one.text) == (other.t_s, other.joint, other.tier,
                                                            other.text)
        assert one.offset_s == other.offset_s
        np.testing.assert_array_equal(one.error_m, other.error_m)
    assert judge.moment_score == moment_score(batch)
    assert {flash.tier for flash in batch} >= {Tier.PERFECT, Tier.OK}


def test_flash_texts_for_every_tier():
    error = np.array([0.0, -0.3, 0.0])
    assert flash_text("right_foot", Tier.MISS, error) == "right foot too low"
    assert flash_text("right_foot", Tier.OK, error) == "right foot a little low"
    assert flash_text("head", Tier.UNSEEN, error * np.nan) == "head not seen"
    assert flash_text("head", Tier.PERFECT, error) == "Perfect"
    assert all(len(tier.colour) == 3 for tier in Tier)
