"""The music: one song at a time through ``pygame.mixer.music``, its position the game's clock.

**Position** (:meth:`MusicPlayer.position_s`): seconds of output played since :meth:`play`,
counted from ``from_s`` and in the time-stretched section's own seconds at a speed other than
1: the *audio position* of :mod:`clonemotion.game.clock` (music time is then
``from_s + speed * position``, less the latency offset). It comes from
``pygame.mixer.music.get_pos``: pygame counts the bytes SDL_mixer has mixed for the device (a
post-mix callback, once per mixer buffer) and adds the milliseconds of ``SDL_GetTicks`` since
the last buffer. That count includes the buffer just mixed, which the device only starts to
play then: so the position is ``get_pos`` less one buffer (never below 0), the start of the
buffer going out — what is heard now, but for the device's own latency (the
``plays.offset_ms`` setting). It is in whole milliseconds, steps when the device takes a buffer
(23 ms at 1024 samples) and runs on smoothly in between, and it starts from 0 without a jump
(the raw count leaps a whole buffer at the first one). That is exact enough: the tests check
against SDL's disk capture that a sound started at a position is heard from there to one
buffer later (it starts with the next buffer the mixer takes). The alternative, a ``Channel``
playing the decoded song, has no position in pygame at all (only ``get_busy``); counting its
samples would mean queueing chunks and noting each one taken, which steps by a chunk (50 ms
or more, or gaps when a frame is late): coarser, and fragile.

**Time-stretch**: at ``speed`` other than 1 (practice) the section alone is decoded (libsndfile,
resampled to the mixer's rate if the file's differs), stretched by
:func:`clonemotion.audio.stretch.time_stretch` (same pitch, ``1 / speed`` as long) and played as
an in-memory WAV through the same music stream, so its position is counted the same way.
Stretching takes a second or two for a long section: :meth:`MusicPlayer.prepare` does it in a
background thread during the lead-in.

**Without sound** (a silent mixer, a file that does not play, or a failure mid-song: an
exception from pygame, the device gone, the stream stopping before its end) the player marks
itself ``failed`` with a message and from then on :meth:`~MusicPlayer.position_s` is the
*system-clock continuation*: the last position read plus the host time passed since, so the
song goes on to its end without a jump. Host times (``now_s``) are arguments: nothing here
reads a clock.
"""

from __future__ import annotations

import io
import math
import wave
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

import numpy as np
import scipy.signal

from clonemotion.audio.mixer import SYSTEM_CLOCK, Mixer
from clonemotion.audio.sounds import to_int16
from clonemotion.audio.stretch import MAX_SPEED, MIN_SPEED, time_stretch
from clonemotion.errors import AudioError

END_SLACK_S = 0.25  # the stream ending this close to its length is its end, not a failure

_IDLE, _MIXER, _CLOCK, _STOPPED = "idle", "mixer", "clock", "stopped"


def music_length_s(path: str | Path) -> float:
    """How long a music file lasts, from its header (raises :class:`AudioError`)."""
    import soundfile

    try:
        info = soundfile.info(str(path))
    except (OSError, RuntimeError, soundfile.LibsndfileError) as error:
        raise AudioError(f"{path}: the music does not decode ({error}); check the song with "
                         f"`clonemotion songs check`") from None
    return info.frames / info.samplerate


def decode_section(path: str | Path, from_s: float, until_s: float | None, speed: float,
                   rate_hz: int) -> np.ndarray:
    """The music from ``from_s`` to ``until_s`` (the end when None) at the mixer's rate, stereo,
    time-stretched to ``1 / speed``: int16 ``(n, 2)``. Raises :class:`AudioError`.

    Only the section is decoded (libsndfile seeks in the OGG to the sample): a practice section
    of a long song is ready in a few ms, where decoding the whole file takes a third of a
    second."""
    import soundfile

    try:
        with soundfile.SoundFile(str(path)) as music:
            file_rate = music.samplerate
            first = min(music.frames, max(0, int(round(from_s * file_rate))))
            last = music.frames if until_s is None else \
                min(music.frames, int(round(until_s * file_rate)))
            music.seek(first)
            section = music.read(max(0, last - first), dtype="float32", always_2d=True)
    except (OSError, RuntimeError, soundfile.LibsndfileError) as error:
        raise AudioError(f"{path}: the music does not decode ({error}); check the song with "
                         f"`clonemotion songs check`") from None
    if section.shape[1] == 1:
        section = np.repeat(section, 2, axis=1)
    elif section.shape[1] > 2:
        section = section[:, :2]
    if file_rate != rate_hz:
        step = math.gcd(int(file_rate), int(rate_hz))
        section = scipy.signal.resample_poly(section, rate_hz // step, file_rate // step,
                                             axis=0).astype(np.float32)
    return to_int16(time_stretch(section, speed, rate_hz))


def wav_bytes(samples: np.ndarray, rate_hz: int) -> bytes:
    """int16 ``(n, channels)`` samples as a WAV file in memory."""
    buffer = io.BytesIO()
    with wave.open(buffer, "wb") as out:
        out.setnchannels(samples.shape[1])
        out.setsampwidth(2)
        out.setframerate(rate_hz)
        out.writeframes(np.ascontiguousarray(samples, dtype="<i2").tobytes())
    return buffer.getvalue()


def _check_play(from_s: float, speed: float, until_s: float | None) -> None:
    if not (math.isfinite(from_s) and from_s >= 0):
        raise ValueError(f"from_s must be a time >= 0, got {from_s}")
    if not (math.isfinite(speed) and MIN_SPEED <= speed <= MAX_SPEED):
        raise ValueError(f"speed must be between {MIN_SPEED} and {MAX_SPEED}, got {speed}")
    if until_s is not None and not (math.isfinite(until_s) and until_s > from_s):
        raise ValueError(f"until_s must be after from_s ({from_s}), got {until_s}")


class MusicPlayer:
    """Plays one music file at a time; its :meth:`position_s` is the game's audio position.

    ``music`` is pygame's music module (by default ``pygame.mixer.music``); tests may give one
    that fails. See the module docstring for what the position is and what happens without
    sound."""

    def __init__(self, mixer: Mixer, music=None) -> None:
        self.mixer = mixer
        self._music = music
        self.failed: str | None = None  # why the music is not (or no longer) heard
        self.path: Path | None = None
        self.from_s = 0.0
        self.speed = 1.0
        self.length_s = math.inf  # seconds of output the music lasts from from_s
        self._state = _IDLE
        self._last_s = 0.0  # the last position read (or continued)
        self._last_now_s = 0.0  # the host time of that
        self._wav: io.BytesIO | None = None  # the stretched section, alive while it plays
        self._jobs: dict[tuple, Future] = {}
        self._pool: ThreadPoolExecutor | None = None

    # -- what the host and the director call ---------------------------------------------------

    @property
    def playing(self) -> bool:
        """Whether a song is on (heard, or continued on the system clock) and not over."""
        return self._state in (_MIXER, _CLOCK) and self._last_s < self.length_s

    @property
    def on_system_clock(self) -> bool:
        """Whether the position is the system-clock continuation (no sound, or it failed)."""
        return self._state == _CLOCK

    def use(self, mixer: Mixer) -> None:
        """Play through another mixer from the next :meth:`play` (one opened again)."""
        self.mixer = mixer

    def prepare(self, path: str | Path, from_s: float = 0.0, speed: float = 1.0,
                until_s: float | None = None) -> None:
        """Start decoding and stretching a section in the background, for a :meth:`play`
        with the same arguments (nothing to do at speed 1 or without sound)."""
        _check_play(from_s, speed, until_s)
        key = (str(path), float(from_s), float(speed), until_s)
        if speed == 1.0 or not self.mixer.available or key in self._jobs:
            return
        if self._pool is None:
            self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="stretch")
        self._jobs = {key: self._pool.submit(decode_section, path, from_s, until_s, speed,
                                             self.mixer.rate_hz)}

    def play(self, path: str | Path, from_s: float = 0.0, speed: float = 1.0, *,
             now_s: float, until_s: float | None = None, fade_in_ms: int = 0) -> None:
        """Play ``path`` from ``from_s`` (seconds into the file) at ``speed`` (below 1: the
        section to ``until_s`` time-stretched, same pitch), starting at host time ``now_s``.
        Never raises for sound problems: without sound it runs on the system clock."""
        _check_play(from_s, speed, until_s)
        self._stop_stream()
        self.path, self.from_s, self.speed = Path(path), float(from_s), float(speed)
        self.failed = None
        self._last_s, self._last_now_s = 0.0, float(now_s)
        self._state = _CLOCK
        try:
            end_s = music_length_s(path) if until_s is None else float(until_s)
            self.length_s = max(0.0, end_s - self.from_s) / self.speed
        except AudioError as error:
            self.length_s = math.inf if until_s is None else (until_s - from_s) / speed
            self._fail(f"{error}; {SYSTEM_CLOCK}", now_s)
            return
        if not self.mixer.available:
            self.failed = self.mixer.problem
            return
        import pygame

        music = self._music or pygame.mixer.music
        try:
            if self.speed == 1.0:
                music.load(str(path))
                music.play(start=self.from_s, fade_ms=int(fade_in_ms))
            else:
                key = (str(path), self.from_s, self.speed, until_s)
                job = self._jobs.pop(key, None)
                samples = job.result() if job is not None else decode_section(
                    path, self.from_s, until_s, self.speed, self.mixer.rate_hz)
                self.length_s = len(samples) / self.mixer.rate_hz
                self._wav = io.BytesIO(wav_bytes(samples, self.mixer.rate_hz))
                music.load(self._wav, "wav")
                music.play(fade_ms=int(fade_in_ms))
            music.set_volume(self.mixer.music_volume)
        except AudioError as error:
            self._fail(f"{error}; {SYSTEM_CLOCK}", now_s)
            return
        except pygame.error as error:
            self._pygame_failed(error, now_s)
            return
        self._state = _MIXER

    def position_s(self, now_s: float) -> float:
        """Seconds into what is played (see the module docstring) at host time ``now_s``."""
        now_s = float(now_s)
        if self._state in (_IDLE, _STOPPED):
            return self._last_s
        if self._state == _MIXER:
            import pygame

            music = self._music or pygame.mixer.music
            try:
                position_ms = music.get_pos()
            except pygame.error as error:
                self._pygame_failed(error, now_s)
            else:
                if position_ms >= 0:
                    heard_s = max(0.0, position_ms / 1000.0 - self.mixer.buffer_s)
                    self._last_s, self._last_now_s = heard_s, now_s
                    return self._last_s
                if self._last_s + (now_s - self._last_now_s) < self.length_s - END_SLACK_S:
                    self._fail(f"the music stopped at {self._last_s:.1f} s of "
                               f"{self.length_s:.1f} s; {SYSTEM_CLOCK}", now_s)
                else:  # it played to its end: the position runs on for the song's tail
                    self._state = _CLOCK
        self._last_s += max(0.0, now_s - self._last_now_s)
        self._last_now_s = max(now_s, self._last_now_s)
        return self._last_s

    def device_lost(self, message: str, now_s: float) -> None:
        """The host saw the sound device go (pygame's AUDIODEVICEREMOVED): continue on the
        system clock from where the music was, and say so."""
        self.position_s(now_s)
        self.mixer.fail(message)
        if self._state == _MIXER:
            self._fail(message, now_s)

    def stop(self) -> None:
        """Stop the music now; the position stays where it was."""
        if self._state != _IDLE:
            self._stop_stream()
            self._state = _STOPPED

    def fade_out(self, ms: int) -> None:
        """Fade the music out over ``ms`` milliseconds (the player counts it as stopped)."""
        if self._state == _MIXER:
            import pygame

            try:
                (self._music or pygame.mixer.music).fadeout(int(ms))
            except pygame.error:
                pass
        if self._state != _IDLE:
            self._state = _STOPPED

    def close(self) -> None:
        """Stop and let the background thread go."""
        self.stop()
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    # -- inside ------------------------------------------------------------------------------

    def _stop_stream(self) -> None:
        """Halt the stream, fading or not: SDL_mixer's load of the next music would otherwise
        wait for a fade-out to end (Mix_FreeMusic), freezing the frames meanwhile."""
        if self._state in (_MIXER, _STOPPED) and self.mixer.available:
            import pygame

            try:
                (self._music or pygame.mixer.music).stop()
            except pygame.error:
                pass
        self._wav = None

    def _fail(self, message: str, now_s: float) -> None:
        """From now on the position is the system-clock continuation of the last one read."""
        if self._state == _MIXER:
            self._last_s += max(0.0, float(now_s) - self._last_now_s)
            self._last_now_s = max(float(now_s), self._last_now_s)
        self.failed = message
        self._state = _CLOCK

    def _pygame_failed(self, error: Exception, now_s: float) -> None:
        import pygame

        if pygame.mixer.get_init() is None:  # the mixer itself is gone
            message = f"the sound stopped ({error}); {SYSTEM_CLOCK}"
            self.mixer.fail(message)
        else:
            message = f"{self.path}: the music does not play ({error}); {SYSTEM_CLOCK}"
        self._fail(message, now_s)
