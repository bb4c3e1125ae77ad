"""The tracker as input (clonemotion.game.gestures): a hand held up selects, a sideways step
and back moves; one gesture is one action. Marker timelines are written out explicitly."""

from __future__ import annotations

import numpy as np

from clonemotion.game.gestures import Gestures
from clonemotion.game.machine import Action
from clonemotion.tracking.frame import MarkerFrame

RATE_HZ = 60.0
# head, left hand, right hand, left foot, right foot: a player standing, arms down, facing -Z
STANDING = np.array([[0.0, 1.60, 0.0], [-0.25, 0.95, 0.0], [0.25, 0.95, 0.0],
                     [-0.12, 0.08, 0.0], [0.12, 0.08, 0.0]])
HEAD, LEFT_HAND, RIGHT_HAND, LEFT_FOOT, RIGHT_FOOT = range(5)


def play(moves, until_s: float, gestures: Gestures | None = None,
         hidden=lambda t: ()) -> list[tuple[float, Action]]:
    """Feed frames from 0 to ``until_s``; ``moves(t)`` gives {marker: position} changes from
    STANDING, ``hidden(t)`` the markers not seen. The actions with their frame's time."""
    gestures = gestures or Gestures()
    out = []
    for t in np.arange(0.0, until_s, 1.0 / RATE_HZ):
        t = round(float(t), 6)
        positions = STANDING.copy()
        for marker, where in moves(t).items():
            positions[marker] = where
        visible = np.ones(5, bool)
        visible[list(hidden(t))] = False
        out += [(t, action) for action in gestures.update(MarkerFrame(t, positions, visible))]
    return out


def hand_up(start_s: float, end_s: float, hand: int = RIGHT_HAND):
    return lambda t: {hand: [0.2, 1.85, 0.0]} if start_s <= t < end_s else {}


def foot_out(start_s: float, end_s: float, foot: int = LEFT_FOOT, dx_m: float = -0.33):
    def moves(t):
        if start_s <= t < end_s:
            return {foot: STANDING[foot] + [dx_m, 0.1, 0.0]}
        return {}
    return moves


def test_a_hand_held_above_the_head_for_a_second_is_one_select():
    actions = play(hand_up(1.0, 4.0), 5.0)
    assert [a for _, a in actions] == [Action.SELECT]
    assert 2.0 <= actions[0][0] < 2.0 + 1.5 / RATE_HZ


def test_a_hand_lowered_before_the_second_selects_nothing():
    assert play(hand_up(1.0, 1.9), 4.0) == []


def test_lowering_the_hand_rearms_select():
    def twice(t):
        return {**hand_up(1.0, 2.5)(t), **hand_up(3.0, 4.2, LEFT_HAND)(t)}
    assert [round(t, 1) for t, _ in play(twice, 5.0)] == [2.0, 4.0]


def test_arms_out_at_shoulder_height_are_not_a_hand_up():
    # the calibration pose: wrists at shoulder height, below the head marker
    t_pose = {LEFT_HAND: [-0.75, 1.45, 0.0], RIGHT_HAND: [0.75, 1.45, 0.0]}
    assert play(lambda t: t_pose, 3.0) == []


def test_a_short_dropout_keeps_the_hold_and_a_long_one_restarts_it():
    # 0.2 s unseen in the middle of the hold: still SELECT at 2.0 s
    short = play(hand_up(1.0, 3.0), 3.0,
                 hidden=lambda t: [RIGHT_HAND] if 1.4 <= t < 1.6 else [])
    assert [round(t, 1) for t, _ in short] == [2.0]
    # the head lost for 0.8 s: the hold counts again from when it is seen (1.8 s -> 2.8 s)
    long = play(hand_up(1.0, 4.0), 4.0, hidden=lambda t: [HEAD] if 1.0 <= t < 1.8 else [])
    assert [round(t, 1) for t, _ in long] == [2.8]


def test_hold_progress_fills_while_the_hand_is_up():
    gestures = Gestures()
    play(hand_up(1.0, 3.0), 1.5, gestures)
    assert 0.45 < gestures.hold_progress(1.5) < 0.55
    assert Gestures().hold_progress(1.0) == 0.0


def test_a_step_left_and_back_is_left_when_the_foot_is_back():
    actions = play(foot_out(1.0, 1.5), 3.0)
    assert [a for _, a in actions] == [Action.LEFT]
    assert abs(actions[0][0] - 1.5) < 1.5 / RATE_HZ


def test_a_step_right_with_either_foot_is_right():
    assert [a for _, a in play(foot_out(1.0, 1.6, RIGHT_FOOT, +0.3), 3.0)] == [Action.RIGHT]
    # the left foot crossing over to the right is a step right too
    assert [a for _, a in play(foot_out(1.0, 1.6, LEFT_FOOT, +0.3), 3.0)] == [Action.RIGHT]


def test_a_small_shuffle_is_no_step():
    assert play(foot_out(1.0, 1.5, dx_m=-0.2), 3.0) == []


def test_a_foot_out_longer_than_a_second_is_the_player_moving():
    assert play(foot_out(1.0, 2.3), 4.0) == []


def test_after_moving_the_new_place_is_the_rest():
    # the player moves 0.4 m left (both feet) at 1 s, then steps right and back from there
    moved = np.array([-0.4, 0.0, 0.0])

    def moves(t):
        if t < 1.0:
            return {}
        feet = {LEFT_FOOT: STANDING[LEFT_FOOT] + moved, RIGHT_FOOT: STANDING[RIGHT_FOOT] + moved}
        if 3.0 <= t < 3.5:
            feet[RIGHT_FOOT] = feet[RIGHT_FOOT] + [0.3, 0.1, 0.0]
        return feet
    assert [(round(t, 1), a) for t, a in play(moves, 5.0)] == [(3.5, Action.RIGHT)]


def test_feet_apart_and_back_together_are_one_action():
    def jump(t):
        return {**foot_out(1.0, 1.4, LEFT_FOOT, -0.3)(t), **foot_out(1.0, 1.4, RIGHT_FOOT, 0.3)(t)}
    assert len(play(jump, 3.0)) == 1


def test_steps_in_quick_succession_are_each_an_action_after_the_cooldown():
    def steps(t):
        return {**foot_out(1.0, 1.3)(t), **foot_out(2.0, 2.3)(t)}
    assert [(round(t, 1), a) for t, a in play(steps, 4.0)] == [(1.3, Action.LEFT),
                                                                (2.3, Action.LEFT)]


def test_a_step_while_the_hand_goes_up_is_cooled_down():
    # SELECT at 2.0 s; a step back at 2.2 s is within the cooldown and dropped
    def both(t):
        return {**hand_up(1.0, 3.0)(t), **foot_out(1.9, 2.2)(t)}
    assert [a for _, a in play(both, 4.0)] == [Action.SELECT]


def test_a_foot_unseen_for_long_finds_its_rest_again_before_stepping():
    # the left foot is lost from 1.0 to 2.0 s and reappears out to the side: no rest yet
    def hidden(t):
        return [LEFT_FOOT] if 1.0 <= t < 2.0 else []
    assert play(foot_out(2.0, 2.4), 3.0, hidden=hidden) == []
