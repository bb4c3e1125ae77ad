"""Sound that really plays: the game's audio through SDL's ``disk`` driver, read back.

SDL's disk driver (SDL2 ``src/audio/disk/SDL_diskaudio.c``) writes every buffer the mixer
produces to ``SDL_DISKAUDIOFILE``, raw, in the device's format (here the mixer's: signed 16-bit
little-endian, stereo, 44.1 kHz), and waits a buffer's duration between buffers, so it runs in
real time: these tests play about two seconds of audio, in a subprocess (the driver is chosen
when SDL's audio starts, and pygame.mixer is process-wide).

What they protect: the music the director starts is what comes out (it correlates with the
decoded OGG), and a judgement sound started when the mixer's position (the game's clock) says
0.6 s is heard at 0.6 s of that music — within one mixer buffer and a few ms, because a sound
starts at the next buffer the mixer takes and the position is the count of buffers taken plus
the milliseconds since the last one.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.signal
import soundfile

from clonemotion.audio.sounds import synthesise

ROOT = Path(__file__).resolve().parents[1]
SONG = ROOT / "songs" / "first-steps"
FROM_S = 15.0  # the song's preview start: the whole band plays there
SOUND_AT_S = 0.6  # the mixer position at which the judgement is shown
CAPTURE_S = 1.2
BUFFER = 1024
RATE = 44100
SLACK_S = 0.008  # beyond the one buffer: the host's polling and a loaded machine's lateness

# Run in the subprocess: the director plays the song's music (a dance whose stretch starts at
# FROM_S) and, when the clock it gives reaches SOUND_AT_S, a frame with the key's flashes.
CAPTURE = r"""
import json, sys, time
import numpy as np
from clonemotion.audio import AudioDirector, open_mixer
from clonemotion.config import Config, defaults
from clonemotion.render.view import DanceView, FlashMark, FrameView

song_folder, from_s, sound_at_s, capture_s, buffer = sys.argv[1:6]
from_s, sound_at_s, capture_s = float(from_s), float(sound_at_s), float(capture_s)
config = Config({**dict(defaults().items()), "audio.buffer_samples": int(buffer)}, None)
mixer = open_mixer(config)
assert mixer.available, mixer.problem
director = AudioDirector(mixer, {"first-steps": song_folder + "/music.ogg"}, config)
director.sounds.prepare()
figure = np.zeros((22, 3), np.float32)

def view(now_s, music_t_s, flashes=()):
    dance = DanceView("first-steps", "First Steps", "CloneMotion", music_t_s, from_s,
                      from_s + 30.0, 1.0, figure, None, None, (), tuple(flashes), (True,) * 5,
                      0.0, 0, True)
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


def _capture(tmp_path: Path) -> tuple[np.ndarray, dict]:
    raw = tmp_path / "mixed.raw"
    env = {**os.environ, "SDL_AUDIODRIVER": "disk", "SDL_DISKAUDIOFILE": str(raw),
           "PYGAME_HIDE_SUPPORT_PROMPT": "1"}
    env.pop("SDL_DISKAUDIODELAY", None)  # the driver's own: one buffer's duration
    done = subprocess.run([sys.executable, "-c", CAPTURE, str(SONG), str(FROM_S),
                           str(SOUND_AT_S), str(CAPTURE_S), str(BUFFER)], env=env, cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.strip().splitlines()[-1])
    samples = np.fromfile(raw, dtype="<i2").reshape(-1, 2).astype(np.float64) / 32768.0
    return samples, result


def _lag(signal: np.ndarray, pattern: np.ndarray) -> tuple[int, float]:
    """Where ``pattern`` lies in ``signal`` (sample index) and the normalised correlation."""
    correlation = scipy.signal.correlate(signal, pattern, mode="valid", method="fft")
    lag = int(np.argmax(correlation))
    window = signal[lag:lag + len(pattern)]
    score = float(np.dot(window, pattern) /
                  (np.linalg.norm(window) * np.linalg.norm(pattern) + 1e-12))
    return lag, score


@pytest.mark.skipif(not (SONG / "music.ogg").is_file(), reason="the bundled song is absent")
def test_the_music_and_a_judgement_sound_are_heard_at_the_clock_s_time(tmp_path):
    captured, result = _capture(tmp_path)
    assert result["status"] == []
    assert result["judged_at_s"] is not None
    assert len(captured) >= int((CAPTURE_S - 0.1) * RATE)
    mono = captured.mean(axis=1)

    music, rate = soundfile.read(SONG / "music.ogg", dtype="float64")
    assert rate == RATE
    reference = music[int(FROM_S * RATE):, :].mean(axis=1)

    # the music: its first half second found in the capture, starting with a buffer the
    # mixer took (the capture begins when the device opens, the music some buffers later)
    start, score = _lag(mono, reference[:RATE // 2])
    assert score > 0.99, f"the capture does not hold the music (correlation {score:.3f})"
    assert start % BUFFER == 0

    # take the music out (gain fitted before the judgement) and find the judgement sound
    before = int(0.5 * RATE)
    heard = mono[start:start + before]
    gain = float(np.dot(heard, reference[:before]) / np.dot(reference[:before],
                                                               reference[:before]))
    assert 0.7 < gain < 0.85  # the music volume, 0.8 (SDL_mixer's 128 steps)
    length = min(len(mono) - start, len(reference))
    rest = mono[start:start + length] - gain * reference[:length]
    sound = synthesise("judge_perfect").mean(axis=1)
    onset, score = _lag(rest, sound[:int(0.25 * RATE)])
    assert score > 0.95, f"no Perfect sound after the music is taken out ({score:.3f})"
    onset_s = onset / RATE
    judged_at_s = result["judged_at_s"]
    buffer_s = BUFFER / RATE
    assert judged_at_s - buffer_s - SLACK_S <= onset_s <= judged_at_s + SLACK_S, (
        f"the judgement shown at {judged_at_s:.4f} s of music is heard at {onset_s:.4f} s")
    # one sound for the key, the best of its marks (Perfect, not Perfect and Good), at the
    # effects volume (0.6), and nothing before it
    assert np.abs(rest[:onset - BUFFER]).max() < 0.01
    heard = rest[onset:onset + len(sound)]
    level = float(np.dot(heard, sound[:len(heard)]) / np.dot(sound[:len(heard)],
                                                            sound[:len(heard)]))
    assert 0.55 < level < 0.65
    assert np.abs(heard - level * sound[:len(heard)]).max() < 0.01
