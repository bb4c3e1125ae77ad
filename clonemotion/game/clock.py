"""The clock of live play: the music is the master, and the Session advances in fixed steps.

Pure code: nothing here reads a clock or touches the mixer; the host passes every time in.

Times and their names:

- **host time** ``host_now_s``: a monotonic host clock (the window host's
  ``time.perf_counter``), seconds; only differences matter.
- **audio position** ``audio_position_s``: how far the mixer says it has played into the file it
  plays, seconds from that file's start. A mixer counts whole buffers, so its position moves in
  steps of 10-50 ms; it may also stall (a late callback, an underrun) or jump back.
- **music time** ``music_t_s``: the song's time, the one the chart and the Session judge in:

      music_t_s = start_s + speed * (audio_s - offset_ms / 1000)

  where ``audio_s`` is the smoothed audio position. In practice the mixer plays the section,
  time-stretched by ``1 / speed``, from its start: ``start_s`` is the section's start and
  ``speed`` is 0.5 at half speed. A whole song is ``start_s = 0``, ``speed = 1``.

**The offset's sign**: a positive ``offset_ms`` means the player hears and sees the game *late*
by that much (audio output buffers, a TV's picture processing). What the player moves to at any
moment is what the mixer played ``offset_ms`` earlier, so the music time judged is *earlier*
than the mixer's position. The offset is wall-clock time: at half speed, 40 ms of latency is
20 ms of music. (The ``plays.offset_ms`` setting; the sync calibration sets it.)

**Smoothing** (:class:`MusicClock`): the clock keeps the phase of the mixer against the host
clock (audio position minus host time, both running at one second per second). The moment the
reported position changes is the moment the mixer took its next buffer; the host sees it at the
first poll after, so the change is dated halfway back to the previous poll, or back by half the
mixer's step (the smallest change seen) if that is shorter: after a long host frame, the last
buffer was still taken less than a buffer ago. Each such dated
change is one measurement of the phase; they are averaged (a running mean, then an exponential
mean with ``min_gain``, which also follows a sound card's crystal drifting against the host's).
A measurement more than ``hold_s`` off the phase is a discontinuity (a stall that ended, a jump)
and restarts the average from it. A report held for longer than a buffer means the mixer stalled:
the clock runs on at most ``hold_s`` past the held position, then waits.

What the clock returns never goes backwards between seeks and moves without jumps: each update
it advances by the host time since the last one, corrected toward the estimate by at most
``-1`` (a freeze) to ``+catch_up`` times that time. Only an estimate more than ``jump_s`` ahead
(the mixer skipped) is jumped to, and counted in :attr:`MusicClock.jumps`. A seek the host makes
(:meth:`MusicClock.seek`) starts afresh at the new position.

**Stepping** (:class:`FixedStepper`): step ``k`` is at music time ``start_s + k / rate_hz``. Each
host frame, the steps whose time the music has reached are run, in order, each once; when more
are due than ``max_catch_up_steps``, only the latest that many are run and the older ones are
dropped and counted, so a hitch never snowballs and no step is lost without a trace.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

# Step times are compared with music times in step units, with this slack: a music time equal
# to a step's time (computed the same way) reaches that step despite rounding.
_STEP_SLACK = 1e-9


def music_time(audio_s: float, offset_ms: float = 0.0, speed: float = 1.0,
               start_s: float = 0.0) -> float:
    """Music time of an audio position (see the module docstring for the offset's sign)."""
    return start_s + speed * (audio_s - offset_ms / 1000.0)


class MusicClock:
    """The mixer's coarse position, smoothed against the host clock, as music time.

    ``update`` once per host frame with the mixer's position and the host time; it returns the
    music time of that frame. ``hold_s``: how far past a held report the clock runs on before
    it waits (longer than a mixer buffer plus a host frame); ``catch_up``: the most the clock
    speeds up to catch the mixer (0.5: at 1.5 times); ``jump_s``: further behind than this it
    jumps; ``min_gain``: the weight of one new measurement of the phase, once averaged.
    """

    def __init__(self, offset_ms: float = 0.0, speed: float = 1.0, start_s: float = 0.0, *,
                 hold_s: float = 0.1, catch_up: float = 0.5, jump_s: float = 0.5,
                 min_gain: float = 0.05) -> None:
        for name, value in (("offset_ms", offset_ms), ("start_s", start_s)):
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value}")
        for name, value in (("speed", speed), ("hold_s", hold_s), ("catch_up", catch_up),
                            ("jump_s", jump_s)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive, got {value}")
        if not 0 < min_gain <= 1:
            raise ValueError(f"min_gain is a weight above 0 and up to 1, got {min_gain}")
        self.offset_ms = float(offset_ms)
        self.speed = float(speed)
        self.start_s = float(start_s)
        self.hold_s = float(hold_s)
        self.catch_up = float(catch_up)
        self.jump_s = float(jump_s)
        self.min_gain = float(min_gain)
        self.jumps = 0
        self.stalled = False
        self._started = False
        self._audio_s = 0.0  # what the clock says (smoothed audio position)
        self._host_s = 0.0  # host time of the last update
        self._phase_s = 0.0  # estimated audio position minus host time
        self._measured = 0  # phase measurements since the last restart
        self._reported_s = 0.0  # the mixer's last reported position
        self._baseline = True  # whether a change of the report measures the phase
        self._step_s = math.inf  # the smallest step the report was seen to make: its buffer

    @classmethod
    def from_config(cls, config, speed: float = 1.0, start_s: float = 0.0) -> MusicClock:
        """A clock with the ``plays.offset_ms`` setting (:mod:`clonemotion.config`)."""
        return cls(config["plays.offset_ms"], speed=speed, start_s=start_s)

    @property
    def audio_s(self) -> float:
        """The smoothed audio position at the last update (seconds into the mixer's file)."""
        return self._audio_s

    @property
    def music_t_s(self) -> float:
        """The music time at the last update."""
        return music_time(self._audio_s, self.offset_ms, self.speed, self.start_s)

    def seek(self, audio_position_s: float, host_now_s: float) -> float:
        """The host moved the mixer (or started it): start afresh at this position. Returns the
        music time there; the clock may go back here, and only here."""
        self._restart(float(audio_position_s), float(host_now_s))
        self._baseline = False  # the mixer's next report is in its own steps: not a change
        return self.music_t_s

    def _restart(self, audio_s: float, host_s: float) -> None:
        self._started = True
        self._audio_s = self._reported_s = audio_s
        self._host_s = host_s
        self._phase_s = audio_s - host_s
        self._measured = 0
        self.stalled = False

    def update(self, audio_position_s: float, host_now_s: float) -> float:
        """The music time of this host frame, from the mixer's position now."""
        reported = float(audio_position_s)
        if not self._started:
            self._restart(reported if math.isfinite(reported) else 0.0, float(host_now_s))
            return self.music_t_s
        host_s = max(float(host_now_s), self._host_s)  # a host clock going back: no time passed
        dt = host_s - self._host_s
        if math.isfinite(reported) and reported != self._reported_s:
            if self._baseline:
                self._measure(reported, host_s, dt)
            else:
                self._reported_s, self._baseline = reported, True
        target = min(host_s + self._phase_s, self._reported_s + self.hold_s)
        self.stalled = target < host_s + self._phase_s
        natural = self._audio_s + dt
        error = target - natural
        if error > self.jump_s:
            self._audio_s = target
            self.jumps += 1
        else:
            self._audio_s = natural + min(max(error, -dt), self.catch_up * dt)
        self._host_s = host_s
        return self.music_t_s

    def _measure(self, reported: float, host_s: float, since_poll_s: float) -> None:
        """One dated change of the reported position: a measurement of the phase."""
        change = reported - self._reported_s
        if change > 0:
            self._step_s = min(self._step_s, change)
        changed_at = host_s - 0.5 * min(since_poll_s, self._step_s)
        phase = reported - changed_at
        self._reported_s = reported
        if self._measured and abs(phase - self._phase_s) <= self.hold_s:
            self._measured += 1
            self._phase_s += max(1.0 / self._measured, self.min_gain) * (phase - self._phase_s)
        else:  # the first measurement, or a discontinuity: start the average again
            self._phase_s = phase
            self._measured = 1


@dataclass(frozen=True)
class Steps:
    """What one host frame runs: steps ``first .. first + len(times_s) - 1`` at ``times_s``
    (music time, in order), after ``dropped`` older steps that were due and are not run."""

    first: int
    times_s: tuple[float, ...]
    dropped: int

    @property
    def indices(self) -> range:
        return range(self.first, self.first + len(self.times_s))


class FixedStepper:
    """Fixed steps at the tracker rate, following a clock with bounded catch-up.

    Step ``k`` is at ``start_s + k / rate_hz``. :meth:`advance` takes the music time of a host
    frame and returns the steps it reached that were not run yet, at most
    ``max_catch_up_steps`` of them (the latest); the older ones are dropped and counted. Every
    step is run once or dropped once: ``run + dropped`` is always the number of steps reached.
    """

    def __init__(self, rate_hz: float, max_catch_up_steps: int, start_s: float = 0.0) -> None:
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz must be positive, got {rate_hz}")
        if int(max_catch_up_steps) != max_catch_up_steps or max_catch_up_steps < 1:
            raise ValueError(f"max_catch_up_steps must be a whole number of at least 1, got "
                             f"{max_catch_up_steps}")
        if not math.isfinite(start_s):
            raise ValueError(f"start_s must be finite, got {start_s}")
        self.rate_hz = float(rate_hz)
        self.max_catch_up_steps = int(max_catch_up_steps)
        self.start_s = float(start_s)
        self.next_step = 0  # the first step not yet run or dropped
        self.run = 0
        self.dropped = 0

    def time_of(self, step: int) -> float:
        """The music time of step ``step``."""
        return self.start_s + step / self.rate_hz

    def reached(self, music_t_s: float) -> int:
        """How many steps lie at or before ``music_t_s``."""
        if not math.isfinite(music_t_s):
            return 0
        return max(0, math.floor((music_t_s - self.start_s) * self.rate_hz + _STEP_SLACK) + 1)

    def advance(self, music_t_s: float) -> Steps:
        """The steps to run for a host frame at ``music_t_s`` (none when the time went back)."""
        due = self.reached(music_t_s)
        pending = due - self.next_step
        if pending <= 0:
            return Steps(self.next_step, (), 0)
        dropped = max(0, pending - self.max_catch_up_steps)
        first = self.next_step + dropped
        self.next_step = due
        self.run += due - first
        self.dropped += dropped
        return Steps(first, tuple(self.time_of(k) for k in range(first, due)), dropped)


class GameTime:
    """The time the window host gives the state machine (``now_s`` of the screens): host time,
    except while a song's music plays, when it follows the music so that the dance on the
    screen and the judge keep to what the player hears.

    A playing screen's music time is ``start_s + speed * (now_s - zero_s - latency)``
    (``states.Play``), and the music starts at ``now_s = zero_s``; so while the music plays,
    ``now_s = zero_s + audio_s`` (the smoothed position into what the mixer plays). The
    host passes that as ``music_now_s``; between songs (and with no sound) it passes None and
    game time runs on at host speed from where it was. Game time never goes back: a mixer that
    started late holds it until the music catches up. Tracker samples are stamped on the host
    clock; :meth:`game_s` turns a stamp into game time (the offset of the last update).
    """

    def __init__(self) -> None:
        self.offset_s = 0.0  # game time minus host time
        self._now_s = -math.inf

    def update(self, host_s: float, music_now_s: float | None = None) -> float:
        """Game time at host time ``host_s``."""
        if music_now_s is not None and math.isfinite(music_now_s):
            self.offset_s = float(music_now_s) - float(host_s)
        self._now_s = max(self._now_s, float(host_s) + self.offset_s)
        return self._now_s

    def game_s(self, host_stamp_s: float) -> float:
        """A host-clock stamp (a tracker sample's arrival) in game time."""
        return float(host_stamp_s) + self.offset_s
