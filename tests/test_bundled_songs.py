"""The songs that ship in songs/: original, playable, made by their committed recipes, with
the intra-body contacts retargeting must keep."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
import soundfile

from clonemotion.cli import main
from clonemotion.kinematics import GAME_JOINTS
from clonemotion.motion import read_bvh
from clonemotion.songs import SongList, load_song
from clonemotion.songs.choreo import load_choreography
from clonemotion.songs.synth import render

SONGS = Path(__file__).resolve().parents[1] / "songs"
BUNDLED = SongList.load(SONGS).ids()


def test_three_listed_songs_of_a_minute_or_more_at_different_tempos():
    songs = [load_song(SONGS / song_id) for song_id in BUNDLED]
    assert len(songs) >= 3
    assert len({song.bpm for song in songs}) == len(songs)
    assert len({song.difficulty for song in songs}) == len(songs)
    for song in songs:
        assert song.motion_duration_s >= 60.0 and song.music_duration_s >= 60.0
        for part in ("music", "choreography"):
            assert song.credits[part].startswith("Original")
            assert song.licence[part] == "CC-BY-4.0"


def test_songs_check_passes_on_the_bundled_songs(capsys):
    assert main(["songs", "--folder", str(SONGS), "check"]) == 0
    assert f"{len(BUNDLED)} songs ok, 0 with errors" in capsys.readouterr().out


@pytest.mark.parametrize("song_id", BUNDLED)
def test_motion_is_what_the_choreography_compiles_to(song_id):
    compiled = load_choreography(SONGS / song_id / "choreo.toml")
    shipped = read_bvh(SONGS / song_id / "motion.bvh", unit="cm").motion
    assert shipped.fps == compiled.fps and shipped.frame_count == compiled.frame_count
    np.testing.assert_allclose(shipped.positions_m, compiled.positions_m, atol=1e-6)


@pytest.mark.parametrize("song_id", BUNDLED)
def test_music_is_what_the_recipe_renders(song_id):
    folder = SONGS / song_id
    rendered, rate = render(tomllib.loads((folder / "music.toml").read_text()))
    shipped, shipped_rate = soundfile.read(folder / "music.ogg", dtype="float32")
    assert shipped_rate == rate and shipped.shape == rendered.shape
    # Vorbis is lossy: the waveforms match closely, not exactly.
    correlation = np.corrcoef(shipped[:, 0], rendered[:, 0])[0, 1]
    assert correlation > 0.95


def touches(song_id: str) -> list[tuple[float, str, str]]:
    """(beat, joint, target) of every touch the choreography asks for, phrases played out."""
    from clonemotion.songs.choreo import key_entries

    document = tomllib.loads((SONGS / song_id / "choreo.toml").read_text())
    return [(entry["beat"], joint, target) for _, entry in key_entries(None, document)
            for joint, target in entry.get("touch", [])]


def test_the_dances_hold_claps_hands_on_shoulders_and_hands_on_knees():
    kinds = set()
    for song_id in BUNDLED:
        for _, joint, target in touches(song_id):
            kinds.add((joint.split("_")[1], target.split("_")[1]))
    assert {("hand", "hand"), ("hand", "shoulder"), ("hand", "knee")} <= kinds


@pytest.mark.parametrize("song_id", BUNDLED)
def test_touches_are_contacts_in_the_shipped_motion(song_id):
    song = load_song(SONGS / song_id)
    motion = read_bvh(song.motion_file, unit="cm").motion
    positions = motion.positions_m
    found = touches(song_id)
    assert found
    gaps = []
    for beat, joint, target in found:
        # A beat falls between two frames (at 140 bpm a beat is 25.7 frames): take the nearer.
        frame = int(round(beat * 60.0 / song.bpm * motion.fps))
        gap = np.linalg.norm(positions[frame, GAME_JOINTS.index(joint)]
                             - positions[frame, GAME_JOINTS.index(target)])
        assert gap < 0.05, f"{song_id}: {joint} misses {target} by {gap:.3f} m at beat {beat}"
        gaps.append(gap)
    assert np.median(gaps) < 0.015
