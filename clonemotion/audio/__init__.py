"""The cabinet's sound: the music (whose position is the game's clock), the wheel's previews
and the sound bites, driven by the frames the display shows.

An output layer: it reads the game (views, songs, settings) and changes nothing in it; nothing
in the game imports it. Start with :func:`open_mixer` (never raises: without a sound device it
gives a silent mixer that says why) and an :class:`AudioDirector` updated once per frame.
``clonemotion doctor`` needs only :func:`doctor_lines`: the names load their modules when first
used, so it does not pay for scipy's signal processing (seconds to import on a cold start).
"""

from __future__ import annotations

import importlib
from typing import Any

_WHERE = {
    "AudioDirector": "director", "Mixer": "mixer", "open_mixer": "mixer",
    "doctor_lines": "mixer", "MusicPlayer": "music", "SoundBank": "sounds",
    "SOUND_NAMES": "sounds", "synthesise": "sounds", "time_stretch": "stretch",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"clonemotion.audio.{_WHERE[name]}"), name)
