"""The sound (:mod:`clonemotion.audio`): the practice time-stretch, the clock against what is
really output, and the director's work per frame.

Data: the bundled song First Steps' ``music.ogg`` (no corpus needed).

Figures:

- ``audio_stretch_10s_half_speed`` (ms): :func:`~clonemotion.audio.stretch.time_stretch` of
  10 s of the music (stereo, 44.1 kHz) at half speed, the best of three after a warm-up; it
  runs in the background during a practice step's 2 s lead-in, so the goal is well under
  2000 ms for a practice section (they are 5-15 s). ``audio_stretch_speed_vs_real_time`` (x):
  10 s over that time.
- ``audio_clock_to_sound_mean_ms`` and ``audio_clock_to_sound_worst_ms`` (ms): in SDL's
  disk-driver capture (:mod:`clonemotion.audio.capture`), where a judgement sound started when
  the music's clock read ``t`` really begins, minus ``t``, for four ``t`` spread over one
  buffer (0.6 s plus 0, 1/4, 1/2, 3/4 of a 1024-sample buffer). The clock is the start of the
  buffer going out plus the milliseconds since, and a sound starts with the next buffer the
  mixer takes, so this lies between 0 and one buffer (23.2 ms), half a buffer on average: the
  most a sound bite lags the picture; the device's own output latency comes on top (the
  ``plays.offset_ms`` setting). Real time: 1.2 s of audio each.
- ``audio_director_update_us`` (µs): the median of :meth:`~clonemotion.audio.AudioDirector.
  update` over 2000 frames of a play with a key posture's flashes every half second (the
  mixer calls recorded, not made): the director's own share of a display frame.
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import numpy as np

from benchmarks.common import Figure, best_time_s
from clonemotion.audio import AudioDirector, time_stretch
from clonemotion.audio.capture import capture_play, hear
from clonemotion.audio.mixer import Mixer
from clonemotion.config import defaults
from clonemotion.render.view import DanceView, FlashMark, FrameView

MUSIC = Path(__file__).resolve().parents[1] / "songs" / "first-steps" / "music.ogg"


class _Calls:
    """Stands in for the player and the sound bank: takes their calls, does nothing."""

    failed = None
    on_system_clock = False

    def __getattr__(self, name):
        return lambda *args, **options: 0.0


def _director_update_us() -> float:
    calls = _Calls()
    director = AudioDirector(Mixer(True, None, 1024, 0.8, 0.6), {"song": MUSIC}, defaults(),
                             player=calls, sounds=calls)
    figure = np.zeros((22, 3), np.float32)
    times = []
    for k in range(2000):
        now = k / 60.0
        age = now % 0.5
        flashes = tuple(FlashMark(marker, figure[0], (1.0, 1.0, 1.0), "Good", "Good", age)
                        for marker in ("head", "left_hand", "right_hand"))
        dance = DanceView("song", "Song", "", now, 0.0, 60.0, 1.0, figure, None, None, (),
                          flashes, (True,) * 5, 0.0, 0, True)
        view = FrameView("play", now, {"state": "play", "credits": "CREDITS 1"}, dance, None,
                         None, ())
        began = time.perf_counter_ns()
        director.update(view, now)
        director.clock_position_s(now)
        times.append((time.perf_counter_ns() - began) / 1000.0)
    return statistics.median(times)


def run(corpus: Path | None = None) -> list[Figure]:
    if not MUSIC.is_file():
        return []
    import soundfile

    music, rate = soundfile.read(str(MUSIC), dtype="float32", always_2d=True)
    section = music[15 * rate:25 * rate]
    stretch_s = best_time_s(lambda: time_stretch(section, 0.5, rate), repeats=3)
    figures = [Figure("audio_stretch_10s_half_speed", 1000.0 * stretch_s, "ms"),
               Figure("audio_stretch_speed_vs_real_time", 10.0 / stretch_s, "x")]
    delays_ms = []
    for quarter in range(4):
        capture = capture_play(MUSIC, 15.0, 0.6 + quarter * 256 / 44100, 1.2, 1024)
        heard = hear(capture, MUSIC, 15.0)
        delays_ms.append(1000.0 * (heard.sound_onset_s - capture.judged_at_s))
    figures += [Figure("audio_clock_to_sound_mean_ms", statistics.mean(delays_ms), "ms"),
                Figure("audio_clock_to_sound_worst_ms", max(delays_ms), "ms")]
    figures.append(Figure("audio_director_update_us", _director_update_us(), "us"))
    return figures


if __name__ == "__main__":
    for line in run():
        print(line.line())
