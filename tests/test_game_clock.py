"""The live clock (clonemotion.game.clock) on explicit timelines: a mixer that reports its
position in buffer steps, stalls and jumps, polled by host frames at given host times. No test
sleeps or reads a clock: every time is in the tables.

A timeline is a table of knots: host time → where the audio truly is; the truth between knots is
linear (np.interp), and the mixer reports it rounded down to its buffer, as a mixer counting
whole buffers does.
"""

from __future__ import annotations

import numpy as np
import pytest

from clonemotion.config import defaults
from clonemotion.game import Session
from clonemotion.game.clock import FixedStepper, MusicClock, music_time
from clonemotion.tracking.frame import MarkerFrame
from clonemotion.tracking.synthetic import perform
from tests.evaluate_players import setup

CONVERGED_S = 0.005  # the bound the smoothed position keeps to, half a second after a start


def host_frames(duration_s: float, host_hz: float = 60.0, jitter_s: float = 0.0,
                seed: int = 0) -> np.ndarray:
    """Host frame times from 0 to ``duration_s``, each off its beat by up to ``jitter_s``."""
    beats = np.arange(0.0, duration_s, 1.0 / host_hz)
    rng = np.random.default_rng(seed)
    return np.sort(np.clip(beats + rng.uniform(-jitter_s, jitter_s, len(beats)), 0.0, None))


def truth_at(host_s: np.ndarray, knots: list[tuple[float, float]]) -> np.ndarray:
    """Where the audio truly is at each host time, from (host s, audio s) knots."""
    hosts, audios = zip(*knots)
    return np.interp(host_s, hosts, audios)


def stepped(audio_s: np.ndarray, buffer_s: float) -> np.ndarray:
    """The mixer's report: the audio position counted in whole buffers."""
    return buffer_s * np.floor(audio_s / buffer_s + 1e-9)


def play(clock: MusicClock, reports_s: np.ndarray, host_s: np.ndarray) -> np.ndarray:
    """The clock's smoothed audio position after each host frame."""
    out = []
    for report, host in zip(reports_s, host_s):
        clock.update(float(report), float(host))
        out.append(clock.audio_s)
    return np.array(out)


def assert_smooth(clock: MusicClock, out_s: np.ndarray, host_s: np.ndarray) -> None:
    """Never back, and never faster than the catch-up allows (no jumps)."""
    steps, dt = np.diff(out_s), np.diff(host_s)
    assert (steps >= 0).all(), "the clock went back"
    assert (steps <= (1 + clock.catch_up) * dt + 1e-12).all(), "the clock jumped"


# -- smoothing -------------------------------------------------------------------------------

@pytest.mark.parametrize("buffer_s", [0.0116, 0.0232, 0.0464])  # 512, 1024, 2048 at 44.1 kHz
@pytest.mark.parametrize("host_hz", [60.0, 120.0])
def test_jittery_buffer_steps_converge_within_5ms_after_half_a_second(buffer_s, host_hz):
    # Each buffer is taken up to 2 ms late, host frames are up to 2 ms off their beat, and the
    # sound card's crystal runs 100 ppm fast against the host's: 10 s of play.
    rng = np.random.default_rng(7)
    host = host_frames(10.0, host_hz, jitter_s=0.002, seed=1)
    drift = 1.0 + 1e-4
    taken_at = np.arange(int(11.0 / buffer_s)) * buffer_s / drift
    taken_at += rng.uniform(0.0, 0.002, len(taken_at))
    reports = buffer_s * np.clip(np.searchsorted(taken_at, host, side="right") - 1, 0, None)
    clock = MusicClock()
    out = play(clock, reports, host)
    error = np.abs(out - host * drift)
    assert error[host >= 0.5].max() <= CONVERGED_S
    assert error.max() <= buffer_s + 0.01  # and never far off, even before
    assert_smooth(clock, out, host)
    assert clock.jumps == 0


def test_the_steps_of_the_report_do_not_show_in_the_clock():
    # 46 ms buffers polled at 120 Hz: the report stands still for five or six frames at a time;
    # the clock advances every frame by about the frame's time.
    host = host_frames(3.0, 120.0)
    reports = stepped(host, 0.0464)
    clock = MusicClock()
    out = play(clock, reports, host)
    later = host[1:] >= 0.5
    advance = np.diff(out)[later]
    assert (np.diff(reports)[later] == 0).mean() > 0.7
    assert np.abs(advance - 1 / 120).max() < 0.002


def test_a_stale_report_freezes_the_clock_then_it_catches_up_smoothly():
    # host s  0 ......... 2.0 ==== report held ==== 2.3 ......... 4.0
    # audio   plays on throughout (the mixer's position query went stale for 0.3 s)
    host = host_frames(4.0)
    audio = truth_at(host, [(0.0, 0.0), (4.0, 4.0)])
    reports = stepped(audio, 0.02)
    held = (host >= 2.0) & (host < 2.3)
    reports[held] = reports[np.flatnonzero(held)[0] - 1]
    clock = MusicClock(hold_s=0.1, catch_up=0.5)
    stalls = []
    out = []
    for report, h in zip(reports, host):
        clock.update(report, h)
        out.append(clock.audio_s)
        stalls.append(clock.stalled)
    out, stalls = np.array(out), np.array(stalls)
    assert_smooth(clock, out, host)
    assert clock.jumps == 0
    # It runs on at most hold_s past the held report, then waits: it said it stalled.
    assert out[held].max() <= 2.0 + 0.1 + 1e-9
    assert stalls[held & (host > 2.15)].all() and not stalls[host < 1.9].any()
    # Behind by 0.2 s at 2.3 s, at 1.5 times it is back 0.4 s later.
    error = np.abs(out - audio)
    assert error[host >= 2.3 + 0.4 + 0.1].max() <= CONVERGED_S
    assert error[(host >= 2.3) & (host < 2.5)].min() > 0.05  # caught up, not jumped to


def test_an_underrun_freezes_the_clock_and_it_waits_for_the_music():
    # host s   0 ......... 2.0 ----- silence ----- 2.5 ......... 4.0
    # audio s  0 ......... 2.0       2.0           2.0 ......... 3.5
    knots = [(0.0, 0.0), (2.0, 2.0), (2.5, 2.0), (4.0, 3.5)]
    host = host_frames(4.0)
    audio = truth_at(host, knots)
    clock = MusicClock(hold_s=0.1)
    out = play(clock, stepped(audio, 0.02), host)
    assert_smooth(clock, out, host)
    silent = (host >= 2.0) & (host < 2.5)
    assert out[silent].max() <= 2.0 + 0.1 + 1e-9  # froze a little past where the music stopped
    # The music starts again behind the clock: the clock waits (never goes back) until the
    # music is there, then follows it.
    assert np.abs(out - audio)[host >= 2.5 + 0.1 + 0.3].max() <= CONVERGED_S


def test_reports_jumping_back_never_take_the_clock_back():
    # A single poll reports two buffers back (a stale read), and at 3 s the mixer rewinds
    # itself by a second (nobody asked): the clock holds still until the music is back.
    host = host_frames(6.0)
    audio = truth_at(host, [(0.0, 0.0), (3.0, 3.0), (3.0 + 1e-9, 2.0), (6.0, 5.0)])
    reports = stepped(audio, 0.02)
    glitch = np.flatnonzero(host >= 1.5)[0]
    reports[glitch] -= 0.04
    clock = MusicClock()
    out = play(clock, reports, host)
    assert_smooth(clock, out, host)
    assert np.abs(out - audio)[(host >= 1.0) & (host < 3.0)].max() <= CONVERGED_S
    rewound = (host >= 3.0) & (host < 3.95)
    assert out[rewound].max() <= 3.0 + CONVERGED_S
    assert out[rewound].min() >= out[host < 3.0].max()
    assert np.abs(out - audio)[host >= 4.5].max() <= CONVERGED_S
    assert clock.jumps == 0


@pytest.mark.parametrize(("skip_s", "jumps"), [(0.2, 0), (2.0, 1)])
def test_a_skip_ahead_is_caught_up_smoothly_or_jumped_to_when_far(skip_s, jumps):
    # The mixer loses ``skip_s`` of audio at 2 s: the clock catches up at 1.5 times, or jumps
    # when that would take too long (further than jump_s), and counts the jump.
    host = host_frames(5.0)
    audio = truth_at(host, [(0.0, 0.0), (2.0, 2.0), (2.0 + 1e-9, 2.0 + skip_s),
                            (5.0, 5.0 + skip_s)])
    clock = MusicClock(catch_up=0.5, jump_s=0.5)
    out = play(clock, stepped(audio, 0.02), host)
    assert (np.diff(out) >= 0).all()
    assert clock.jumps == jumps
    if not jumps:
        assert_smooth(clock, out, host)
    caught_up_s = 0.0 if jumps else skip_s / clock.catch_up
    assert np.abs(out - audio)[host >= 2.0 + caught_up_s + 0.3].max() <= CONVERGED_S


def test_a_seek_starts_afresh_at_the_new_position():
    # host s   0 ....... 3.005 seek to 10 s ....... 4.005 seek back to 1 s ....... 5.0
    clock = MusicClock()
    host = host_frames(5.0)
    audio = truth_at(host, [(0, 0), (3.005, 3.005), (3.005 + 1e-9, 10), (4.005, 11),
                            (4.005 + 1e-9, 1), (5, 2)])
    reports = stepped(audio, 0.02)
    seeks = {int(np.flatnonzero(host >= 3.005)[0]), int(np.flatnonzero(host >= 4.005)[0])}
    out = []
    for index, (report, h) in enumerate(zip(reports, host)):
        if index in seeks:  # the host seeked: it says so
            assert clock.seek(audio[index], h) == pytest.approx(audio[index])
        else:
            clock.update(report, h)
        out.append(clock.audio_s)
    out = np.array(out)
    for start_s, end_s in ((0.5, 3.005), (3.005, 4.005), (4.005, 5.0)):
        span = (host >= start_s) & (host < end_s)
        assert np.abs(out - audio)[span].max() <= 0.02  # one buffer and a frame at most
        assert np.abs(out - audio)[span & (host >= start_s + 0.5)].max() <= CONVERGED_S
        assert (np.diff(out[span]) >= 0).all()
    assert clock.jumps == 0


# -- offset and speed -----------------------------------------------------------------------

@pytest.mark.parametrize(("offset_ms", "expected_s"), [
    # offset_ms   the mixer at 10 s   music time judged
    (0.0, 10.0),
    (40.0, 9.96),  # the player hears and sees 40 ms late: they are judged 40 ms earlier
    (-25.0, 10.025),
])
def test_a_positive_offset_judges_an_earlier_music_time(offset_ms, expected_s):
    assert music_time(10.0, offset_ms) == pytest.approx(expected_s)
    host = host_frames(12.0)
    clock = MusicClock(offset_ms)
    for report, h in zip(stepped(host, 0.01), host):
        music = clock.update(report, h)
    assert music - (host[-1] - offset_ms / 1000) == pytest.approx(0.0, abs=CONVERGED_S)
    assert clock.music_t_s == music


def test_half_speed_halves_music_time_progress_from_the_section_start():
    # Practice from 30 s of the song at half speed: the mixer plays the stretched section from
    # its start; 4 s of it are 2 s of music. The 40 ms of latency is 20 ms of music.
    host = host_frames(4.0)
    clock = MusicClock(40.0, speed=0.5, start_s=30.0)
    music = np.array([clock.update(report, h) for report, h in zip(stepped(host, 0.01), host)])
    later = host >= 0.5
    assert np.abs(music - (30.0 + 0.5 * (host - 0.04)))[later].max() <= 0.5 * CONVERGED_S
    progress = np.diff(music)[later[1:]].sum() / np.diff(host)[later[1:]].sum()
    assert progress == pytest.approx(0.5, abs=0.005)


def test_the_offset_comes_from_the_plays_offset_ms_setting():
    config = defaults()
    assert MusicClock.from_config(config).offset_ms == config["plays.offset_ms"] == 0
    clock = MusicClock.from_config({"plays.offset_ms": 35}, speed=0.5, start_s=12.0)
    assert (clock.offset_ms, clock.speed, clock.start_s) == (35.0, 0.5, 12.0)


def test_a_host_clock_going_back_or_a_broken_report_moves_nothing_back():
    clock = MusicClock()
    clock.update(0.0, 0.0)
    clock.update(0.02, 0.02)
    before = clock.audio_s
    assert clock.update(0.02, 0.01) >= before  # host time went back: no time passes
    assert clock.audio_s == before
    clock.update(float("nan"), 0.03)  # no report: runs on as if the report were held
    assert clock.audio_s == pytest.approx(before + 0.01)


@pytest.mark.parametrize("options", [{"speed": 0.0}, {"speed": float("nan")},
                                     {"offset_ms": float("inf")}, {"hold_s": -1.0},
                                     {"catch_up": 0.0}, {"min_gain": 0.0}, {"min_gain": 2.0}])
def test_a_clock_that_could_not_work_is_refused(options):
    with pytest.raises(ValueError):
        MusicClock(**options)


# -- fixed steps -----------------------------------------------------------------------------

def test_fixed_steps_follow_the_music_with_bounded_catch_up():
    # 100 Hz steps (10 ms), at most 3 per host frame.
    #   music s   steps reached   run        dropped
    table = [
        (-0.005, 0, [], 0),  # before the first step
        (0.000, 1, [0], 0),
        (0.016, 2, [1], 0),
        (0.016, 2, [], 0),  # the same time again: nothing twice
        (0.019, 2, [], 0),
        (0.040, 5, [2, 3, 4], 0),
        (0.100, 11, [8, 9, 10], 3),  # a hitch: 5, 6 and 7 are dropped, the latest are run
        (0.090, 10, [], 0),  # the music time went back: nothing
        (0.110, 12, [11], 0),
    ]
    stepper = FixedStepper(100.0, 3)
    for music_s, reached, run, dropped in table:
        steps = stepper.advance(music_s)
        assert stepper.reached(music_s) == reached
        assert list(steps.indices) == run and steps.dropped == dropped, music_s
        assert steps.times_s == tuple(stepper.time_of(k) for k in run)
    assert (stepper.run, stepper.dropped, stepper.next_step) == (9, 3, 12)


def test_a_step_time_exactly_reached_is_run():
    stepper = FixedStepper(120.0, 4, start_s=2.5)
    assert stepper.advance(stepper.time_of(0)).times_s == (2.5,)
    assert list(stepper.advance(stepper.time_of(3)).indices) == [1, 2, 3]
    assert stepper.advance(float("nan")).times_s == ()


def test_every_step_is_run_once_or_dropped_once_and_counted():
    rng = np.random.default_rng(3)
    # Host frames of every length, hitches of up to half a second among them.
    music = np.cumsum(np.where(rng.random(3000) < 0.02, rng.uniform(0.1, 0.5, 3000),
                               rng.uniform(0.0, 0.03, 3000)))
    stepper = FixedStepper(120.0, 6, start_s=0.3)
    ran, dropped = [], 0
    for t in music:
        steps = stepper.advance(float(t))
        assert len(steps.times_s) <= 6
        assert all(s <= t + 1e-12 for s in steps.times_s)
        assert list(steps.indices) == list(range(len(ran) + dropped + steps.dropped,
                                                 len(ran) + dropped + steps.dropped
                                                 + len(steps.times_s)))
        ran += steps.indices
        dropped += steps.dropped
    assert len(set(ran)) == len(ran) and ran == sorted(ran)  # none twice, in order
    assert len(ran) + dropped == stepper.reached(float(music[-1]))  # none lost uncounted
    assert (stepper.run, stepper.dropped) == (len(ran), dropped) and dropped > 0


def test_the_clock_and_the_stepper_give_the_session_rising_times_through_a_hitch():
    # A 60 Hz host driving 120 Hz steps with at most 4 per frame; the host hangs for 0.2 s at
    # 1 s. Every step time run is later than the last (the Session drops any that is not), and
    # the steps lost in the hitch are counted.
    host = host_frames(3.0)
    host = host[(host < 1.0) | (host >= 1.2)]
    clock = MusicClock()
    stepper = FixedStepper(120.0, 4)
    times = []
    for report, h in zip(stepped(host, 0.02), host):
        times += stepper.advance(clock.update(report, h)).times_s
    assert (np.diff(times) > 0).all()
    assert stepper.dropped == pytest.approx(0.2 * 120 - 4, abs=3)
    assert len(times) + stepper.dropped == stepper.next_step


@pytest.mark.parametrize(("rate_hz", "steps"), [(0.0, 3), (float("inf"), 3), (120.0, 0),
                                                (120.0, 2.5)])
def test_a_stepper_that_could_not_work_is_refused(rate_hz, steps):
    with pytest.raises(ValueError):
        FixedStepper(rate_hz, steps)


# -- the live loop ---------------------------------------------------------------------------

@pytest.mark.parametrize(("offset_ms", "judged_late_s"), [(60.0, 0.0), (0.0, 0.06),
                                                          (-60.0, 0.12)])
def test_the_offset_takes_the_latency_off_what_the_session_judges(offset_ms, judged_late_s):
    # A player who dances exactly to what they hear, and hears the mixer 60 ms late. The live
    # loop: each 120 Hz host frame asks the clock for music time, the stepper for the steps it
    # reached, and feeds the Session the tracker's frame of that moment at each step's time.
    # With the latency set as offset_ms the Session judges them on time; with none, 60 ms
    # late; with the wrong sign, 120 ms late.
    s = setup("first-steps")
    latency_s, end_s = 0.06, 20.0
    host = host_frames(end_s + 0.5, 120.0, jitter_s=0.002, seed=2)
    audio = host  # the mixer plays from host time 0
    markers, visible = perform(s.motion, audio - s.song.offset_s, delay_s=latency_s)
    reports = stepped(audio, 0.0232)
    clock = MusicClock(offset_ms)
    stepper = FixedStepper(120.0, 4, start_s=clock.update(reports[0], host[0]))
    session = Session(s.chart, end_s=end_s)
    for k, (report, h) in enumerate(zip(reports, host)):
        for t_s in stepper.advance(clock.update(report, h)).times_s:
            session.feed(MarkerFrame(t_s, markers[k], visible[k]))
    result = session.finish()
    assert session.late_frames == 0 and stepper.dropped == 0
    offsets = [flash.offset_s for flash in result.flashes if flash.tier.title != "Unseen"]
    assert len(offsets) >= 20
    # A step's frame is the host frame's, taken up to one step after the step's time: the
    # player looks a few ms early, well inside the bound.
    assert np.median(offsets) == pytest.approx(judged_late_s, abs=0.01)
