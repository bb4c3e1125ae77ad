"""The cabinet's sound: the music (whose position is the game's clock), the wheel's previews
and the sound bites, driven by the frames the display shows.

An output layer: it reads the game (views, songs, settings) and changes nothing in it; nothing
in the game imports it. Start with :func:`open_mixer` (never raises: without a sound device it
gives a silent mixer that says why) and an :class:`AudioDirector` updated once per frame.
"""

from clonemotion.audio.director import AudioDirector, doctor_lines
from clonemotion.audio.mixer import Mixer, open_mixer
from clonemotion.audio.music import MusicPlayer
from clonemotion.audio.sounds import SOUND_NAMES, SoundBank, synthesise
from clonemotion.audio.stretch import time_stretch

__all__ = ["SOUND_NAMES", "AudioDirector", "Mixer", "MusicPlayer", "SoundBank",
           "doctor_lines", "open_mixer", "synthesise", "time_stretch"]
