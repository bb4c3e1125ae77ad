"""Song packages made on the fly for the song tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import soundfile

from clonemotion.motion import write_bvh
from tests.test_rigs import dancing

SONG_TOML = """\
title = "Test Song"
artist = "The Testers"
bpm = 120.0
offset_s = 0.5
difficulty = 3
music = "music.wav"
motion = "motion.bvh"
preview_start_s = 1.0
preview_length_s = 2.0

[credits]
music = "made in the test"
choreography = "made in the test"

[licence]
music = "CC0-1.0"
choreography = "CC0-1.0"

[motion_options]
unit = "cm"

[[labels]]
name = "wave"
start_s = 1.0
end_s = 2.0
"""


def make_song(folder: Path, song_id: str = "test-song", toml: str = SONG_TOML,
              music_s: float = 5.0) -> Path:
    """A valid song: 3 s of dance at 30 fps starting 0.5 s into ``music_s`` of music."""
    song = folder / song_id
    song.mkdir(parents=True)
    (song / "song.toml").write_text(toml)
    write_bvh(song / "motion.bvh", dancing(frames=91))
    rate = 8000
    t_s = np.arange(int(music_s * rate)) / rate
    soundfile.write(song / "music.wav", 0.2 * np.sin(2 * np.pi * 440 * t_s), rate)
    return song
