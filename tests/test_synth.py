"""The song synthesiser: recipes render deterministically, on the beat, in tune, for exactly the
song's length, and a bad recipe is refused with a message that names the key at fault."""

from __future__ import annotations

import copy
import os
import tomllib

import numpy as np
import pytest
import soundfile
from hypothesis import given, settings
from hypothesis import strategies as st

from clonemotion.errors import FileFormatError
from clonemotion.songs import synth

RATE = 44100


def _recipe(**song) -> dict:
    """A small but complete song; keyword arguments replace top-level keys."""
    recipe = {
        "bpm": 120.0, "bars": 2, "seed": 11,
        "track": [
            {"instrument": "kick", "gain": 0.9, "pattern": "x...x...x...x..."},
            {"instrument": "snare", "gain": 0.6, "pattern": "....x.......x..."},
            {"instrument": "hat", "gain": 0.3, "pan": 0.4, "pattern": "..x...x...x...x."},
            {"instrument": "clap", "gain": 0.3, "pan": -0.4, "pattern": "............x...",
             "sections": [[2, 2]]},
            {"instrument": "bass", "gain": 0.7, "notes": "A1 - - . A1 - C2 - E2 - - - G1 - - -"},
            {"instrument": "lead", "gain": 0.4, "notes": "A4 - C5 - E5 - - - D5 - . B4 G4 -"},
            {"instrument": "pad", "gain": 0.3, "notes": "A3+C4+E4 " + "- " * 15},
        ],
    }
    recipe.update(song)
    return recipe


def _mono(samples: np.ndarray) -> np.ndarray:
    return samples.astype(np.float64).sum(axis=1)


def _onsets_s(signal: np.ndarray, rate: int) -> np.ndarray:
    """Times where the energy envelope (5 ms centred RMS) rises through 20 % of its maximum
    after having fallen below 5 %: the starts of well-separated hits."""
    width = int(0.005 * rate)
    envelope = np.sqrt(np.convolve(signal ** 2, np.ones(width) / width, mode="same"))
    high, low = 0.2 * envelope.max(), 0.05 * envelope.max()
    onsets, armed = [], True
    for index in np.flatnonzero((envelope > high) | (envelope < low)):
        if envelope[index] < low:
            armed = True
        elif armed:
            onsets.append(index)
            armed = False
    return np.asarray(onsets) / rate


# --- determinism -----------------------------------------------------------------------------

def test_same_recipe_renders_bit_identical_audio_and_another_seed_differs() -> None:
    first, rate = synth.render(_recipe())
    second, _ = synth.render(copy.deepcopy(_recipe()))
    assert rate == RATE
    assert first.tobytes() == second.tobytes()
    other, _ = synth.render(_recipe(seed=12))
    assert other.shape == first.shape
    assert not np.array_equal(other, first)


def test_seed_changes_pitched_only_songs_too() -> None:
    recipe = _recipe(track=[{"instrument": "lead", "gain": 0.5, "notes": "C4 - E4 - G4 - - -"}])
    first, _ = synth.render(recipe)
    assert not np.array_equal(first, synth.render(dict(recipe, seed=99))[0])


def test_the_documented_toml_recipe_renders() -> None:
    """The example in the module docstring is a real, working recipe."""
    doc = synth.__doc__
    block = doc[doc.index("::") + 2:doc.index("Drum patterns")]
    recipe = tomllib.loads("\n".join(line[4:] for line in block.splitlines()))
    samples, rate = synth.render(recipe, source="recipe.toml")
    assert rate == 44100
    assert samples.shape == (round(8 * 4 * 60 / 120 * rate) + round(synth.TAIL_S * rate), 2)


# --- length, format and beats ------------------------------------------------------------------

@pytest.mark.parametrize("bpm, bars, beats_per_bar, rate", [
    (120.0, 2, 4, 44100), (97.3, 3, 3, 44100), (140, 1, 7, 22050)])
def test_duration_is_bars_times_beats_at_the_tempo_plus_a_short_tail(
        bpm: float, bars: int, beats_per_bar: int, rate: int) -> None:
    steps = 4 * beats_per_bar
    recipe = {"bpm": bpm, "bars": bars, "beats_per_bar": beats_per_bar, "seed": 1,
              "sample_rate": rate,
              "track": [{"instrument": "kick", "gain": 1.0, "pattern": "x" + "." * (steps - 1)}]}
    samples, got_rate = synth.render(recipe)
    song = round(bars * beats_per_bar * 60.0 / bpm * rate)
    assert got_rate == rate
    assert samples.shape == (song + round(synth.TAIL_S * rate), 2)
    assert 0 < synth.TAIL_S <= 1.0
    assert samples.dtype == np.float32
    beats = synth.beat_times_s(recipe)
    assert beats.shape == (bars * beats_per_bar,)
    np.testing.assert_allclose(np.diff(beats), 60.0 / bpm)
    assert beats[0] == 0.0


def test_output_is_stereo_float32_peaking_near_minus_one_dbfs() -> None:
    samples, _ = synth.render(_recipe())
    peak = float(np.abs(samples).max())
    assert np.all(np.isfinite(samples))
    assert 20 * np.log10(peak) == pytest.approx(-1.0, abs=0.1)
    assert not np.array_equal(samples[:, 0], samples[:, 1])   # panned tracks differ per side


def test_pan_moves_a_track_between_the_channels() -> None:
    recipe = _recipe(track=[{"instrument": "hat", "gain": 1.0, "pan": -0.8,
                             "pattern": "x.x.x.x.x.x.x.x."}])
    samples, _ = synth.render(recipe)
    left, right = np.abs(samples).sum(axis=0)
    assert left > 3 * right


# --- timing and pitch ----------------------------------------------------------------------------

def test_kick_hits_land_on_their_steps_within_5_ms() -> None:
    pattern = "x...x..x...x...."
    recipe = {"bpm": 100.0, "bars": 2, "seed": 5,
              "track": [{"instrument": "kick", "gain": 1.0, "pattern": pattern}]}
    samples, rate = synth.render(recipe)
    step_s = 60.0 / 100.0 / 4
    hits = [i for i, char in enumerate(pattern) if char == "x"]
    expected = np.array([(bar * 16 + step) * step_s for bar in range(2) for step in hits])
    found = _onsets_s(_mono(samples), rate)
    assert found.shape == expected.shape, found
    assert np.max(np.abs(found - expected)) < 0.005


@pytest.mark.parametrize("note, hertz", [("A2", 110.0), ("E1", 41.2034), ("C#3", 138.5913)])
def test_a_bass_note_has_the_right_fundamental(note: str, hertz: float) -> None:
    assert synth.note_frequency(note) == pytest.approx(hertz, rel=1e-4)
    recipe = {"bpm": 60.0, "bars": 1, "seed": 2,
              "track": [{"instrument": "bass", "gain": 1.0, "notes": note + " -" * 15}]}
    samples, rate = synth.render(recipe)
    sustain = _mono(samples)[int(0.2 * rate):int(3.8 * rate)]
    spectrum = np.abs(np.fft.rfft(sustain * np.hanning(sustain.size)))
    frequencies = np.fft.rfftfreq(sustain.size, 1.0 / rate)
    peak = frequencies[np.argmax(spectrum)]
    assert peak == pytest.approx(hertz, rel=0.02)


def test_equal_temperament_with_a4_at_440() -> None:
    assert synth.note_frequency("A4") == 440.0
    assert synth.note_frequency("A5") == pytest.approx(880.0)
    assert synth.note_frequency("Bb3") == pytest.approx(synth.note_frequency("A#3"))
    assert synth.note_frequency("C4") == pytest.approx(261.6256, rel=1e-6)


def test_a_pad_chord_sounds_each_of_its_notes() -> None:
    recipe = {"bpm": 60.0, "bars": 1, "seed": 2,
              "track": [{"instrument": "pad", "gain": 1.0, "notes": "A3+C#4+E4" + " -" * 15}]}
    samples, rate = synth.render(recipe)
    sustain = _mono(samples)[int(1.0 * rate):int(3.5 * rate)]
    spectrum = np.abs(np.fft.rfft(sustain * np.hanning(sustain.size)))
    frequencies = np.fft.rfftfreq(sustain.size, 1.0 / rate)
    band = (frequencies > 100) & (frequencies < 400)    # fundamentals only: harmonics are higher
    floor = np.median(spectrum[band])
    for name in ("A3", "C#4", "E4"):
        hertz = synth.note_frequency(name)
        near = np.abs(frequencies - hertz) < 0.02 * hertz
        assert spectrum[near].max() > 30 * floor, name


def test_spaces_and_bar_lines_in_a_pattern_are_only_for_reading() -> None:
    def song(pattern: str) -> bytes:
        return synth.render(_recipe(track=[{"instrument": "snare", "gain": 1.0,
                                            "pattern": pattern}]))[0].tobytes()
    assert song("x... x... | x... x.x.") == song("x...x...x...x.x.")
    assert song("x... x... | x... x.x.") != song("x...x...x...x...")


# --- sections ------------------------------------------------------------------------------------

def test_sections_silence_a_track_outside_its_bars() -> None:
    recipe = {"bpm": 120.0, "bars": 3, "seed": 4,
              "track": [{"instrument": "bass", "gain": 1.0, "notes": "A2 - - - E2 - - -",
                         "sections": [[2, 2]]},
                        {"instrument": "snare", "gain": 1.0, "pattern": "x...x...x...x...",
                         "sections": [[2, 2]]}]}
    samples, rate = synth.render(recipe)
    bar = 2 * rate                                      # 4 beats at 120 bpm = 2 s
    energy = (_mono(samples) ** 2)
    assert np.all(samples[:bar] == 0.0)                  # bar 1: nothing has started
    playing = energy[bar:2 * bar].mean()
    assert playing > 0
    after = energy[2 * bar + int(0.35 * rate):3 * bar].mean()   # bar 3, once decays are done
    assert after < 1e-4 * playing


def test_overlapping_sections_and_all_bars_are_the_same_as_no_sections() -> None:
    plain = _recipe(track=[{"instrument": "hat", "gain": 0.5, "pattern": "x.x.x.x.x.x.x.x."}])
    sectioned = copy.deepcopy(plain)
    sectioned["track"][0]["sections"] = [[1, 1], [1, 2]]
    assert synth.render(plain)[0].tobytes() == synth.render(sectioned)[0].tobytes()


# --- click track -----------------------------------------------------------------------------

def test_click_track_clicks_every_beat_with_an_accent_every_fourth() -> None:
    bpm, duration = 100.0, 5.0
    clicks = synth.click_track(bpm, duration)
    assert clicks.shape == (round(duration * RATE), 2)
    assert clicks.dtype == np.float32
    assert np.abs(clicks).max() <= 1.0
    found = _onsets_s(_mono(clicks), RATE)
    expected = np.arange(0.0, duration, 60.0 / bpm)
    assert found.shape == expected.shape
    assert np.max(np.abs(found - expected)) < 0.005
    peaks = [np.abs(clicks[int(t * RATE):int(t * RATE) + 2000, 0]).max() for t in expected]
    assert peaks[0] > 1.3 * peaks[1] and peaks[4] > 1.3 * peaks[3]


@pytest.mark.parametrize("bpm, duration", [(0, 1.0), (-60, 1.0), (float("nan"), 1.0),
                                           (120, -1.0)])
def test_click_track_refuses_impossible_arguments(bpm: float, duration: float) -> None:
    with pytest.raises(ValueError):
        synth.click_track(bpm, duration)


# --- writing Ogg Vorbis -----------------------------------------------------------------------

def test_write_ogg_decodes_to_the_same_rate_length_and_channels(tmp_path) -> None:
    samples, rate = synth.render(_recipe())
    target = tmp_path / "song.ogg"
    synth.write_ogg(target, samples, rate)
    decoded, decoded_rate = soundfile.read(target, dtype="float32")
    info = soundfile.info(target)
    assert info.format == "OGG" and info.subtype == "VORBIS"
    assert decoded_rate == rate
    assert decoded.shape == samples.shape
    # lossy, but the same music: strongly correlated with what went in
    correlation = np.corrcoef(decoded[:, 0], samples[:, 0])[0, 1]
    assert correlation > 0.9
    assert os.listdir(tmp_path) == ["song.ogg"]          # no temporary file left behind


def test_write_ogg_goes_through_the_atomic_writer(tmp_path, monkeypatch) -> None:
    """The file is replaced in one step, so a crash mid-write never leaves a torn song."""
    calls = []
    monkeypatch.setattr(synth, "write_atomic", lambda path, data: calls.append((path, data)))
    synth.write_ogg(tmp_path / "song.ogg", synth.click_track(120, 0.5), RATE)
    assert len(calls) == 1
    path, data = calls[0]
    assert path == tmp_path / "song.ogg"
    assert isinstance(data, bytes) and data.startswith(b"OggS")
    assert not (tmp_path / "song.ogg").exists()


def test_write_ogg_leaves_the_old_file_when_it_fails(tmp_path) -> None:
    target = tmp_path / "song.ogg"
    synth.write_ogg(target, synth.click_track(120, 1.0), RATE)
    before = target.read_bytes()
    with pytest.raises(ValueError):
        synth.write_ogg(target, np.zeros((0, 2), dtype=np.float32), RATE)
    assert target.read_bytes() == before
    assert os.listdir(tmp_path) == ["song.ogg"]


# --- bad recipes -----------------------------------------------------------------------------

def _with_track(index: int, **changes) -> dict:
    recipe = _recipe()
    recipe["track"][index].update(changes)
    return recipe


def _without(key: str, index: int | None = None) -> dict:
    recipe = _recipe()
    del (recipe if index is None else recipe["track"][index])[key]
    return recipe


BAD_RECIPES = {
    "unknown instrument": (_with_track(0, instrument="cowbell"), "instrument"),
    "bad note name": (_with_track(4, notes="A1 - H2 -"), "notes"),
    "note octave out of range": (_with_track(4, notes="A9"), "notes"),
    "notes start with a hold": (_with_track(4, notes="- A1"), "notes"),
    "empty notes": (_with_track(4, notes="   "), "notes"),
    "pattern too short": (_with_track(0, pattern="x...x...x...x.."), "pattern"),
    "pattern too long": (_with_track(0, pattern="x...x...x...x...x"), "pattern"),
    "pattern bad characters": (_with_track(0, pattern="x...o...x...x..."), "pattern"),
    "pattern not a string": (_with_track(0, pattern=[1, 0, 1]), "pattern"),
    "notes on a drum": (_with_track(0, notes="C2"), "notes"),
    "pattern on a bass": (_with_track(4, pattern="x...x...x...x..."), "pattern"),
    "negative bpm": (_recipe(bpm=-120.0), "bpm"),
    "zero bpm": (_recipe(bpm=0), "bpm"),
    "bpm not a number": (_recipe(bpm="fast"), "bpm"),
    "bpm absurdly slow": (_recipe(bpm=0.5), "bpm"),
    "song hours long": (_recipe(bars=5000), "bars"),
    "bpm a boolean": (_recipe(bpm=True), "bpm"),
    "bars not an integer": (_recipe(bars=2.5), "bars"),
    "zero bars": (_recipe(bars=0), "bars"),
    "beats_per_bar zero": (_recipe(beats_per_bar=0), "beats_per_bar"),
    "sample_rate too low": (_recipe(sample_rate=100), "sample_rate"),
    "missing bpm": (_without("bpm"), "bpm"),
    "missing bars": (_without("bars"), "bars"),
    "missing seed": (_without("seed"), "seed"),
    "missing track": (_without("track"), "track"),
    "empty track list": (_recipe(track=[]), "track"),
    "missing instrument": (_without("instrument", 1), "instrument"),
    "missing gain": (_without("gain", 1), "gain"),
    "missing pattern": (_without("pattern", 1), "pattern"),
    "missing notes": (_without("notes", 5), "notes"),
    "gain above 1": (_with_track(2, gain=1.5), "gain"),
    "gain below 0": (_with_track(2, gain=-0.1), "gain"),
    "pan out of range": (_with_track(2, pan=2), "pan"),
    "section past the end": (_with_track(3, sections=[[1, 3]]), "sections"),
    "section before bar 1": (_with_track(3, sections=[[0, 1]]), "sections"),
    "section backwards": (_with_track(3, sections=[[2, 1]]), "sections"),
    "section not a pair": (_with_track(3, sections=[[1]]), "sections"),
    "sections empty": (_with_track(3, sections=[]), "sections"),
    "unknown song key": (_recipe(tempo=120), "tempo"),
    "unknown track key": (_with_track(0, volume=0.5), "volume"),
}


@pytest.mark.parametrize("name", sorted(BAD_RECIPES))
def test_bad_recipe_raises_file_format_error_naming_the_key(name: str) -> None:
    recipe, key = BAD_RECIPES[name]
    with pytest.raises(FileFormatError) as caught:
        synth.render(recipe, source="songs/demo/recipe.toml")
    message = str(caught.value)
    assert f"'{key}'" in message
    assert message.startswith("songs/demo/recipe.toml")
    with pytest.raises(FileFormatError):
        synth.beat_times_s(recipe)


def test_a_recipe_that_is_not_a_table_is_refused() -> None:
    with pytest.raises(FileFormatError):
        synth.render(["bpm", 120])  # type: ignore[arg-type]


_JUNK = st.one_of(st.none(), st.booleans(), st.integers(-5, 40), st.floats(allow_nan=True),
                  st.text(max_size=20), st.lists(st.integers(-2, 5), max_size=3))


@settings(max_examples=100, deadline=None)
@given(song=st.dictionaries(st.sampled_from(["bpm", "bars", "beats_per_bar", "seed",
                                             "sample_rate", "extra"]), _JUNK),
       track=st.dictionaries(st.sampled_from(["instrument", "gain", "pan", "pattern", "notes",
                                              "sections"]),
                             st.one_of(_JUNK, st.sampled_from(synth.INSTRUMENTS))))
def test_junk_recipes_raise_only_file_format_error(song: dict, track: dict) -> None:
    """Parsing never lets a ValueError, KeyError or TypeError escape to the player."""
    recipe = {"bpm": 120.0, "bars": 2, "seed": 1, **song, "track": [track]}
    try:
        synth.beat_times_s(recipe)
    except FileFormatError:
        pass


def test_write_ogg_survives_a_whole_song(tmp_path):
    # A minute and more in one go once crashed libsndfile's Vorbis encoder (segfault).
    import subprocess
    import sys

    script = ("import numpy as np; from clonemotion.songs.synth import write_ogg; "
              "x = np.random.default_rng(0).standard_normal((44100 * 70, 2)) * 0.1; "
              f"write_ogg({str(tmp_path / 'long.ogg')!r}, x, 44100)")
    subprocess.run([sys.executable, "-c", script], check=True)
    info = soundfile.info(str(tmp_path / "long.ogg"))
    assert info.frames == 44100 * 70 and info.channels == 2
