"""The cabinet's flow on explicit timelines: which screen follows which, and when. The credits
and high scores here are a plain stand-in; the real ones are tested in their own files and in
the headless evening."""

from __future__ import annotations

from dataclasses import replace
from datetime import UTC
from pathlib import Path

import numpy as np
import pytest

from clonemotion.body.calibrate import calibration_pose
from clonemotion.config import defaults
from clonemotion.game.cabinet import Cabinet, enabled_songs, song_length_s
from clonemotion.game.credits import CreditRules
from clonemotion.game.machine import Action, Machine
from clonemotion.game.states import (
    ATTRACT_SCREENS,
    FLOW,
    NAME_TIMEOUT_S,
    RESULTS_S,
    SCREENS,
    SELECT_TIMEOUT_S,
)
from clonemotion.game.store import Store
from clonemotion.kinematics.body import Body
from clonemotion.tracking.frame import MarkerFrame

SONGS = Path(__file__).resolve().parents[1] / "songs"


class Coins:
    """Pay mode, one coin a credit, two stages a credit."""

    def __init__(self) -> None:
        self.credits = 0
        self.stages_left = 0
        self.log: list[tuple[str, float]] = []

    def insert_coin(self, now_s):
        self.credits += 1
        self.log.append(("coin", now_s))
        return f"credits {self.credits}"

    def display(self):
        return f"CREDITS {self.credits}"

    def can_start(self):
        return self.credits > 0

    def start_game(self, now_s):
        self.credits -= 1
        self.stages_left += 2

    def stage_cost(self, length_s):
        return 1

    def can_play(self, length_s):
        return self.stages_left >= 1

    def play_song(self, length_s, now_s):
        self.stages_left -= 1
        self.log.append(("stage", now_s))

    def has_stages(self):
        return self.stages_left > 0

    def end_game(self, now_s):
        self.log.append(("end", now_s))


class Purse(Coins):
    """The coins above, with a high-score list whose best is ``best``."""

    def __init__(self, best=None) -> None:
        super().__init__()
        self.best = best
        self.added = []

    def high_score_rank(self, song_id, score):
        return 1 if self.best is None or score > self.best else None

    def add_high_score(self, song_id, name, score, now_s):
        self.added.append((song_id, name, score))

    def top_scores(self, song_id, count):
        return [(name, score) for song, name, score in self.added if song == song_id][:count]


class Operator:
    """The smallest operator menu: back leaves."""

    name = "operator"

    def enter(self, cabinet, now_s):
        pass

    def action(self, cabinet, action, now_s):
        return "leave" if action is Action.BACK else None

    def tick(self, cabinet, now_s):
        return None

    def view(self, cabinet, now_s):
        return {}


@pytest.fixture(scope="module")
def songs():
    return enabled_songs(SONGS)


def cabinet_machine(songs, scores=None):
    cabinet = Cabinet(defaults(), SONGS, list(songs), scores or Purse(), seed=3)
    machine = Machine(cabinet, {**SCREENS, "operator": Operator}, FLOW)
    machine.begin(0.0)
    return machine


def run(machine, until_s, *, frames=None, step_s=1 / 30):
    """Tick the machine from where it was to ``until_s``, giving it tracker frames from
    ``frames(machine, now)``."""
    start = max([getattr(machine, "ticked_s", 0.0)] + [t.t_s for t in machine.transitions])
    for now in np.arange(start, until_s, step_s):
        machine.tick(float(now))
        if frames is not None and machine.watching:
            frame = frames(machine, float(now))
            if frame is not None:
                machine.frame(frame, float(now))
    machine.ticked_s = max(start, until_s)


def t_pose(machine, now_s):
    _, markers = calibration_pose(Body.from_stature(1.66))
    return MarkerFrame(now_s, markers, np.ones(5, dtype=bool))


def standing_still(machine, now_s):
    if machine.state.name == "calibration":
        return t_pose(machine, now_s)
    _, markers = calibration_pose(Body.from_stature(1.66), elevation_rad=0.2)
    return MarkerFrame(now_s, markers, np.ones(5, dtype=bool))


def names(machine):
    return [(t.origin, t.outcome, t.target) for t in machine.transitions]


def test_the_attract_loop_shows_its_screens_in_order_and_round_again(songs):
    machine = cabinet_machine(songs)
    seen = []
    t = 0.0
    for _, seconds in ATTRACT_SCREENS * 2:
        run(machine, t + 0.5)
        seen.append(machine.view(t + 0.5)["screen"])
        t += seconds
        run(machine, t)
    assert seen == [screen for screen, _ in ATTRACT_SCREENS] * 2
    high_scores_at = sum(seconds for _, seconds in ATTRACT_SCREENS[:3]) + 1.0
    assert set(machine.view(high_scores_at)["high_scores"]) == {song.id for song in songs}
    assert machine.state.name == "attract" and not machine.transitions


def test_the_demo_is_a_real_play_of_an_enabled_song(songs):
    machine = cabinet_machine(songs)
    demo_at = sum(seconds for _, seconds in ATTRACT_SCREENS[:2])
    run(machine, demo_at + 20.0)
    view = machine.view(demo_at + 20.0)
    assert view["screen"] == "demo" and view["demo_song"] in [song.id for song in songs]
    assert machine.state.demo.frames > 15 * 60


def test_start_without_a_credit_does_nothing_and_a_coin_makes_one(songs):
    machine = cabinet_machine(songs)
    machine.action(Action.START, 1.0)
    assert machine.state.name == "attract"
    machine.action(Action.COIN, 2.0)
    assert machine.view(2.0)["credits"] == "CREDITS 1"
    machine.action(Action.START, 3.0)
    assert names(machine) == [("attract", "start", "calibration")]


def test_what_is_said_shows_for_a_moment_and_a_coin_only_in_the_credit_line(songs):
    machine = cabinet_machine(songs)
    machine.action(Action.COIN, 2.0)
    assert machine.view(2.1)["notices"] == [] and machine.view(2.1)["credits"] == "CREDITS 1"
    machine.cabinet.say("calibration timed out: playing with an average body", 3.0)
    assert machine.view(6.9)["notices"] == ["calibration timed out: playing with an average body"]
    assert machine.view(7.1)["notices"] == []


def test_with_no_song_to_play_start_keeps_the_credit_and_says_to_call_the_operator():
    machine = cabinet_machine([])
    machine.action(Action.COIN, 1.0)
    view = machine.view(1.0)
    assert view["no_songs"] and not view["can_start"]  # the prompt does not invite a start
    machine.action(Action.START, 2.0)
    assert machine.state.name == "attract" and machine.cabinet.credits.credits == 1
    assert "call the operator" in machine.view(2.5)["notices"][-1]
    shown = set()
    for now_s in np.arange(3.0, 200.0, 1.0):  # the attract loop goes round without a demo
        run(machine, float(now_s))
        shown.add(machine.view(float(now_s))["screen"])
    assert machine.state.name == "attract" and shown == {"logo", "how_to_play", "high_scores"}


def a_game_started(songs, scores=None):
    machine = cabinet_machine(songs, scores)
    machine.action(Action.COIN, 1.0)
    machine.action(Action.START, 2.0)
    run(machine, 5.0, frames=t_pose)
    assert machine.state.name == "select"
    return machine


def test_a_held_t_pose_calibrates_the_player(songs):
    machine = a_game_started(songs)
    player = machine.cabinet.player
    assert player.stature_m == pytest.approx(1.66, abs=0.03)
    assert machine.transitions[-1].outcome == "calibrated"
    assert 4.0 <= machine.transitions[-1].t_s <= 4.5  # two seconds of hold


def calibration_screen(songs, poses, until_s, step_s=1 / 60):
    """A machine on the calibration screen from 2 s, fed ``poses(t_s)`` (markers) to
    ``until_s``; returns it and its views each step."""
    machine = cabinet_machine(songs)
    machine.action(Action.COIN, 1.0)
    machine.action(Action.START, 2.0)
    views = {}
    for now in np.arange(2.0, until_s, step_s):
        now = float(now)
        machine.tick(now)
        if machine.state.name != "calibration":
            break
        machine.frame(MarkerFrame(now, poses(now), np.ones(5, dtype=bool)), now)
        views[round(now, 4)] = machine.view(now)
    return machine, views


def test_the_hold_bar_fills_while_the_t_pose_is_held_and_a_dropped_arm_starts_it_again(songs):
    _, t_pose_m = calibration_pose(Body.from_stature(1.66))
    _, arms_down_m = calibration_pose(Body.from_stature(1.66), elevation_rad=-1.2)

    def poses(t_s):  # held 1 s, the arms down for half a second, held again
        return arms_down_m if 3.0 <= t_s < 3.5 else t_pose_m

    machine, views = calibration_screen(songs, poses, 8.0)

    def near(t_s):
        return views[min(views, key=lambda k: abs(k - t_s))]

    assert near(2.5)["hold_progress"] == pytest.approx(0.25, abs=0.03)
    assert near(2.95)["hold_progress"] == pytest.approx(0.475, abs=0.03)
    # the dropped arms are told at once (not after a hold's length) and empty the bar
    assert near(3.15)["hold_progress"] is None
    assert "raise both arms" in near(3.15)["advice"]
    assert near(4.0)["hold_progress"] == pytest.approx(0.25, abs=0.05)
    assert machine.transitions[-1].outcome == "calibrated"
    assert 5.5 <= machine.transitions[-1].t_s <= 5.65  # two seconds after the arms went up
    assert machine.cabinet.player.stature_m == pytest.approx(1.66, abs=0.03)


def test_a_t_pose_that_walks_away_is_not_a_hold(songs):
    # Every moment is a good T-pose, but the player drifts sideways at 10 cm/s: the hold
    # starts again each time a marker is 15 cm from where it began, and never completes.
    _, t_pose_m = calibration_pose(Body.from_stature(1.66))
    machine, views = calibration_screen(
        songs, lambda t_s: t_pose_m + [0.1 * (t_s - 2.0), 0.0, 0.0], 10.0)
    assert machine.state.name == "calibration"
    assert max(v["hold_progress"] or 0.0 for v in views.values()) < 0.85
    assert "hold still" in views[max(views)]["advice"]


def test_select_moves_the_wheel_and_times_out_to_the_song_under_it(songs):
    machine = a_game_started(songs)
    entered = machine.transitions[-1].t_s
    machine.action(Action.RIGHT, entered + 1.0)
    view = machine.view(entered + 1.1)
    assert view["index"] == 1 and view["preview"] is None  # the wheel has not rested yet
    assert machine.view(entered + 1.5)["preview"]["song"] == songs[1].id
    run(machine, entered + SELECT_TIMEOUT_S + 0.1)
    assert machine.transitions[-1].outcome == "chosen"
    assert machine.cabinet.song.id == songs[1].id and machine.state.name == "play"


def test_a_whole_game_song_results_name_entry_and_game_over(songs):
    scores = Purse()
    machine = a_game_started(songs, scores)
    machine.action(Action.SELECT, 6.0)
    song = machine.cabinet.song
    assert machine.state.name == "play"
    run(machine, 6.0 + 2.0 + song_length_s(song) + 1.5,
        frames=standing_still)
    assert machine.state.name == "results"
    result = machine.cabinet.result
    assert result.score < 50  # standing still is no dance
    entered = machine.transitions[-1].t_s
    assert machine.view(entered + 2.0)["time_left_s"] == pytest.approx(RESULTS_S - 2.0)
    machine.action(Action.START, machine.transitions[-1].t_s + 1.0)
    assert machine.state.name == "name_entry"
    t = machine.transitions[-1].t_s
    machine.action(Action.RIGHT, t + 0.5)   # A -> B
    machine.action(Action.SELECT, t + 1.0)
    machine.action(Action.RIGHT, t + 1.5)
    machine.action(Action.RIGHT, t + 1.6)   # A -> C
    machine.action(Action.START, t + 2.0)
    assert scores.added == [(song.id, "BC", result.score)]
    assert machine.state.name in ("practice_offer", "select")


def test_the_screens_tell_the_display_what_it_shows_beside_the_state(songs):
    """Whether START would begin a game, each song's best score on the wheel (read when the
    wheel comes up), and the song the results are of."""
    scores = Purse()
    scores.added.append((songs[0].id, "ACE", 88.0))
    machine = cabinet_machine(songs, scores)
    assert machine.view(0.5)["can_start"] is False  # pay mode, no coin yet
    machine.action(Action.COIN, 1.0)
    assert machine.view(1.1)["can_start"] is True
    machine.action(Action.START, 2.0)
    run(machine, 5.0, frames=t_pose)
    wheel = machine.view(5.0)["songs"]
    assert wheel[0]["best_score"] == 88.0 and wheel[1]["best_score"] is None
    machine.action(Action.SELECT, 6.0)
    run(machine, 6.0 + 2.0 + song_length_s(machine.cabinet.song) + 1.5, frames=standing_still)
    assert machine.view(machine.ticked_s)["song_title"] == songs[0].title


def test_name_entry_ends_by_itself_after_its_timeout(songs):
    scores = Purse()
    machine = a_game_started(songs, scores)
    machine.action(Action.SELECT, 6.0)
    song = machine.cabinet.song
    run(machine, 6.0 + 2.0 + song_length_s(song) + 1.5,
        frames=standing_still)
    machine.action(Action.START, machine.transitions[-1].t_s + 0.5)
    entered = machine.transitions[-1].t_s
    run(machine, entered + NAME_TIMEOUT_S + 0.1)
    assert [t.outcome for t in machine.transitions if t.origin == "name_entry"] == ["done"]
    assert len(scores.added) == 1


def test_the_service_key_opens_the_operator_menu_from_any_screen(songs):
    machine = a_game_started(songs)
    machine.action(Action.SERVICE, 7.0)
    assert machine.state.name == "operator"
    machine.action(Action.SERVICE, 7.5)  # pressed again inside the menu: stays
    assert machine.state.name == "operator"
    machine.action(Action.BACK, 8.0)
    assert names(machine)[-2:] == [("select", "service", "operator"),
                                   ("operator", "leave", "attract")]


def test_the_flow_names_only_screens_that_exist():
    for (origin, _), target in FLOW.items():
        assert origin in SCREENS or origin in ("operator", "*")
        assert callable(target) or target in SCREENS or target == "operator"


def finish_song(machine, press=True):
    """Play the song out (standing still) and, with ``press``, leave its results."""
    song = machine.cabinet.song
    start = machine.transitions[-1].t_s
    run(machine, start + 2.0 + song_length_s(song) + 1.5, frames=standing_still)
    assert machine.state.name == "results"
    if press:
        machine.action(Action.START, machine.transitions[-1].t_s + 0.5)


def test_practice_then_the_last_stage_then_a_continue_without_calibrating(songs):
    machine = a_game_started(songs, Purse(best=1000.0))  # no high scores this time
    player = machine.cabinet.player
    machine.action(Action.SELECT, 6.0)
    finish_song(machine)
    assert machine.state.name == "practice_offer"
    machine.action(Action.START, machine.transitions[-1].t_s + 0.5)
    practice = machine.state
    assert practice.name == "practice" and practice.speed == 0.5
    steps_start = machine.transitions[-1].t_s
    slow = machine.cabinet.session.chart.keys
    assert slow and all(practice.music_start_s <= key.t_s <= practice.music_end_s
                        for key in slow)
    span = practice.music_end_s - practice.music_start_s
    run(machine, steps_start + 2.0 + (span + 1.0) / 0.5 + 0.5, frames=standing_still)
    assert machine.state.name == "practice" and machine.state.speed == 1.0
    run(machine, machine.ticked_s + 2.0 + span + 2.0, frames=standing_still)
    assert machine.state.name == "select"  # one stage of two left; practice costs none
    assert machine.cabinet.credits.stages_left == 1
    machine.action(Action.SELECT, machine.ticked_s + 0.1)
    finish_song(machine)
    machine.action(Action.BACK, machine.transitions[-1].t_s + 0.5)  # no practice, thanks
    assert machine.state.name == "game_over"
    t = machine.transitions[-1].t_s
    machine.action(Action.COIN, t + 2.0)
    machine.action(Action.START, t + 3.0)
    assert names(machine)[-1] == ("game_over", "continue", "select")
    assert machine.cabinet.player is player  # the same player goes on: no calibration


def test_game_over_times_out_to_the_attract_loop_and_forgets_the_player(songs):
    machine = a_game_started(songs, Purse(best=1000.0))
    machine.cabinet.credits.stages_left = 1
    machine.action(Action.SELECT, 6.0)
    finish_song(machine)
    machine.action(Action.BACK, machine.transitions[-1].t_s + 0.5)
    assert machine.state.name == "game_over"
    run(machine, machine.transitions[-1].t_s + 10.5)
    assert machine.state.name == "attract" and machine.cabinet.player is None


# --- with the cabinet's real purse on a database ----------------------------------------------

def real_machine(songs, tmp_path, mode, coins_per_credit=1):
    from datetime import datetime

    from clonemotion.config import parse_config
    from clonemotion.game.cabinet import Purse
    from clonemotion.game.credits import Credits

    config = parse_config(f'[cabinet]\ncoin_mode = "{mode}"\ncoins_per_credit = '
                          f'{coins_per_credit}\n[plays]\nrecord = false\n')
    purse = Purse(Credits(Store(tmp_path / "cabinet.sqlite"), CreditRules.from_config(config)),
                  datetime(2026, 12, 16, 20, 0, tzinfo=UTC))
    machine = Machine(Cabinet(config, SONGS, list(songs), purse), {**SCREENS,
                                                                   "operator": Operator}, FLOW)
    machine.begin(0.0)
    return machine


@pytest.mark.parametrize(("mode", "shown_after_coin", "starts_without_coin"), [
    ("home", "", True), ("free", "FREE PLAY", True), ("pay", "CREDITS 0  1/2", False)])
def test_coin_up_in_each_coin_mode(songs, tmp_path, mode, shown_after_coin, starts_without_coin):
    machine = real_machine(songs, tmp_path, mode, coins_per_credit=2)
    machine.action(Action.COIN, 1.0)
    assert machine.view(1.0)["credits"] == shown_after_coin
    machine.action(Action.START, 2.0)
    assert (machine.state.name == "calibration") == starts_without_coin
    if not starts_without_coin:
        machine.action(Action.COIN, 3.0)
        assert machine.view(3.0)["credits"] == "CREDIT 1  0/2"
        machine.action(Action.START, 4.0)
        assert machine.state.name == "calibration"
        assert machine.view(4.0)["credits"] == "CREDITS 0  0/2"
    assert machine.cabinet.credits.store.coins_total() == (1 if starts_without_coin else 2)


def test_a_long_song_costs_more_stages_and_the_last_stage_ends_the_game(songs, tmp_path):
    machine = real_machine(songs, tmp_path, "free")
    machine.cabinet.credits.credits.rules = replace(
        machine.cabinet.credits.credits.rules, songs_per_credit=2, long_song_s=60.0)
    machine.action(Action.START, 1.0)
    run(machine, 4.0, frames=t_pose)
    assert machine.cabinet.credits.stages_left == 2
    machine.action(Action.SELECT, 5.0)  # every bundled song is over 60 s: two stages
    assert machine.cabinet.credits.stages_left == 0
    finish_song(machine)
    assert machine.state.name == "name_entry"  # a first score on a new cabinet is the best
    machine.action(Action.START, machine.transitions[-1].t_s + 0.5)
    machine.action(Action.BACK, machine.transitions[-1].t_s + 0.5)
    assert machine.state.name == "game_over"


def reach(songs, screen):
    """A machine showing ``screen``, got there by the buttons a player would press."""
    if screen == "attract":
        return cabinet_machine(songs)
    if screen == "calibration":
        machine = cabinet_machine(songs)
        machine.action(Action.COIN, 1.0)
        machine.action(Action.START, 2.0)
        return machine
    machine = a_game_started(songs)
    if screen == "select":
        return machine
    machine.cabinet.credits.stages_left = 1
    machine.action(Action.SELECT, 6.0)
    if screen == "play":
        return machine
    finish_song(machine, press=screen != "results")
    if screen in ("results", "name_entry"):
        return machine
    machine.action(Action.START, machine.transitions[-1].t_s + 0.5)  # the name
    machine.action(Action.BACK, machine.transitions[-1].t_s + 0.5)  # no practice
    return machine


@pytest.mark.parametrize("screen", ["attract", "calibration", "select", "play", "results",
                                    "name_entry", "game_over"])
def test_the_service_key_works_from_every_screen_and_leads_back_to_attract(songs, screen):
    machine = reach(songs, screen)
    assert machine.state.name == screen
    now = max([t.t_s for t in machine.transitions] + [getattr(machine, "ticked_s", 0.0)])
    machine.action(Action.SERVICE, now + 0.5)
    assert machine.state.name == "operator"
    machine.action(Action.BACK, now + 1.0)
    assert machine.state.name == "attract"


def test_a_hand_held_up_on_the_wheel_chooses_the_song(songs):
    from clonemotion.game.gestures import Gestures

    machine = a_game_started(songs)
    machine.gestures = Gestures()
    _, markers = calibration_pose(Body.from_stature(1.66), elevation_rad=0.2)
    hand_up = markers.copy()
    hand_up[2] = markers[0] + [0.1, 0.25, 0.0]  # the right hand above the head
    for now in np.arange(5.0, 6.5, 1 / 60):
        machine.frame(MarkerFrame(float(now), hand_up, np.ones(5, dtype=bool)), float(now))
    assert names(machine)[-1] == ("select", "chosen", "play")


def test_a_broken_song_is_left_off_the_wheel_and_said_so(tmp_path):
    import shutil

    songs = tmp_path / "songs"
    shutil.copytree(SONGS, songs, ignore=shutil.ignore_patterns(".cache"))
    (songs / "neon-shuffle" / "song.toml").write_text("title = 3\n")
    problems = []
    offered = enabled_songs(songs, problems)
    assert [song.id for song in offered] == ["first-steps", "thunder-stomp"]
    assert problems and problems[0].startswith("neon-shuffle is not offered: ")
    from clonemotion.errors import SongError

    with pytest.raises(SongError):
        enabled_songs(songs)


def test_the_service_key_during_a_game_ends_it_in_the_store(songs, tmp_path):
    machine = real_machine(songs, tmp_path, "free")
    machine.action(Action.START, 1.0)
    assert machine.cabinet.credits.credits.game is not None
    machine.action(Action.SERVICE, 2.0)
    machine.action(Action.BACK, 3.0)
    assert machine.state.name == "attract"
    assert machine.cabinet.credits.credits.game is None
    assert machine.cabinet.credits.store.open_game() is None


def test_a_notice_said_again_stays_on_longer_instead_of_twice(songs):
    machine = cabinet_machine([])
    for now_s in (1.0, 2.0, 3.0):
        machine.action(Action.START, now_s)
    assert machine.view(3.5)["notices"] == ["no song can be played: call the operator"]
    assert machine.view(6.5)["notices"] == ["no song can be played: call the operator"]
    machine.cabinet.say("", 7.0)  # nothing to say (a coin in home mode): no empty line
    assert machine.view(7.0)["notices"] == [] and "" not in machine.cabinet.messages


class LongNeonShuffle(Purse):
    """Neon Shuffle (66.6 s) is a long song: two stages; the others one."""

    def stage_cost(self, length_s):
        return 2 if length_s > 66.0 else 1

    def can_play(self, length_s):
        return self.stages_left >= self.stage_cost(length_s)


def test_the_wheel_timing_out_on_a_song_too_long_takes_one_that_fits_without_a_word(songs):
    machine = a_game_started(songs, LongNeonShuffle())
    machine.cabinet.credits.stages_left = 1
    machine.action(Action.RIGHT, 5.5)
    assert machine.view(5.5)["songs"][machine.view(5.5)["index"]]["id"] == "neon-shuffle"
    entered = machine.transitions[-1].t_s
    run(machine, entered + SELECT_TIMEOUT_S + 0.1)
    assert machine.state.name == "play" and machine.cabinet.song.id == "first-steps"
    assert machine.view(entered + SELECT_TIMEOUT_S + 0.2)["notices"] == []
