"""Sound that really plays: the game's audio through SDL's ``disk`` driver, read back
(:mod:`clonemotion.audio.capture`: the director, given the frames of a play, in a subprocess;
the driver writes the mixed output raw, 16-bit stereo 44.1 kHz, in real time, so this plays
1.2 s of audio).

What it protects: the music the director starts is what comes out (it correlates with the
decoded OGG, at the music volume), and a judgement shown when the clock the director gives says
0.605 s is heard from 0.605 s of that music to one mixer buffer later (and a few ms), because a
sound starts with the next buffer the mixer takes and the clock is the start of the buffer
going out plus the milliseconds since — as one sound, the best tier's, at the effects volume.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from clonemotion.audio.capture import capture_play, hear

MUSIC = Path(__file__).resolve().parents[1] / "songs" / "first-steps" / "music.ogg"
FROM_S = 15.0  # the song's preview start: the whole band plays there
# The clock reads 0.605 s 1.1 ms after the mixer took a buffer (27 buffers of 1024 samples
# are 0.6269 s of mixed music, one of them going out): the sound is heard 22 ms on, at the next
# buffer; if that buffer's callback was late (a busy machine), it goes into that very buffer,
# 1.1 ms before. Later in a buffer, a late callback would put it a whole buffer early.
SOUND_AT_S = 0.605
CAPTURE_S = 1.2
BUFFER = 1024
RATE = 44100
SLACK_S = 0.008  # either side: the clock's whole milliseconds and a late audio callback


@pytest.mark.skipif(not MUSIC.is_file(), reason="the bundled song is absent")
def test_the_music_and_a_judgement_sound_are_heard_at_the_clock_s_time():
    capture = capture_play(MUSIC, FROM_S, SOUND_AT_S, CAPTURE_S, BUFFER)
    assert capture.status == ()
    heard = hear(capture, MUSIC, FROM_S)

    assert heard.music_correlation > 0.99, "the capture does not hold the music"
    assert heard.music_start % BUFFER == 0  # the music begins with a buffer the mixer takes
    assert 0.75 < heard.music_gain < 0.85  # the music volume, 0.8 (SDL_mixer's 128 steps)
    assert len(capture.samples) - heard.music_start >= (CAPTURE_S - 0.1) * RATE

    assert heard.sound_correlation > 0.95, "no Perfect sound once the music is taken out"
    assert heard.before_sound < 0.01  # nothing but the music before it
    assert 0.55 < heard.sound_gain < 0.65  # the effects volume, 0.6
    assert heard.left_over < 0.01  # one sound for the key: the Perfect, not the Good too
    buffer_s = BUFFER / RATE
    assert capture.judged_at_s - SLACK_S <= heard.sound_onset_s \
        <= capture.judged_at_s + buffer_s + SLACK_S, (
            f"the judgement shown at {capture.judged_at_s:.4f} s of music is heard at "
            f"{heard.sound_onset_s:.4f} s")
