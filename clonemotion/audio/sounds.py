"""The cabinet's sound bites, synthesised here: judgements, coin, menus, start, attract jingle.

Every sound is original, made by code in this file (numpy, and for the attract jingle the
project's own synthesiser :mod:`clonemotion.songs.synth`), so nothing is shipped whose licence
must be tracked: they are the project's, under its licence. They are made once, when the
:class:`SoundBank` is first asked for them, as pygame Sounds in the mixer's format.

The judgement sounds rise with the judgement, so the ear tells them apart without looking:
Perfect a bright four-note arpeggio, Good two notes, OK one soft note, Miss a low falling
thud. Samples are ``(n, 2)`` float32 in ``[-1, 1]`` at the mixer's rate (44.1 kHz), peaking at
:data:`PEAK`; the effects volume is applied by the mixer.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

import numpy as np
import scipy.signal

from clonemotion.audio.mixer import INTERFACE_CHANNEL, JUDGEMENT_CHANNEL, RATE_HZ, Mixer
from clonemotion.songs.synth import note_frequency
from clonemotion.songs.synth import render as render_recipe

PEAK = 0.8
JUDGEMENTS = ("Perfect", "Good", "OK", "Miss")
"""The judgement tiers that have a sound, best first (an unseen marker makes none)."""
SOUND_NAMES = ("judge_perfect", "judge_good", "judge_ok", "judge_miss", "coin", "menu_move",
               "menu_select", "start", "attract_jingle")


def judgement_sound(tier: str) -> str | None:
    """The sound of a judgement tier's title ("Perfect"), None for tiers without one."""
    return f"judge_{tier.lower()}" if tier in JUDGEMENTS else None


def _time(duration_s: float, rate: int) -> np.ndarray:
    return np.arange(int(round(duration_s * rate))) / rate


def _bell(freq: float, duration_s: float, rate: int, decay_s: float,
          partials: tuple[tuple[float, float], ...] = ((1.0, 1.0), (2.0, 0.3), (3.0, 0.1)),
          attack_s: float = 0.002) -> np.ndarray:
    """A struck tone: harmonics decaying exponentially (higher ones faster)."""
    t = _time(duration_s, rate)
    tone = np.zeros_like(t)
    for ratio, gain in partials:
        tone += gain * np.sin(2 * np.pi * freq * ratio * t) * np.exp(-t * ratio / decay_s)
    return tone * np.minimum(t / attack_s, 1.0)


def _place(parts: list[tuple[float, np.ndarray]], rate: int) -> np.ndarray:
    """Mix mono parts, each starting at its time in seconds."""
    end = max(int(round(start * rate)) + len(part) for start, part in parts)
    mix = np.zeros(end)
    for start, part in parts:
        first = int(round(start * rate))
        mix[first:first + len(part)] += part
    return mix


def _finish(mono: np.ndarray, rate: int) -> np.ndarray:
    """Peak at :data:`PEAK`, a few ms of fade at each end (no click), stereo float32."""
    mono = np.asarray(mono, dtype=np.float64)
    fade_in, fade_out = min(len(mono), int(0.001 * rate)), min(len(mono), int(0.01 * rate))
    mono[:fade_in] *= np.linspace(0.0, 1.0, fade_in, endpoint=False)
    mono[len(mono) - fade_out:] *= np.linspace(1.0, 0.0, fade_out)
    peak = float(np.abs(mono).max())
    mono = mono * (PEAK / peak if peak > 0 else 0.0)
    return np.repeat(mono[:, None], 2, axis=1).astype(np.float32)


def _perfect(rate: int) -> np.ndarray:
    notes = ("C6", "E6", "G6", "C7")
    return _place([(0.045 * k, _bell(note_frequency(n), 0.35, rate, 0.12))
                   for k, n in enumerate(notes)], rate)


def _good(rate: int) -> np.ndarray:
    return _place([(0.0, _bell(note_frequency("E5"), 0.28, rate, 0.1)),
                   (0.06, _bell(note_frequency("A5"), 0.28, rate, 0.1))], rate)


def _ok(rate: int) -> np.ndarray:
    return _bell(note_frequency("A4"), 0.22, rate, 0.07, partials=((1.0, 1.0), (2.0, 0.15)),
                 attack_s=0.006)


def _miss(rate: int) -> np.ndarray:
    t = _time(0.26, rate)
    freq = 147.0 + 80.0 * np.exp(-t / 0.06)  # falls from 227 Hz to a low D
    phase = 2 * np.pi * np.cumsum(freq) / rate
    body = np.tanh(2.0 * np.sin(phase)) * np.exp(-t / 0.08)
    sos = scipy.signal.butter(2, 1200.0, "lowpass", fs=rate, output="sos")
    return scipy.signal.sosfilt(sos, body)


def _square(freq: float, t: np.ndarray, harmonics: int = 4) -> np.ndarray:
    """A soft square: its first few odd harmonics."""
    return sum(np.sin(2 * np.pi * freq * (2 * k + 1) * t) / (2 * k + 1)
               for k in range(harmonics))


def _coin(rate: int) -> np.ndarray:
    low = _time(0.07, rate)
    high = _time(0.32, rate)
    return _place([(0.0, _square(note_frequency("B5"), low) * np.exp(-low / 0.2)),
                   (0.07, _square(note_frequency("E6"), high) * np.exp(-high / 0.12))], rate)


def _menu_move(rate: int) -> np.ndarray:
    t = _time(0.035, rate)
    return (np.sin(2 * np.pi * 1600.0 * t) + 0.5 * np.sin(2 * np.pi * 800.0 * t)) \
        * np.exp(-t / 0.008)


def _menu_select(rate: int) -> np.ndarray:
    return _place([(0.0, _bell(note_frequency("G5"), 0.12, rate, 0.05)),
                   (0.05, _bell(note_frequency("D6"), 0.2, rate, 0.08))], rate)


def _start(rate: int) -> np.ndarray:
    notes = ("C5", "E5", "G5", "C6")
    parts = [(0.07 * k, _bell(note_frequency(n), 0.8 - 0.07 * k, rate, 0.3,
                              partials=((1.0, 1.0), (2.0, 0.4), (4.0, 0.1))))
             for k, n in enumerate(notes)]
    return _place(parts, rate)


# The attract loop's jingle: two bars of the project's synthesiser (see synth.py's recipes).
ATTRACT_JINGLE = {
    "bpm": 132.0, "bars": 2, "seed": 11, "sample_rate": RATE_HZ,
    "track": [
        {"instrument": "kick", "gain": 0.8, "pattern": "x...x...x...x..."},
        {"instrument": "hat", "gain": 0.35, "pattern": "..x...x...x...x."},
        {"instrument": "clap", "gain": 0.5, "pattern": "....x.......x..."},
        {"instrument": "bass", "gain": 0.6,
         "notes": "C2 - - . C2 - G1 - A1 - - . F1 - G1 -"},
        {"instrument": "lead", "gain": 0.5,
         "notes": "C5 - E5 - G5 - C6 - - - B5 - G5 - E5 - D5 - - - E5 - G5 - C6 - - - - - - -"},
    ],
}


def _attract_jingle(rate: int) -> np.ndarray:
    samples, _ = render_recipe({**ATTRACT_JINGLE, "sample_rate": rate}, "attract jingle")
    return samples.mean(axis=1)


_MAKERS: dict[str, Callable[[int], np.ndarray]] = {
    "judge_perfect": _perfect, "judge_good": _good, "judge_ok": _ok, "judge_miss": _miss,
    "coin": _coin, "menu_move": _menu_move, "menu_select": _menu_select, "start": _start,
    "attract_jingle": _attract_jingle,
}


def synthesise(name: str, rate_hz: int = RATE_HZ) -> np.ndarray:
    """The samples of one of :data:`SOUND_NAMES`: ``(n, 2)`` float32, peak :data:`PEAK`
    (read-only: made once per process, so a mixer opened again gets its sounds at once)."""
    if name not in _MAKERS:
        raise KeyError(f"no sound {name!r}; the sounds are {', '.join(SOUND_NAMES)}")
    return _made(name, int(rate_hz))


@cache
def _made(name: str, rate_hz: int) -> np.ndarray:
    samples = _finish(_MAKERS[name](rate_hz), rate_hz)
    samples.setflags(write=False)
    return samples


def to_int16(samples: np.ndarray) -> np.ndarray:
    """Float samples in ``[-1, 1]`` as the mixer's signed 16-bit (C-contiguous)."""
    return np.ascontiguousarray(np.clip(np.rint(samples * 32767.0), -32768, 32767)
                                .astype(np.int16))


class SoundBank:
    """The sounds as pygame Sounds on an open mixer, made on first use and kept.

    :meth:`play` plays one: judgements on their own channel (a new one cuts the last, so a
    burst of keys never piles up), interface sounds on theirs, the jingle on any free one.
    On a silent mixer it plays nothing. A pygame error (the device gone) marks the mixer
    failed and is not raised."""

    def __init__(self, mixer: Mixer) -> None:
        self.mixer = mixer
        self._sounds: dict[str, object] = {}
        self._track = None  # the made-up track playing (the sync click)

    def use(self, mixer: Mixer) -> None:
        """Play through another mixer (one opened again): its sounds are made anew."""
        self.mixer = mixer
        self._sounds = {}
        self._track = None
        self.prepare()

    def prepare(self) -> None:
        """Make every sound now (at start-up) rather than at its first use (nothing to make
        on a silent mixer; a pygame error marks the mixer failed)."""
        if not self.mixer.available:
            return
        import pygame
        try:
            for name in SOUND_NAMES:
                self._sound(name)
        except pygame.error as error:
            self.mixer.fail(f"sound failed: {error}; the game runs on the system clock")

    def _sound(self, name: str):
        if name not in self._sounds:
            import pygame
            sound = pygame.sndarray.make_sound(to_int16(synthesise(name, self.mixer.rate_hz)))
            sound.set_volume(self.mixer.effects_volume)
            self._sounds[name] = sound
        return self._sounds[name]

    def play_track(self, samples: np.ndarray) -> bool:
        """Play made-up samples (``(n, 2)`` floats: the sync calibration's clicks) on a free
        channel, replacing the last such track; whether it was played."""
        self.stop_track()
        if not self.mixer.available:
            return False
        import pygame
        try:
            self._track = pygame.sndarray.make_sound(to_int16(samples))
            self._track.set_volume(self.mixer.effects_volume)
            self._track.play()
        except pygame.error as error:
            self.mixer.fail(f"sound failed: {error}; the game runs on the system clock")
            return False
        return True

    def stop_track(self) -> None:
        """Stop the track :meth:`play_track` plays, if any."""
        track, self._track = self._track, None
        if track is not None and self.mixer.available:
            import pygame
            try:
                track.stop()
            except pygame.error:
                pass

    def play(self, name: str) -> bool:
        """Play a sound now; whether it was played (False on a silent or failed mixer)."""
        if name not in _MAKERS:
            raise KeyError(f"no sound {name!r}; the sounds are {', '.join(SOUND_NAMES)}")
        if not self.mixer.available:
            return False
        import pygame
        try:
            sound = self._sound(name)
            if name.startswith("judge_"):
                pygame.mixer.Channel(JUDGEMENT_CHANNEL).play(sound)
            elif name == "attract_jingle":
                sound.play()
            else:
                pygame.mixer.Channel(INTERFACE_CHANNEL).play(sound)
        except pygame.error as error:
            self.mixer.fail(f"sound failed: {error}; the game runs on the system clock")
            return False
        return True
