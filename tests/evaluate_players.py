"""Constructed players for the evaluation tests: a bundled song retargeted onto a body, its
chart, and takes of the synthetic dancer at 120 Hz in music time."""

from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from clonemotion.evaluate import Chart, build_chart
from clonemotion.kinematics import Body
from clonemotion.motion import Motion
from clonemotion.retarget import retarget
from clonemotion.songs import Song, load_song
from clonemotion.songs.derived import reference_motion, song_contacts
from clonemotion.tracking.synthetic import perform

SONGS = Path(__file__).resolve().parents[1] / "songs"
SONG_IDS = ("first-steps", "neon-shuffle", "thunder-stomp")
TRACKER_HZ = 120.0
# Not the 1.72 m the songs were made on: the chart must be the player's.
STATURE_M = 1.62


@dataclass(frozen=True)
class Setup:
    song: Song
    motion: Motion
    chart: Chart

    @property
    def duration_s(self) -> float:
        return self.motion.duration_s


@functools.cache
def setup(song_id: str) -> Setup:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        song = load_song(SONGS / song_id, check_media=False)
    reference = reference_motion(song)
    motion = retarget(reference, Body.from_stature(STATURE_M),
                      song_contacts(song, reference)).motion
    return Setup(song, motion, build_chart(motion, offset_s=song.offset_s, labels=song.labels))


def take(setup: Setup, dance: Setup | None = None, seed: int = 0, **options
         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The five markers of a player following ``dance`` (this song's when None) through
    ``setup``'s song: times in music time, markers and visibility (``perform``'s options)."""
    dance = dance or setup
    t_s = np.arange(0.0, setup.duration_s, 1.0 / TRACKER_HZ)
    delay = options.pop("delay_s", 0.0)
    if callable(delay):
        music = setup.song.offset_s
        options["delay_s"] = lambda t: delay(t + music)
    else:
        options["delay_s"] = delay
    markers, visible = perform(dance.motion, t_s, seed=seed, **options)
    return t_s + setup.song.offset_s, markers, visible


def late_between(start_s: float, end_s: float, base_s: float = 0.05, extra_s: float = 0.4):
    """A delay that grows smoothly by ``extra_s`` over a second from ``start_s`` (music time)
    and shrinks back over the second before ``end_s``: a player who falls behind, then
    catches up."""
    def delay(t_s: np.ndarray) -> np.ndarray:
        return base_s + extra_s * np.clip(t_s - start_s, 0, 1) * np.clip(end_s - t_s, 0, 1)
    return delay
