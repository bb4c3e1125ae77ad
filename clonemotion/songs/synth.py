"""A small deterministic music synthesiser: a song's music is rendered from a readable recipe.

The game's original songs are not shipped as opaque audio only: each has a recipe file committed
beside its ``.ogg``, and this module turns the recipe into the audio, bit for bit the same on
every run (all randomness comes from one seeded :class:`numpy.random.Generator` per track).

Recipe format
-------------
A TOML table, parsed by the caller with :mod:`tomllib` and passed in as a ``dict``::

    bpm = 120.0            # beats per minute (20..400)
    bars = 8               # length of the song in bars
    beats_per_bar = 4      # optional, default 4; a bar has 4 steps per beat (16 steps in 4/4)
    seed = 7               # any integer: chooses the noise of the drums and oscillator phases
    sample_rate = 44100    # optional, default 44100 (Hz)

    [[track]]
    instrument = "kick"    # kick, snare, hat, clap (drums) or bass, lead, pad (pitched)
    gain = 0.9             # 0..1
    pan = 0.0              # optional, -1 (left) .. 1 (right), default 0
    pattern = "x...x...x...x..."   # drums: one bar of steps, x = hit, . = rest; repeats every bar

    [[track]]
    instrument = "bass"
    gain = 0.7
    notes = "A1 - - . A1 - C2 - E2 - - - G1 - - -"   # pitched: one token per step, repeats
    sections = [[1, 4], [7, 8]]    # optional: bar ranges (1-based, inclusive) where it plays

Drum patterns have exactly ``4 * beats_per_bar`` steps; spaces and ``|`` inside a pattern are
ignored, so ``"x... x... | x... x..."`` is fine. In ``notes`` each whitespace-separated token lasts
one step (a quarter of a beat): a note name (letter ``A``-``G``, optional ``#`` or ``b``, octave
``0``-``8``, e.g. ``C3``, ``F#2``, ``Bb4``; equal temperament with A4 = 440 Hz), a chord of note
names joined by ``+`` (``C3+E3+G3``, handy for pads), ``-`` to hold the previous note one more
step (after a ``.`` it simply prolongs the silence), or ``.`` for a step of silence. The
sequence restarts from its first token when it runs out, counted from the start of the song;
``sections`` only switch the track on and off (a note held past the end of a section is cut
there). Unknown keys are errors, so typos do not pass silently.

Units and shapes
----------------
Times are in seconds, frequencies and sample rates in Hz. :func:`render` returns samples of shape
``(n, 2)`` (stereo: left, right), ``float32`` in ``[-1, 1]``, peaking at about -1 dBFS, with
``n = round(bars * beats_per_bar * 60 / bpm * sample_rate) + round(TAIL_S * sample_rate)``: the
song itself, exactly, then a short tail where the last notes decay. :func:`beat_times_s` gives the
time of every beat, :func:`click_track` a metronome for dances that have no music, and
:func:`write_ogg` stores samples as Ogg Vorbis, atomically.

A bad recipe raises :class:`clonemotion.errors.FileFormatError` naming the offending key.
"""

from __future__ import annotations

import difflib
import io
import math
import numbers
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import scipy.signal
import soundfile

from clonemotion.atomicfile import write_atomic
from clonemotion.errors import FileFormatError

__all__ = ["DRUMS", "INSTRUMENTS", "PITCHED", "TAIL_S", "beat_times_s", "click_track",
           "note_frequency", "render", "write_ogg"]

DRUMS = ("kick", "snare", "hat", "clap")
PITCHED = ("bass", "lead", "pad")
INSTRUMENTS = DRUMS + PITCHED

TAIL_S = 0.75
"""Seconds of decay rendered after the last bar (notes still sounding at the end ring out)."""

MIN_BPM, MAX_BPM = 20.0, 400.0
MAX_SONG_S = 30 * 60.0
"""Limits on a recipe, so that a typo cannot ask for hours of audio."""

STEPS_PER_BEAT = 4
_OGG_BLOCK_FRAMES = 65536
PEAK_DBFS = -1.0

_SONG_KEYS = ("bpm", "bars", "beats_per_bar", "seed", "sample_rate", "track")
_TRACK_KEYS = ("instrument", "gain", "pan", "pattern", "notes", "sections")
_NOTE_RE = re.compile(r"^([A-G])([#b]?)([0-8])$")
_SEMITONE = {"C": 0, "D": 2, "E": 4, "F": 5, "G": 7, "A": 9, "B": 11}
_NOTE_HINT = ("a note is a letter A-G, an optional # or b, and an octave 0-8, e.g. C3, F#2, Bb4; "
              "'-' holds the previous note, '.' is a rest, '+' joins notes into a chord")


# --------------------------------------------------------------------------------------------
# Recipe parsing
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class _Note:
    start_step: int
    steps: int
    freqs: tuple[float, ...]


@dataclass(frozen=True)
class _Track:
    index: int                      # 0-based position in the recipe
    instrument: str
    gain: float
    pan: float
    hit_steps: np.ndarray | None    # drums: absolute step indices of hits (int64)
    notes: tuple[_Note, ...]        # pitched: notes, already tiled, gated and clipped to the song


@dataclass(frozen=True)
class _Song:
    bpm: float
    bars: int
    beats_per_bar: int
    seed: int
    sample_rate: int
    tracks: tuple[_Track, ...]

    @property
    def step_s(self) -> float:
        return 60.0 / self.bpm / STEPS_PER_BEAT

    @property
    def steps_per_bar(self) -> int:
        return STEPS_PER_BEAT * self.beats_per_bar

    @property
    def total_steps(self) -> int:
        return self.bars * self.steps_per_bar

    @property
    def duration_s(self) -> float:
        return self.bars * self.beats_per_bar * 60.0 / self.bpm

    def step_sample(self, step: int | np.ndarray) -> Any:
        """The sample index where ``step`` starts (computed from the song start, so no drift)."""
        return np.rint(np.asarray(step, dtype=np.float64) * self.step_s * self.sample_rate
                       ).astype(np.int64)


def note_frequency(name: str) -> float:
    """The equal-tempered frequency in Hz of a note name such as ``"A4"`` (440.0) or ``"F#2"``.

    Raises :class:`ValueError` for anything that is not a note name.
    """
    match = _NOTE_RE.match(name)
    if match is None:
        raise ValueError(f"not a note name: {name!r}")
    letter, accidental, octave = match.groups()
    midi = 12 * (int(octave) + 1) + _SEMITONE[letter] + {"": 0, "#": 1, "b": -1}[accidental]
    return 440.0 * 2.0 ** ((midi - 69) / 12.0)


class _Checker:
    """Raises FileFormatError for one recipe, with the source path in every message."""

    def __init__(self, source: str | Path | None) -> None:
        self.source = source

    def fail(self, problem: str, hint: str | None = None) -> FileFormatError:
        return FileFormatError(self.source, problem, hint=hint)

    def unknown_keys(self, table: dict, allowed: tuple[str, ...], where: str) -> None:
        for key in table:
            if key not in allowed:
                close = difflib.get_close_matches(str(key), allowed, n=1)
                hint = f"did you mean '{close[0]}'?" if close else \
                    "known keys: " + ", ".join(allowed)
                raise self.fail(f"{where}unknown key '{key}'", hint)

    def number(self, table: dict, key: str, where: str, *, default: Any = None,
               integer: bool = False, low: float | None = None, high: float | None = None,
               low_open: bool = False) -> Any:
        if key not in table:
            if default is None:
                raise self.fail(f"{where}missing key '{key}'")
            return default
        value = table[key]
        kind = "an integer" if integer else "a number"
        if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                (integer and not isinstance(value, int)):
            raise self.fail(f"{where}'{key}' must be {kind}, got {value!r}")
        if not math.isfinite(value):
            raise self.fail(f"{where}'{key}' must be finite, got {value!r}")
        too_low = low is not None and (value <= low if low_open else value < low)
        too_high = high is not None and value > high
        if too_low or too_high:
            low_text = "" if low is None else f"{'>' if low_open else '>='} {low:g}"
            high_text = "" if high is None else f"<= {high:g}"
            bounds = " and ".join(text for text in (low_text, high_text) if text)
            raise self.fail(f"{where}'{key}' must be {bounds}, got {value!r}")
        return value


def _parse(recipe: Any, source: str | Path | None) -> _Song:
    check = _Checker(source)
    if not isinstance(recipe, dict):
        raise check.fail(f"a song recipe must be a table, got {type(recipe).__name__}")
    check.unknown_keys(recipe, _SONG_KEYS, "")
    bpm = float(check.number(recipe, "bpm", "", low=MIN_BPM, high=MAX_BPM))
    bars = check.number(recipe, "bars", "", integer=True, low=1, high=10_000)
    beats_per_bar = check.number(recipe, "beats_per_bar", "", default=4, integer=True,
                                 low=1, high=32)
    seed = check.number(recipe, "seed", "", integer=True, low=0)
    sample_rate = check.number(recipe, "sample_rate", "", default=44100, integer=True,
                               low=8000, high=192_000)
    if bars * beats_per_bar * 60.0 / bpm > MAX_SONG_S:
        raise check.fail(f"'bars' {bars} at 'bpm' {bpm:g} makes the song longer than "
                         f"{MAX_SONG_S / 60:g} minutes")
    if "track" not in recipe:
        raise check.fail("missing key 'track'", "add at least one [[track]] table")
    tracks = recipe["track"]
    if not isinstance(tracks, list) or not tracks:
        raise check.fail("'track' must be a non-empty array of tables ([[track]])")
    song = _Song(bpm, bars, beats_per_bar, seed, sample_rate, ())
    parsed = tuple(_parse_track(check, song, index, table) for index, table in enumerate(tracks))
    return _Song(bpm, bars, beats_per_bar, seed, sample_rate, parsed)


def _parse_track(check: _Checker, song: _Song, index: int, table: Any) -> _Track:
    where = f"track {index + 1}: "
    if not isinstance(table, dict):
        raise check.fail(f"{where}each 'track' entry must be a table, got {table!r}")
    check.unknown_keys(table, _TRACK_KEYS, where)
    if "instrument" not in table:
        raise check.fail(f"{where}missing key 'instrument'", "one of " + ", ".join(INSTRUMENTS))
    instrument = table["instrument"]
    if instrument not in INSTRUMENTS:
        close = difflib.get_close_matches(str(instrument), INSTRUMENTS, n=1)
        hint = f"did you mean '{close[0]}'?" if close else "one of " + ", ".join(INSTRUMENTS)
        raise check.fail(f"{where}'instrument' {instrument!r} is not an instrument", hint)
    where = f"track {index + 1} ({instrument}): "
    gain = float(check.number(table, "gain", where, low=0.0, high=1.0))
    pan = float(check.number(table, "pan", where, default=0.0, low=-1.0, high=1.0))
    active = _parse_sections(check, song, table, where)

    if instrument in DRUMS:
        if "notes" in table:
            raise check.fail(f"{where}'notes' is for pitched instruments",
                             "drums take a 'pattern' such as \"x...x...x...x...\"")
        if "pattern" not in table:
            raise check.fail(f"{where}missing key 'pattern'")
        hits = _parse_pattern(check, song, table["pattern"], where)
        steps = (np.arange(song.bars)[:, None] * song.steps_per_bar + hits[None, :]).ravel()
        steps = steps[active[steps]] if steps.size else steps
        return _Track(index, instrument, gain, pan, steps.astype(np.int64), ())

    if "pattern" in table:
        raise check.fail(f"{where}'pattern' is for drums",
                         "pitched instruments take 'notes' such as \"C3 - E3 - G3 - - -\"")
    if "notes" not in table:
        raise check.fail(f"{where}missing key 'notes'")
    cycle = _parse_notes(check, song, table["notes"], where)
    return _Track(index, instrument, gain, pan, None, _tile_notes(song, cycle, active))


def _parse_sections(check: _Checker, song: _Song, table: dict, where: str) -> np.ndarray:
    """A boolean per step of the song: whether the track plays there."""
    if "sections" not in table:
        return np.ones(song.total_steps, dtype=bool)
    sections = table["sections"]
    if not isinstance(sections, list) or not sections:
        raise check.fail(f"{where}'sections' must be a non-empty list of [first_bar, last_bar]")
    bars = np.zeros(song.bars, dtype=bool)
    for section in sections:
        if not (isinstance(section, list) and len(section) == 2
                and all(isinstance(bar, int) and not isinstance(bar, bool) for bar in section)):
            raise check.fail(f"{where}'sections' entry {section!r} is not [first_bar, last_bar]",
                             "bars are whole numbers counted from 1")
        first, last = section
        if not 1 <= first <= last <= song.bars:
            raise check.fail(f"{where}'sections' entry {section!r} is outside the song's bars "
                             f"1..{song.bars} (or ends before it starts)")
        bars[first - 1:last] = True
    return np.repeat(bars, song.steps_per_bar)


def _parse_pattern(check: _Checker, song: _Song, pattern: Any, where: str) -> np.ndarray:
    if not isinstance(pattern, str):
        raise check.fail(f"{where}'pattern' must be a string of 'x' and '.', got {pattern!r}")
    steps = re.sub(r"[\s|]", "", pattern)
    bad = sorted(set(steps) - {"x", "."})
    if bad:
        raise check.fail(f"{where}'pattern' has characters other than 'x' and '.': "
                         + ", ".join(repr(char) for char in bad))
    if len(steps) != song.steps_per_bar:
        raise check.fail(f"{where}'pattern' must have {song.steps_per_bar} steps "
                         f"({STEPS_PER_BEAT} per beat x {song.beats_per_bar} beats), "
                         f"got {len(steps)}")
    return np.array([i for i, char in enumerate(steps) if char == "x"], dtype=np.int64)


def _parse_notes(check: _Checker, song: _Song, notes: Any, where: str) -> tuple[int, list[_Note]]:
    """One cycle of the sequence: its length in steps and its notes (starts within the cycle)."""
    if not isinstance(notes, str) or not notes.split():
        raise check.fail(f"{where}'notes' must be a non-empty string of note names",
                         _NOTE_HINT)
    tokens = notes.split()
    if tokens[0] == "-":
        raise check.fail(f"{where}'notes' starts with '-', which has no note to hold",
                         _NOTE_HINT)
    nyquist = song.sample_rate / 2.0
    cycle: list[_Note] = []
    for step, token in enumerate(tokens):
        if token == "-":
            if cycle and cycle[-1].start_step + cycle[-1].steps == step:
                last = cycle[-1]
                cycle[-1] = _Note(last.start_step, last.steps + 1, last.freqs)
            continue                     # '-' after '.' holds the rest: more silence
        if token == ".":
            continue
        freqs = []
        for name in token.split("+"):
            try:
                freq = note_frequency(name)
            except ValueError:
                raise check.fail(f"{where}'notes' token {token!r} (step {step + 1}) is not "
                                 f"a note name", _NOTE_HINT) from None
            if freq >= 0.4 * nyquist:          # keep well under Nyquist
                raise check.fail(f"{where}'notes' note {name!r} is too high for sample_rate "
                                 f"{song.sample_rate}")
            freqs.append(freq)
        cycle.append(_Note(step, 1, tuple(freqs)))
    return len(tokens), cycle


def _tile_notes(song: _Song, cycle: tuple[int, list[_Note]], active: np.ndarray
                ) -> tuple[_Note, ...]:
    """Repeat one cycle over the song, keep notes starting where the track is active, and cut
    each at the end of its section (or of the song)."""
    length, notes = cycle
    total = song.total_steps
    # next_off[s]: the first inactive step at or after s (total when none).
    index = np.where(active, total, np.arange(total))
    next_off = np.minimum.accumulate(index[::-1])[::-1]
    tiled = []
    for offset in range(0, total, length):
        for note in notes:
            start = offset + note.start_step
            if start >= total:
                break
            if not active[start]:
                continue
            end = min(start + note.steps, int(next_off[start]))
            tiled.append(_Note(start, end - start, note.freqs))
    return tuple(tiled)


# --------------------------------------------------------------------------------------------
# Sound
# --------------------------------------------------------------------------------------------

@lru_cache(maxsize=64)
def _sos(order: int, cutoff: float | tuple[float, float], btype: str, rate: int) -> np.ndarray:
    """A Butterworth filter with its cut-offs kept safely below Nyquist."""
    top = 0.45 * rate
    if isinstance(cutoff, tuple):
        low, high = min(cutoff[0], top * 0.5), min(cutoff[1], top)
        edges: Any = (low, high)
    else:
        edges = min(cutoff, top)
    return scipy.signal.butter(order, edges, btype=btype, fs=rate, output="sos")


def _filter(signal: np.ndarray, order: int, cutoff: Any, btype: str, rate: int) -> np.ndarray:
    return scipy.signal.sosfilt(_sos(order, cutoff, btype, rate), signal)


def _fade(sound: np.ndarray, rate: int, in_s: float = 0.001, out_s: float = 0.01) -> np.ndarray:
    """Short linear fades so a sound starts and stops without a click."""
    n = sound.shape[0]
    fade_in = min(n, max(1, int(in_s * rate)))
    fade_out = min(n, max(1, int(out_s * rate)))
    sound[:fade_in] *= np.linspace(0.0, 1.0, fade_in, endpoint=False)
    sound[n - fade_out:] *= np.linspace(1.0, 0.0, fade_out)
    return sound


def _kick(rate: int, rng: np.random.Generator) -> np.ndarray:
    t = np.arange(int(0.4 * rate)) / rate
    freq = 48.0 + 110.0 * np.exp(-t / 0.035)          # pitch drops from ~158 Hz to 48 Hz
    phase = 2.0 * np.pi * np.cumsum(freq) / rate
    body = np.tanh(1.5 * np.sin(phase)) / np.tanh(1.5) * np.exp(-t / 0.13)
    click = _filter(rng.standard_normal(t.size), 2, 4000.0, "lowpass", rate) * np.exp(-t / 0.003)
    return _fade(body + 0.25 * click, rate)


def _snare(rate: int, rng: np.random.Generator) -> np.ndarray:
    t = np.arange(int(0.3 * rate)) / rate
    noise = _filter(rng.standard_normal(t.size), 2, (1500.0, 9000.0), "bandpass", rate)
    tone = (np.sin(2 * np.pi * 185.0 * t) + 0.5 * np.sin(2 * np.pi * 330.0 * t)) \
        * np.exp(-t / 0.05)
    return _fade(0.9 * noise / max(np.abs(noise).max(), 1e-9) * np.exp(-t / 0.07)
                 + 0.45 * tone, rate)


def _clap(rate: int, rng: np.random.Generator) -> np.ndarray:
    t = np.arange(int(0.35 * rate)) / rate
    envelope = np.zeros_like(t)
    for start in (0.0, 0.011, 0.022):                  # a few hands, slightly apart
        envelope += np.where(t >= start, np.exp(-np.clip(t - start, 0, None) / 0.004), 0.0)
    envelope += 0.6 * np.where(t >= 0.03, np.exp(-np.clip(t - 0.03, 0, None) / 0.09), 0.0)
    noise = _filter(rng.standard_normal(t.size), 2, (900.0, 5000.0), "bandpass", rate)
    noise /= max(np.abs(noise).max(), 1e-9)
    tone = np.sin(2 * np.pi * 1100.0 * t) * np.exp(-t / 0.02)
    return _fade(noise * envelope + 0.15 * tone, rate)


def _hat(rate: int, rng: np.random.Generator) -> np.ndarray:
    t = np.arange(int(0.08 * rate)) / rate
    noise = _filter(rng.standard_normal(t.size), 4, 7000.0, "highpass", rate)
    return _fade(0.7 * noise / max(np.abs(noise).max(), 1e-9) * np.exp(-t / 0.018), rate,
                 out_s=0.005)


_DRUM_VOICES = {"kick": _kick, "snare": _snare, "clap": _clap, "hat": _hat}


def _saw(freq: float, n: int, rate: int, phase0: float = 0.0) -> np.ndarray:
    """A band-limited (PolyBLEP) sawtooth from -1 to 1."""
    dt = freq / rate
    phase = (phase0 + dt * np.arange(n)) % 1.0
    wave = 2.0 * phase - 1.0
    low = phase < dt
    x = phase[low] / dt
    wave[low] -= x + x - x * x - 1.0
    high = phase > 1.0 - dt
    x = (phase[high] - 1.0) / dt
    wave[high] -= x * x + x + x + 1.0
    return wave


def _square(freq: float, n: int, rate: int, phase0: float = 0.0) -> np.ndarray:
    return 0.5 * (_saw(freq, n, rate, phase0) - _saw(freq, n, rate, phase0 + 0.5))


def _adsr(n: int, gate: int, rate: int, attack: float, decay: float, sustain: float,
          release: float) -> np.ndarray:
    """An ADSR envelope of ``n`` samples for a note held ``gate`` samples (times in seconds)."""
    t = np.arange(n) / rate
    gate_s = gate / rate
    attack = max(min(attack, 0.5 * gate_s), 1.0 / rate)

    def held(time: np.ndarray) -> np.ndarray:
        rising = time / attack
        falling = sustain + (1.0 - sustain) * np.exp(-(time - attack) / decay)
        return np.where(time < attack, rising, falling)

    level_off = float(held(np.array([gate_s]))[0])
    released = level_off * np.clip(1.0 - (t - gate_s) / release, 0.0, 1.0)
    return np.where(t < gate_s, held(t), released)


@dataclass(frozen=True)
class _Voice:
    attack: float
    decay: float
    sustain: float
    release: float
    lowpass: float


_VOICES = {
    "bass": _Voice(0.004, 0.15, 0.6, 0.04, 900.0),
    "lead": _Voice(0.008, 0.12, 0.65, 0.15, 5000.0),
    "pad": _Voice(0.30, 0.40, 0.8, 0.55, 2200.0),
}


def _pitched_note(instrument: str, freq: float, n: int, rate: int,
                  rng: np.random.Generator) -> np.ndarray:
    if instrument == "bass":
        t = np.arange(n) / rate
        # The rising saw's fundamental is -sin, so the sub sine is -sin too: they add, not cancel.
        return 0.6 * _saw(freq, n, rate) + 0.2 * _square(freq, n, rate) \
            - 0.5 * np.sin(2 * np.pi * freq * t)
    cents = 8.0 if instrument == "lead" else 6.0
    up, down = (2.0 ** (c / 1200.0) for c in (cents, -cents))
    phases = rng.random(3)
    wave = _saw(freq * up, n, rate, phases[0]) + _saw(freq * down, n, rate, phases[1])
    if instrument == "lead":
        return 0.4 * wave + 0.25 * _square(freq, n, rate, phases[2])
    t = np.arange(n) / rate                            # pad: soft, with a sine body
    return 0.25 * wave + 0.5 * np.sin(2 * np.pi * freq * t + 2 * np.pi * phases[2])


def _add(buffer: np.ndarray, start: int, sound: np.ndarray) -> None:
    end = min(buffer.size, start + sound.size)
    if end > start:
        buffer[start:end] += sound[:end - start]


def _render_track(song: _Song, track: _Track, n: int) -> np.ndarray:
    rate = song.sample_rate
    rng = np.random.default_rng([song.seed, track.index])
    mono = np.zeros(n)
    if track.hit_steps is not None:
        voice = _DRUM_VOICES[track.instrument]
        for start in song.step_sample(track.hit_steps):
            _add(mono, int(start), voice(rate, rng))   # fresh noise for each hit
        return mono
    params = _VOICES[track.instrument]
    release = int(params.release * rate)
    for note in track.notes:
        start = int(song.step_sample(note.start_step))
        gate = int(song.step_sample(note.start_step + note.steps)) - start
        length = gate + release
        envelope = _adsr(length, gate, rate, params.attack, params.decay, params.sustain,
                         params.release)
        sound = sum(_pitched_note(track.instrument, freq, length, rate, rng)
                    for freq in note.freqs) / math.sqrt(len(note.freqs))
        _add(mono, start, sound * envelope)
    return _filter(mono, 4, params.lowpass, "lowpass", rate)


def _master(mix: np.ndarray) -> np.ndarray:
    """Normalise to a peak of about -1 dBFS through a gentle soft clip."""
    peak = float(np.abs(mix).max()) if mix.size else 0.0
    if peak == 0.0:
        return mix.astype(np.float32)
    drive = 1.0
    shaped = np.tanh(drive * mix / peak) / np.tanh(drive)
    out = shaped * 10.0 ** (PEAK_DBFS / 20.0)
    return np.clip(out, -1.0, 1.0).astype(np.float32)


# --------------------------------------------------------------------------------------------
# API
# --------------------------------------------------------------------------------------------

def render(recipe: dict, source: str | Path | None = None) -> tuple[np.ndarray, int]:
    """Render a recipe: ``(samples, sample_rate)``, samples ``(n, 2)`` float32 in ``[-1, 1]``.

    ``n`` is the song's exact length, ``bars * beats_per_bar * 60 / bpm`` seconds rounded to
    samples, plus :data:`TAIL_S` seconds of decay. The same recipe always gives the same samples,
    bit for bit. ``source`` (the recipe's path) is only used in error messages. A bad recipe
    raises :class:`~clonemotion.errors.FileFormatError` naming the key.
    """
    song = _parse(recipe, source)
    rate = song.sample_rate
    n = round(song.duration_s * rate) + round(TAIL_S * rate)
    mix = np.zeros((n, 2))
    for track in song.tracks:
        mono = _render_track(song, track, n)
        angle = (track.pan + 1.0) * np.pi / 4.0        # constant-power pan
        mix[:, 0] += track.gain * math.cos(angle) * mono
        mix[:, 1] += track.gain * math.sin(angle) * mono
    fade = min(n, int(0.05 * rate))                    # the tail always ends in silence
    mix[n - fade:] *= np.linspace(1.0, 0.0, fade)[:, None]
    return _master(mix), rate


def beat_times_s(recipe: dict, source: str | Path | None = None) -> np.ndarray:
    """The time in seconds of every beat of the song (``bars * beats_per_bar`` of them, the
    first at 0), as float64. Validates the recipe like :func:`render`."""
    song = _parse(recipe, source)
    return np.arange(song.bars * song.beats_per_bar, dtype=np.float64) * (60.0 / song.bpm)


def _is_real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def click_track(bpm: float, duration_s: float, sample_rate: int = 44100) -> np.ndarray:
    """A stereo float32 metronome ``(round(duration_s * sample_rate), 2)``: a click at every
    beat, ``60 / bpm`` seconds apart from 0, the first of each 4 higher and louder.

    Raises :class:`ValueError` for a non-positive bpm or sample rate or a negative duration.
    """
    if not (_is_real(bpm) and math.isfinite(bpm) and bpm > 0):
        raise ValueError(f"bpm must be a positive number, got {bpm!r}")
    if not (_is_real(duration_s) and math.isfinite(duration_s) and duration_s >= 0):
        raise ValueError(f"duration_s must be a number >= 0, got {duration_s!r}")
    if not (isinstance(sample_rate, numbers.Integral) and not isinstance(sample_rate, bool)
            and sample_rate > 0):
        raise ValueError(f"sample_rate must be a positive integer, got {sample_rate!r}")
    bpm, duration_s, sample_rate = float(bpm), float(duration_s), int(sample_rate)
    n = round(duration_s * sample_rate)
    out = np.zeros(n)
    t = np.arange(int(0.04 * sample_rate)) / sample_rate
    envelope = np.minimum(t / 0.001, 1.0) * np.exp(-t / 0.008)
    accent = 1.0 * np.sin(2 * np.pi * 1500.0 * t) * envelope
    normal = 0.6 * np.sin(2 * np.pi * 1000.0 * t) * envelope
    beat_s = 60.0 / bpm
    count = math.ceil(duration_s / beat_s) if n else 0
    for beat in range(count):
        start = round(beat * beat_s * sample_rate)
        if start < n:
            _add(out, start, accent if beat % 4 == 0 else normal)
    stereo = np.repeat((0.8 * out)[:, None], 2, axis=1)
    return stereo.astype(np.float32)


def write_ogg(path: str | Path, samples: np.ndarray, sample_rate: int) -> None:
    """Write ``samples`` (``(n,)`` mono or ``(n, channels)``, floats in ``[-1, 1]``) to ``path`` as
    Ogg Vorbis, atomically: the file is encoded in memory, then replaces ``path`` in one step."""
    data = np.asarray(samples, dtype=np.float32)
    if data.ndim not in (1, 2) or data.shape[0] == 0:
        raise ValueError(f"samples must have shape (n,) or (n, channels) with n > 0, "
                         f"got {data.shape}")
    data = np.clip(data, -1.0, 1.0)
    channels = 1 if data.ndim == 1 else data.shape[1]
    buffer = io.BytesIO()
    # libsndfile's Vorbis encoder crashes the process (segfault) when handed about a minute of
    # audio in one write; blocks of a second and a half are safe.
    with soundfile.SoundFile(buffer, "w", int(sample_rate), channels, format="OGG",
                             subtype="VORBIS") as stream:
        for start in range(0, len(data), _OGG_BLOCK_FRAMES):
            stream.write(data[start:start + _OGG_BLOCK_FRAMES])
    write_atomic(path, buffer.getvalue())
