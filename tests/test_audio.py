"""The sound: the mixer (and its silent stand-in), the music player's position and its
system-clock continuation, the time-stretch, the sound bites and the director's diffing of
frames.

pygame.mixer is process-wide: every test that opens it does so through the ``mixer`` fixture,
which opens and closes it (SDL's ``dummy`` driver: it runs like a device, in real time, and
makes no sound). Tests that need another driver run in a subprocess. Times are explicit host
times (``now_s``): nothing here sleeps.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from concurrent.futures import Future
from pathlib import Path

import numpy as np
import pytest

from clonemotion.audio import AudioDirector, MusicPlayer, SoundBank, doctor_lines, open_mixer
from clonemotion.audio.mixer import INTERFACE_CHANNEL, JUDGEMENT_CHANNEL, Mixer, silent_mixer
from clonemotion.audio.music import decode_section
from clonemotion.audio.sounds import (
    JUDGEMENTS,
    PEAK,
    SOUND_NAMES,
    judgement_sound,
    synthesise,
    to_int16,
)
from clonemotion.audio.stretch import time_stretch
from clonemotion.config import Config, defaults
from clonemotion.errors import AudioError
from clonemotion.render.view import DanceView, FlashMark, FrameView

ROOT = Path(__file__).resolve().parents[1]
SONGS = ROOT / "songs"
MUSIC = SONGS / "first-steps" / "music.ogg"
RATE = 44100
needs_music = pytest.mark.skipif(not MUSIC.is_file(), reason="the bundled song is absent")


def settings(**changes) -> Config:
    values = dict(defaults().items())
    values.update({name.replace("__", "."): value for name, value in changes.items()})
    return Config(values, None)


@pytest.fixture
def mixer(monkeypatch):
    """pygame.mixer open on SDL's dummy driver, closed after the test."""
    monkeypatch.setenv("SDL_AUDIODRIVER", "dummy")
    opened = open_mixer(defaults())
    assert opened.available, opened.problem
    yield opened
    opened.close()


# -- the mixer ---------------------------------------------------------------------------------

def test_the_mixer_opens_in_the_game_s_format_with_the_settings(mixer):
    import pygame

    assert pygame.mixer.get_init() == (44100, -16, 2)
    assert mixer.problem is None
    assert mixer.buffer_samples == 1024 and math.isclose(mixer.buffer_s, 1024 / 44100)
    assert pygame.mixer.music.get_volume() == pytest.approx(0.8, abs=1 / 128)
    assert any("sound works" in line for line in doctor_lines(defaults(), mixer))


NO_DEVICE = r"""
import json
from clonemotion.audio import AudioDirector, MusicPlayer, doctor_lines, open_mixer
from clonemotion.config import defaults
mixer = open_mixer(defaults())
player = MusicPlayer(mixer)
player.play("songs/first-steps/music.ogg", 15.0, now_s=100.0)
director = AudioDirector(mixer, "songs", defaults(), player=player)
print(json.dumps({"available": mixer.available, "problem": mixer.problem,
                  "positions": [player.position_s(t) for t in (100.0, 101.5, 103.0)],
                  "playing": player.playing, "status": list(director.status()),
                  "doctor": doctor_lines(defaults())}))
"""


def test_without_a_sound_device_the_game_runs_silent_on_the_system_clock():
    env = {**os.environ, "SDL_AUDIODRIVER": "nonexistent", "PYGAME_HIDE_SUPPORT_PROMPT": "1"}
    done = subprocess.run([sys.executable, "-c", NO_DEVICE], env=env, cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["available"] is False
    assert result["problem"].startswith("no sound device")
    assert "nonexistent" in result["problem"] and "system clock" in result["problem"]
    assert result["positions"] == [0.0, 1.5, 3.0]
    assert result["playing"] is True
    assert result["status"] == ["no sound: running on the system clock"]
    assert any("no sound device" in line for line in result["doctor"])


def test_a_silent_mixer_plays_no_sound_and_says_why():
    quiet = silent_mixer(defaults(), "no sound device: test")
    assert SoundBank(quiet).play("coin") is False
    with pytest.raises(KeyError, match="no sound 'bell'"):
        SoundBank(quiet).play("bell")
    assert doctor_lines(defaults(), quiet)[-1] == "audio: no sound device: test"


# -- the music's position ----------------------------------------------------------------------

@needs_music
def test_the_music_plays_from_its_start_and_its_position_is_the_mixer_s(mixer):
    import pygame

    player = MusicPlayer(mixer)
    player.play(MUSIC, 15.0, now_s=50.0)
    assert pygame.mixer.music.get_busy()
    assert player.playing and not player.on_system_clock and player.failed is None
    assert player.length_s == pytest.approx(65.75 - 15.0, abs=0.01)
    position = player.position_s(50.0)
    assert 0.0 <= position < 0.5  # the mixer's own count since play, not the host time given
    player.stop()
    assert not player.playing and player.position_s(60.0) == position


@needs_music
def test_a_song_after_a_fade_out_starts_at_once(mixer):
    import time

    import pygame

    player = MusicPlayer(mixer)
    player.play(MUSIC, 15.0, now_s=0.0)
    player.fade_out(2000)
    began = time.perf_counter()
    player.play(SONGS / "neon-shuffle" / "music.ogg", 20.0, now_s=0.1)
    assert time.perf_counter() - began < 0.2  # SDL_mixer would wait for the fade's 2 s
    assert pygame.mixer.music.get_busy() and player.playing


@needs_music
def test_a_mixer_that_fails_mid_song_continues_on_the_system_clock_without_a_jump(mixer):
    import pygame

    player = MusicPlayer(mixer)
    player.play(MUSIC, 15.0, now_s=10.0)
    last = player.position_s(10.2)
    pygame.mixer.quit()  # the device is gone: pygame raises from now on
    assert player.position_s(10.7) == pytest.approx(last + 0.5)
    assert player.position_s(12.2) == pytest.approx(last + 2.0)
    assert player.on_system_clock and player.playing
    assert "system clock" in player.failed and not mixer.available
    director = AudioDirector(mixer, SONGS, defaults(), player=player)
    assert director.status() == ("no sound: running on the system clock",)


class ScriptedMusic:
    """pygame.mixer.music's part the player uses, reporting the positions given."""

    def __init__(self, positions_ms):
        self.positions_ms = list(positions_ms)
        self.calls = []

    def load(self, *args):
        self.calls.append(("load",) + args)

    def play(self, **options):
        self.calls.append(("play", options))

    def set_volume(self, volume):
        self.calls.append(("volume", volume))

    def get_pos(self):
        return self.positions_ms.pop(0)

    def stop(self):
        self.calls.append(("stop",))

    def fadeout(self, ms):
        self.calls.append(("fadeout", ms))


def _working() -> Mixer:
    return Mixer(True, None, 1024, 0.8, 0.6)


BUFFER_S = 1024 / RATE


@needs_music
def test_the_position_is_the_mixer_s_count_less_the_buffer_going_out():
    player = MusicPlayer(_working(), ScriptedMusic([5, 23, 30, 1000]))
    player.play(MUSIC, 15.0, now_s=0.0)
    assert player.position_s(0.005) == 0.0  # before the first buffer is taken: nothing heard
    assert player.position_s(0.006) == 0.0  # the first taken: its start goes out
    assert player.position_s(0.013) == pytest.approx(0.030 - BUFFER_S)
    assert player.position_s(0.99) == pytest.approx(1.0 - BUFFER_S)


@needs_music
def test_music_that_stops_before_its_end_is_a_failure_continued_from_where_it_was():
    music = ScriptedMusic([100, 250, -1])
    player = MusicPlayer(_working(), music)
    player.play(MUSIC, 15.0, now_s=0.0)
    assert music.calls[:2] == [("load", str(MUSIC)), ("play", {"start": 15.0, "fade_ms": 0})]
    assert player.position_s(0.1) == pytest.approx(0.1 - BUFFER_S)
    assert player.position_s(0.25) == pytest.approx(0.25 - BUFFER_S)
    # continued from where it was at 0.25 s, on the host's clock
    assert player.position_s(0.3) == pytest.approx(0.3 - BUFFER_S)
    assert player.failed.startswith("the music stopped at 0.2 s of 50.8 s")
    assert player.on_system_clock and player.playing


@needs_music
def test_music_that_plays_to_its_end_runs_on_for_the_tail_without_a_failure():
    player = MusicPlayer(_working(), ScriptedMusic([700, -1]))
    player.play(MUSIC, 65.0, now_s=0.0)  # the last 0.75 s of the file
    assert player.position_s(0.7) == pytest.approx(0.7 - BUFFER_S)
    assert player.position_s(0.9) == pytest.approx(0.9 - BUFFER_S)
    assert player.failed is None and not player.playing  # over: the tail is the clock's


def test_music_that_does_not_decode_runs_on_the_system_clock_saying_what_to_do(tmp_path):
    broken = tmp_path / "music.ogg"
    broken.write_bytes(b"not an ogg file" * 10)
    player = MusicPlayer(_working(), ScriptedMusic([]))
    player.play(broken, 0.0, now_s=5.0)
    assert str(broken) in player.failed and "songs check" in player.failed
    assert player.position_s(6.25) == 1.25


def test_the_player_refuses_impossible_requests():
    player = MusicPlayer(_working(), ScriptedMusic([]))
    with pytest.raises(ValueError, match="speed"):
        player.play(MUSIC, 0.0, 0.0, now_s=0.0)
    with pytest.raises(ValueError, match="from_s"):
        player.play(MUSIC, -1.0, now_s=0.0)


@needs_music
def test_a_practice_section_plays_time_stretched_to_one_over_the_speed(mixer):
    import pygame

    player = MusicPlayer(mixer)
    player.prepare(MUSIC, 15.0, 0.5, until_s=16.5)  # in the background, during the lead-in
    player.play(MUSIC, 15.0, 0.5, now_s=0.0, until_s=16.5)
    assert player.failed is None and pygame.mixer.music.get_busy()
    assert player.length_s == pytest.approx(3.0, abs=1 / RATE)


@needs_music
def test_a_section_is_decoded_to_the_sample(tmp_path):
    import soundfile

    whole, _ = soundfile.read(MUSIC, dtype="float32", always_2d=True)
    section = decode_section(MUSIC, 15.0, 16.0, 1.0, RATE)
    assert np.array_equal(section, to_int16(whole[15 * RATE:16 * RATE]))
    low = tmp_path / "low.ogg"  # a mono file at 22.05 kHz: resampled, made stereo
    soundfile.write(low, whole[:RATE * 2:2, 0], RATE // 2, format="OGG", subtype="VORBIS")
    assert decode_section(low, 0.5, 1.5, 1.0, RATE).shape == (RATE, 2)
    with pytest.raises(AudioError, match="songs check"):
        decode_section(tmp_path / "none.ogg", 0.0, None, 0.5, RATE)


# -- the time-stretch --------------------------------------------------------------------------

@pytest.mark.parametrize("speed", [0.5, 0.75, 1.5])
def test_time_stretch_keeps_the_pitch_and_lasts_one_over_the_speed(speed):
    t = np.arange(2 * RATE) / RATE
    tone = np.stack([0.5 * np.sin(2 * np.pi * 440.0 * t),
                     0.3 * np.sin(2 * np.pi * 1250.0 * t)], axis=1)
    stretched = time_stretch(tone, speed, RATE)
    assert stretched.shape == (round(2 * RATE / speed), 2)
    middle = stretched[len(stretched) // 4: 3 * len(stretched) // 4]
    for channel, (freq, amplitude) in enumerate(((440.0, 0.5), (1250.0, 0.3))):
        spectrum = np.abs(np.fft.rfft(middle[:, channel] * np.hanning(len(middle))))
        peak_hz = np.argmax(spectrum) * RATE / len(middle)
        assert abs(peak_hz - freq) <= RATE / len(middle)
        assert np.sqrt(np.mean(middle[:, channel] ** 2)) == pytest.approx(
            amplitude / np.sqrt(2), rel=0.03)


def test_time_stretch_at_speed_one_is_the_input():
    samples = np.random.default_rng(3).uniform(-1, 1, (5000, 2)).astype(np.float32)
    assert np.array_equal(time_stretch(samples, 1.0), samples)
    with pytest.raises(ValueError, match="speed"):
        time_stretch(samples, 0.0)


# -- the sound bites ---------------------------------------------------------------------------

def _pitch_hz(samples: np.ndarray) -> float:
    mono = samples[:, 0]
    spectrum = np.abs(np.fft.rfft(mono, 8 * len(mono)))
    return float(np.argmax(spectrum) * RATE / (8 * len(mono)))


def test_the_judgement_sounds_are_short_and_rise_with_the_judgement():
    pitches = []
    for tier in JUDGEMENTS:
        samples = synthesise(judgement_sound(tier))
        assert samples.shape[1] == 2 and len(samples) < 0.5 * RATE
        pitches.append(_pitch_hz(samples))
    assert pitches == sorted(pitches, reverse=True)  # Perfect highest, Miss lowest
    assert pitches[-1] < 250.0 < pitches[-2]
    assert judgement_sound("Unseen") is None


@pytest.mark.parametrize("name", SOUND_NAMES)
def test_every_sound_peaks_below_full_scale_and_starts_and_ends_quietly(name):
    samples = synthesise(name)
    assert np.abs(samples).max() == pytest.approx(PEAK, abs=1e-6)
    assert np.abs(samples[:2]).max() < 0.05 and np.abs(samples[-2:]).max() < 0.05
    assert len(samples) < 5 * RATE


def test_sounds_play_on_their_own_channels(mixer):
    import pygame

    bank = SoundBank(mixer)
    assert bank.play("judge_perfect") and bank.play("menu_move")
    assert pygame.mixer.Channel(JUDGEMENT_CHANNEL).get_busy()
    assert pygame.mixer.Channel(INTERFACE_CHANNEL).get_busy()


# -- the director ------------------------------------------------------------------------------

class RecordingPlayer:
    """A MusicPlayer's calls, with a position that runs at host speed from each play."""

    def __init__(self):
        self.calls = []
        self.failed = None
        self.on_system_clock = False
        self.started_s = None

    def prepare(self, path, from_s=0.0, speed=1.0, until_s=None):
        self.calls.append(("prepare", Path(path).parent.name, from_s, speed, until_s))

    def play(self, path, from_s=0.0, speed=1.0, *, now_s, until_s=None, fade_in_ms=0):
        self.calls.append(("play", Path(path).parent.name, from_s, speed, until_s, fade_in_ms,
                           now_s))
        self.started_s = now_s

    def position_s(self, now_s):
        return 0.0 if self.started_s is None else now_s - self.started_s

    def fade_out(self, ms):
        self.calls.append(("fade_out", ms))
        self.started_s = None

    def device_lost(self, message, now_s):
        self.calls.append(("device_lost", now_s))

    @property
    def playing(self):
        return self.started_s is not None

    def use(self, mixer):
        self.calls.append(("use", mixer.available))

    def close(self):
        pass


class RecordingSounds:
    def __init__(self):
        self.played = []
        self.tracks = []

    def play(self, name):
        self.played.append(name)
        return True

    def play_track(self, samples):
        self.tracks.append(samples)
        self.played.append("track")
        return True

    def stop_track(self):
        self.played.append("stop_track")

    def use(self, mixer):
        self.played.append("use")


FIGURE = np.zeros((22, 3), np.float32)


def mark(marker, tier, age_s):
    return FlashMark(marker, FIGURE[0], (1.0, 1.0, 1.0), tier, tier, age_s)


def dance(music_t_s, *, start_s=0.0, end_s=60.0, speed=1.0, flashes=(), song="first-steps"):
    return DanceView(song, song, "CloneMotion", music_t_s, start_s, end_s, speed, FIGURE, None,
                     None, (), tuple(flashes), (True,) * 5, 0.0, 0, True)


def frame(state, now_s, dance_view=None, **screen):
    return FrameView(state, now_s, {"state": state, "credits": "", **screen}, dance_view, None,
                     None, ())


def director(config=None):
    player, sounds = RecordingPlayer(), RecordingSounds()
    music = {song: SONGS / song / "music.ogg" for song in ("first-steps", "neon-shuffle")}
    return AudioDirector(_working(), music, config or defaults(), player=player,
                         sounds=sounds), player, sounds


def test_the_wheel_previews_the_song_at_rest_and_moves_and_chooses_with_sounds():
    audio, player, sounds = director()
    preview = {"song": "neon-shuffle", "from_s": 20.0, "length_s": 12.0}
    timeline = [frame("select", 0.0, index=0, preview=None),
                frame("select", 0.1, index=1, preview=None),
                frame("select", 0.4, index=1, preview=preview),
                frame("select", 0.5, index=1, preview=preview),
                frame("select", 1.0, index=0, preview=None),
                frame("select", 1.3, index=0, preview={**preview, "song": "first-steps"}),
                frame("play", 2.0, dance(-2.0))]
    for view in timeline:
        audio.update(view, view.now_s)
    assert sounds.played == ["menu_move", "menu_move", "menu_select"]
    assert player.calls == [("play", "neon-shuffle", 20.0, 1.0, None, 600, 0.4),
                            ("fade_out", 250),
                            ("play", "first-steps", 20.0, 1.0, None, 600, 1.3),
                            ("fade_out", 250)]


def test_a_preview_loops_after_its_length_with_a_rest():
    audio, player, _ = director()
    preview = {"song": "first-steps", "from_s": 15.0, "length_s": 12.0}
    for now in (0.0, 6.0, 11.9, 12.0, 13.9, 14.0):
        audio.update(frame("select", now, index=0, preview=preview), now)
    assert player.calls == [("play", "first-steps", 15.0, 1.0, None, 600, 0.0),
                            ("fade_out", 1000),
                            ("play", "first-steps", 15.0, 1.0, None, 600, 14.0)]


def test_a_play_s_music_starts_when_its_countdown_ends_and_stops_with_the_dance():
    audio, player, _ = director()
    assert audio.clock_position_s(9.0) is None
    audio.update(frame("play", 10.0, dance(-2.0)), 10.0)
    assert audio.clock_position_s(10.5) is None  # the lead-in: the host's clock
    audio.update(frame("play", 11.98, dance(-0.02)), 11.98)
    assert player.calls == []
    audio.update(frame("play", 12.01, dance(0.01)), 12.01)
    assert player.calls == [("play", "first-steps", 0.0, 1.0, None, 0, 12.01)]
    assert audio.clock_position_s(13.0) == pytest.approx(0.99)  # the player's position
    assert audio.music_position_s(13.0) == audio.clock_position_s(13.0)
    audio.update(frame("results", 75.0), 75.0)
    assert player.calls[-1] == ("fade_out", 250)
    assert audio.clock_position_s(75.1) is None


def test_the_music_starts_the_latency_offset_before_the_dance_heard():
    audio, player, _ = director(lambda: settings(plays__offset_ms=40))  # the cabinet's, live
    audio.update(frame("play", 10.0, dance(-2.0)), 10.0)
    audio.update(frame("play", 11.95, dance(-0.05)), 11.95)
    assert player.calls == []
    audio.update(frame("play", 11.97, dance(-0.03)), 11.97)
    assert player.calls == [("play", "first-steps", 0.0, 1.0, None, 0, 11.97)]


def test_practice_prepares_its_stretched_section_in_the_lead_in_and_each_step_restarts():
    audio, player, _ = director()
    slow = dict(start_s=20.0, end_s=30.0, speed=0.5)
    audio.update(frame("practice", 0.0, dance(19.0, **slow)), 0.0)  # 1 s of music: 2 s
    assert player.calls == [("prepare", "first-steps", 20.0, 0.5, 31.5)]
    audio.update(frame("practice", 2.0, dance(20.0, **slow)), 2.0)
    assert player.calls[-1] == ("play", "first-steps", 20.0, 0.5, 31.5, 0, 2.0)
    assert audio.clock_position_s(4.0) == pytest.approx(2.0)  # music time 20 + 0.5 * 2
    full = dict(start_s=20.0, end_s=30.0, speed=1.0)
    audio.update(frame("practice", 25.0, dance(18.0, **full)), 25.0)  # the next step
    audio.update(frame("practice", 27.0, dance(20.0, **full)), 27.0)
    assert player.calls[2:] == [("fade_out", 250), ("play", "first-steps", 20.0, 1.0, None, 0,
                                                    27.0)]


def test_the_same_stretch_begun_again_restarts_its_music():
    audio, player, _ = director()
    full = dict(start_s=20.0, end_s=30.0, speed=1.0)
    for now, music_t in ((0.0, 18.0), (2.0, 20.0), (13.0, 31.0), (13.1, 18.0), (15.1, 20.0)):
        audio.update(frame("practice", now, dance(music_t, **full)), now)
    assert player.calls == [("play", "first-steps", 20.0, 1.0, None, 0, 2.0), ("fade_out", 250),
                            ("play", "first-steps", 20.0, 1.0, None, 0, 15.1)]


def test_one_judgement_sound_per_key_posture_the_best_of_its_marks():
    audio, _, sounds = director()
    audio.update(frame("play", 0.0, dance(5.0)), 0.0)
    key = [mark("head", "Miss", 0.01), mark("left_hand", "Perfect", 0.01),
           mark("right_hand", "Good", 0.01), mark("left_foot", "Unseen", 0.01)]
    audio.update(frame("play", 0.02, dance(5.02, flashes=key)), 0.02)
    assert sounds.played == ["judge_perfect"]
    older = [mark(m.marker, m.tier, m.age_s + 0.02) for m in key]
    audio.update(frame("play", 0.04, dance(5.04, flashes=older)), 0.04)
    assert sounds.played == ["judge_perfect"]  # the same flashes, older: no sound again
    later = [mark(m.marker, m.tier, m.age_s + 0.5) for m in key]
    audio.update(frame("play", 0.54, dance(5.54, flashes=later + [
        mark("head", "OK", 0.004), mark("left_hand", "Miss", 0.004)])), 0.54)
    assert sounds.played == ["judge_perfect", "judge_ok"]
    audio.update(frame("play", 1.2, dance(6.2, flashes=[mark("head", "Unseen", 0.0)])), 1.2)
    assert sounds.played == ["judge_perfect", "judge_ok"]  # nothing seen: nothing heard


def test_judgements_at_half_speed_are_told_apart_by_the_music_time_they_were_made_at():
    audio, _, sounds = director()
    slow = dict(start_s=20.0, end_s=30.0, speed=0.5)
    audio.update(frame("practice", 0.0, dance(21.0, **slow)), 0.0)
    audio.update(frame("practice", 0.1, dance(21.05, **slow,
                                              flashes=[mark("head", "Good", 0.05)])), 0.1)
    audio.update(frame("practice", 0.2, dance(21.1, **slow,
                                              flashes=[mark("head", "Good", 0.15)])), 0.2)
    assert sounds.played == ["judge_good"]


def test_flashes_already_shown_when_a_dance_appears_make_no_sound():
    audio, _, sounds = director()
    audio.update(frame("play", 0.0, dance(5.0, flashes=[mark("head", "Perfect", 0.3)])), 0.0)
    audio.update(frame("play", 0.1, dance(5.1, flashes=[mark("head", "Perfect", 0.4)])), 0.1)
    assert sounds.played == []


def test_the_attract_loop_is_heard_only_in_the_rounds_the_setting_allows():
    audio, player, sounds = director()
    demo = dance(3.0)
    timeline = [frame("attract", 0.0, screen="logo", sound=True, round=0),
                frame("attract", 1.0, screen="logo", sound=True, round=0),
                frame("attract", 30.0, dance(0.0), screen="demo", sound=True, round=0),
                frame("attract", 33.0, dance(3.0, flashes=[mark("head", "Good", 0.0)]),
                      screen="demo", sound=True, round=0),
                frame("attract", 100.0, screen="logo", sound=False, round=1),
                frame("attract", 130.0, demo, screen="demo", sound=False, round=1),
                frame("attract", 131.0, dance(4.0, flashes=[mark("head", "Good", 0.0)]),
                      screen="demo", sound=False, round=1),
                frame("attract", 200.0, screen="logo", sound=True, round=2)]
    for view in timeline:
        audio.update(view, view.now_s)
    assert sounds.played == ["attract_jingle", "judge_good", "attract_jingle"]
    assert player.calls == [("play", "first-steps", 0.0, 1.0, None, 0, 30.0),
                            ("fade_out", 250)]
    assert audio.clock_position_s(131.5) is None  # the demo left at the logo


def test_a_silent_attract_demo_still_has_a_clock():
    audio, player, _ = director()
    audio.update(frame("attract", 30.0, dance(2.0), screen="demo", sound=False, round=1), 30.0)
    assert audio.clock_position_s(31.0) == pytest.approx(3.0)  # the demo's time, on the host's
    assert player.calls == []


def test_coins_starts_and_menus_sound_on_what_the_screens_show():
    audio, _, sounds = director()
    timeline = [frame("attract", 0.0, screen="logo", sound=False, round=0,
                      credits="CREDITS 0  1/2"),
                frame("attract", 1.0, screen="logo", sound=False, round=0, credits="CREDIT 1"),
                frame("attract", 2.0, screen="logo", sound=False, round=0, credits="CREDIT 1"),
                frame("attract", 3.0, screen="logo", sound=False, round=0,
                      credits="CREDIT 1  1/2"),
                frame("calibration", 4.0, credits="CREDITS 0  1/2"),
                frame("operator", 5.0, page="menu", title="Operator menu", cursor=0),
                frame("operator", 5.5, page="menu", title="Operator menu", cursor=1),
                frame("operator", 6.0, page="choice", title="Coin mode", index=0),
                frame("operator", 6.5, page="choice", title="Coin mode", index=1),
                frame("name_entry", 7.0, name="A", position=0),
                frame("name_entry", 7.5, name="B", position=0),
                frame("name_entry", 8.0, name="BA", position=1),
                frame("game_over", 9.0, credits="CREDIT 1"),
                frame("select", 9.5, index=0, preview=None, credits="CREDITS 0")]
    for view in timeline:
        audio.update(view, view.now_s)
    assert sounds.played == ["coin", "coin", "start", "menu_move", "menu_select", "menu_move",
                             "menu_move", "menu_select", "start"]


def test_the_sync_calibration_s_click_is_made_whole_on_the_page_s_beats():
    audio, _, sounds = director()
    click = {"first_beat_s": 12.0, "period_s": 0.5, "beats": 36, "count_in": 4}
    for now, taps in ((10.0, 0), (10.5, 0), (14.0, 1), (14.5, 2)):
        audio.update(frame("operator", now, page="sync", title="Sync calibration", click=click,
                           taps=taps, beat=int((now - 12.0) // 0.5), index=0), now)
    assert sounds.played == ["track"]  # no menu sound on the taps
    track = sounds.tracks[0]
    lead = round(2.0 * RATE) - 512  # the first beat 2 s on, made half a 1024 buffer early
    assert len(track) == lead + round(36 * 0.5 * RATE)
    loud = np.flatnonzero(np.abs(track[:, 0]) > 0.01)
    assert 0 <= loud[0] - lead < RATE // 1000  # (within its 1 ms attack)
    beats = loud[np.concatenate([[True], np.diff(loud) > RATE // 10])]
    # a period apart, to the sample (the louder first-of-four click crosses the threshold a
    # sample sooner)
    assert len(beats) == 36 and np.abs(np.diff(beats) - RATE // 2).max() <= 1
    audio.update(frame("operator", 15.0, page="menu", title="Operator menu", cursor=3), 15.0)
    assert sounds.played == ["track", "stop_track", "menu_select"]


def test_the_sound_bank_plays_a_made_up_track(mixer):
    import pygame

    bank = SoundBank(mixer)
    assert bank.play_track(np.zeros((RATE, 2), np.float32))
    assert pygame.mixer.get_busy()
    bank.stop_track()


def test_the_director_reports_what_the_operator_needs():
    audio, player, _ = director()
    assert audio.status() == ()
    player.failed, player.on_system_clock = "the sound stopped (boom); ...", True
    assert audio.status() == ("music failed: running on the system clock",)
    assert any("last song: the sound stopped" in line for line in audio.doctor_lines())
    audio.device_lost(3.0)
    assert player.calls[-1] == ("device_lost", 3.0)
    quiet, _, _ = director()
    quiet.mixer = silent_mixer(defaults(), "no sound device: gone; the game runs on the "
                                           "system clock")
    assert quiet.status() == ("no sound: running on the system clock",)
    assert quiet.doctor_lines()[-1] == ("audio: no sound device: gone; the game runs on the "
                                        "system clock")


def test_without_sound_the_attract_loop_tries_the_mixer_again_between_songs():
    tries = []

    def reopen(config):
        tries.append(len(tries))
        return _working() if len(tries) == 2 else silent_mixer(config, "no sound device: x")

    def at_once(work, *args):  # the worker thread, done by the next frame
        done = Future()
        done.set_result(work(*args))
        return done

    player, sounds = RecordingPlayer(), RecordingSounds()
    audio = AudioDirector(silent_mixer(defaults(), "no sound device: x"), SONGS, defaults(),
                          player=player, sounds=sounds, reopen=reopen, submit=at_once)
    timeline = [frame("attract", 0.0, screen="logo", sound=True, round=0),
                frame("attract", 29.0, screen="how_to_play", sound=True, round=0),
                frame("play", 30.0, dance(-1.0)),
                frame("attract", 31.0, screen="logo", sound=True, round=0),
                frame("attract", 61.0, dance(1.0), screen="demo", sound=True, round=0),
                frame("attract", 62.0, screen="high_scores", sound=True, round=0),
                frame("attract", 62.1, screen="high_scores", sound=True, round=0)]
    for view in timeline[:-1]:
        audio.update(view, view.now_s)
    assert tries == [0, 1]  # at 31 s (still silent) and at 62 s: never in a song or the demo
    assert not audio.mixer.available  # taken at the next frame, once the worker is done
    audio.update(timeline[-1], 62.1)
    assert audio.mixer.available and audio.status() == ()
    assert ("use", True) in player.calls and "use" in sounds.played


def test_a_mixer_opened_again_plays_the_sounds(monkeypatch):
    import pygame

    monkeypatch.setenv("SDL_AUDIODRIVER", "dummy")
    audio = AudioDirector(silent_mixer(defaults(), "no sound device: x"), SONGS, defaults())
    try:
        for now in (0.0, 30.0):
            audio.update(frame("attract", now, screen="logo", sound=True, round=0), now)
        audio._reopening.result(timeout=10)  # the worker thread's open
        audio.update(frame("attract", 30.1, screen="logo", sound=True, round=0), 30.1)
        assert audio.mixer.available and audio.sounds.play("coin")
        assert pygame.mixer.Channel(INTERFACE_CHANNEL).get_busy()
    finally:
        audio.close()
        audio.mixer.close()


def test_a_song_without_music_is_danced_on_the_system_clock_and_reported():
    player, sounds = RecordingPlayer(), RecordingSounds()
    audio = AudioDirector(_working(), lambda song_id: None, defaults(), player=player,
                          sounds=sounds)
    audio.update(frame("play", 0.0, dance(-1.0)), 0.0)
    audio.update(frame("play", 1.5, dance(0.5)), 1.5)
    assert player.calls == []
    assert audio.clock_position_s(2.0) == pytest.approx(1.0)
    assert audio.status() == ("no music for first-steps: running on the system clock",)
    assert "audio: first-steps: no music file found" in audio.doctor_lines()


@needs_music
def test_the_director_finds_the_music_in_a_songs_folder(mixer):
    audio = AudioDirector(mixer, SONGS, defaults())
    audio.update(frame("play", 0.0, dance(0.0)), 0.0)
    assert audio.player.playing and audio.player.path == MUSIC
    audio.close()
