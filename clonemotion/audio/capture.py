"""Listening to what the game really outputs: its sound through SDL's ``disk`` driver, read back.

SDL2's disk driver (``src/audio/disk/SDL_diskaudio.c``) writes every buffer the mixer produces
to the file ``SDL_DISKAUDIOFILE`` names, raw, in the device's format — here the mixer's, signed
16-bit little-endian stereo at 44.1 kHz — and between buffers waits a buffer's duration
(``SDL_DISKAUDIODELAY`` unset), so it runs in real time. The driver is chosen when SDL's audio
starts and pygame.mixer is the process's, so :func:`capture_play` runs the game's own code (an
:class:`~clonemotion.audio.AudioDirector` given the frames of a play) in a subprocess:

the music of a dance whose stretch starts at ``from_s``, and, once the clock the director gives
reaches ``sound_at_s``, a frame with a key posture's flashes (a Perfect and a Good: one sound,
the Perfect, must be heard). :func:`hear` then finds the music in the capture (correlation with
the file decoded by libsndfile), takes it out, and finds the judgement sound. The tests and the
audio benchmark use both.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.signal

from clonemotion.audio.mixer import RATE_HZ
from clonemotion.audio.sounds import synthesise
from clonemotion.errors import AudioError

_SCRIPT = r"""
import json, sys, time
import numpy as np
from clonemotion.audio import AudioDirector, open_mixer
from clonemotion.config import Config, defaults
from clonemotion.render.view import DanceView, FlashMark, FrameView

music_file, from_s, sound_at_s, capture_s, buffer = sys.argv[1:6]
from_s, sound_at_s, capture_s = float(from_s), float(sound_at_s), float(capture_s)
config = Config({**dict(defaults().items()), "audio.buffer_samples": int(buffer)}, None)
mixer = open_mixer(config)
if not mixer.available:
    sys.exit(mixer.problem)
director = AudioDirector(mixer, {"song": music_file}, config)
director.sounds.prepare()
figure = np.zeros((22, 3), np.float32)

def view(now_s, music_t_s, flashes=()):
    dance = DanceView("song", "Song", "CloneMotion", music_t_s, from_s, from_s + 60.0, 1.0,
                      figure, None, None, (), tuple(flashes), (True,) * 5, 0.0, 0, True)
    return FrameView("play", now_s, {"state": "play", "credits": ""}, dance, None, None, ())

start = time.perf_counter()
director.update(view(0.0, from_s), 0.0)
judged_at = None
while True:
    now = time.perf_counter() - start
    position = director.clock_position_s(now)
    if position >= capture_s:
        break
    flashes = ()
    if position >= sound_at_s:
        if judged_at is None:
            judged_at = position
        age = position - judged_at
        flashes = [FlashMark("left_hand", figure[0], (1, 1, 0), "Perfect", "Perfect", age),
                   FlashMark("right_hand", figure[0], (0, 1, 0), "Good", "Good", age)]
    director.update(view(now, from_s + position, flashes), now)
    time.sleep(0.001)
status = list(director.status())
mixer.close()  # SDL closes the file: all of it is written
print(json.dumps({"judged_at_s": judged_at, "status": status}))
"""


@dataclass(frozen=True)
class Capture:
    """What the device was given: ``samples`` ``(n, 2)`` in ``[-1, 1]``, from the moment it
    opened; ``judged_at_s`` the clock's position when the judgement was shown; the director's
    ``status`` lines at the end."""

    samples: np.ndarray
    judged_at_s: float
    status: tuple[str, ...]
    buffer_samples: int


def capture_play(music_file: str | Path, from_s: float, sound_at_s: float, capture_s: float,
                 buffer_samples: int = 1024) -> Capture:
    """Play ``capture_s`` seconds of ``music_file`` from ``from_s`` with a judgement at
    ``sound_at_s`` through SDL's disk driver (in real time, in a subprocess)."""
    with tempfile.TemporaryDirectory(prefix="clonemotion-capture-") as folder:
        raw = Path(folder) / "mixed.raw"
        env = {**os.environ, "SDL_AUDIODRIVER": "disk", "SDL_DISKAUDIOFILE": str(raw),
               "PYGAME_HIDE_SUPPORT_PROMPT": "1"}
        env.pop("SDL_DISKAUDIODELAY", None)  # the driver's own: one buffer's duration
        done = subprocess.run([sys.executable, "-c", _SCRIPT, str(music_file), str(from_s),
                               str(sound_at_s), str(capture_s), str(buffer_samples)],
                              env=env, capture_output=True, text=True, timeout=60)
        if done.returncode != 0:
            raise AudioError(f"the disk-driver capture failed: {done.stderr.strip()}")
        result = json.loads(done.stdout.strip().splitlines()[-1])
        samples = np.fromfile(raw, dtype="<i2").reshape(-1, 2).astype(np.float64) / 32768.0
    return Capture(samples, float(result["judged_at_s"]), tuple(result["status"]),
                   int(buffer_samples))


def locate(signal: np.ndarray, pattern: np.ndarray) -> tuple[int, float]:
    """Where ``pattern`` lies in ``signal`` (its first sample's index) and the normalised
    correlation there (1: the same, up to a gain)."""
    correlation = scipy.signal.correlate(signal, pattern, mode="valid", method="fft")
    lag = int(np.argmax(correlation))
    window = signal[lag:lag + len(pattern)]
    score = float(np.dot(window, pattern) /
                  (np.linalg.norm(window) * np.linalg.norm(pattern) + 1e-12))
    return lag, score


@dataclass(frozen=True)
class Heard:
    """What :func:`hear` found. Sample indices count from the music's first sample."""

    music_start: int  # where the music begins in the capture
    music_correlation: float
    music_gain: float  # the music volume the mixer applied
    sound_onset_s: float  # where the judgement sound begins, seconds of music
    sound_correlation: float
    sound_gain: float  # the effects volume the mixer applied
    before_sound: float  # the largest sample left before the sound, the music taken out
    left_over: float  # the largest sample left with the music and the sound taken out


def hear(capture: Capture, music_file: str | Path, from_s: float,
         sound_name: str = "judge_perfect", fit_s: float = 0.5) -> Heard:
    """Find the music (its first ``fit_s`` seconds fit its gain) and the sound in a capture."""
    import soundfile

    mono = capture.samples.mean(axis=1)
    music, rate = soundfile.read(str(music_file), dtype="float64", always_2d=True)
    if rate != RATE_HZ:
        raise AudioError(f"{music_file}: {rate} Hz; the capture compares 44.1 kHz music")
    reference = music[int(round(from_s * rate)):].mean(axis=1)
    fit = int(fit_s * rate)
    start, music_score = locate(mono, reference[:fit])
    heard = mono[start:start + fit]
    gain = float(np.dot(heard, reference[:fit]) / np.dot(reference[:fit], reference[:fit]))
    length = min(len(mono) - start, len(reference))
    rest = mono[start:start + length] - gain * reference[:length]
    sound = synthesise(sound_name, rate).mean(axis=1)
    onset, sound_score = locate(rest, sound[:min(len(sound), len(rest) // 2)])
    part = rest[onset:onset + len(sound)]
    level = float(np.dot(part, sound[:len(part)]) / np.dot(sound[:len(part)], sound[:len(part)]))
    quiet_until = max(0, onset - capture.buffer_samples)
    before = float(np.abs(rest[:quiet_until]).max()) if quiet_until else 0.0
    left = float(np.abs(part - level * sound[:len(part)]).max())
    return Heard(start, music_score, gain, onset / rate, sound_score, level, before, left)
