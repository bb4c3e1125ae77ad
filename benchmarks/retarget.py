"""Retargeting a 3-minute reference at 60 fps (the bundled First Steps danced three times over,
cut to 180 s) onto a body 0.8 times its size, with all its contacts.

Figures: ``retarget_3min_60fps.first_steps``: the retargeting itself, contacts given (they are
kept in the song's cache), s — the goal is ≤ 0.3 s (the paper: "a few seconds on a PC");
``retarget_per_frame`` (µs) and ``retarget_per_contact`` (ms), the same time per frame and per
contact; ``contact_detection_3min_60fps``: finding the contacts once, s.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from benchmarks.common import SONGS_FOLDER, Figure, best_time_s
from clonemotion.kinematics import Body
from clonemotion.motion import Motion
from clonemotion.retarget import detect_contacts, retarget
from clonemotion.songs.choreo import load_choreography


def three_minutes(song: str = "first-steps") -> Motion:
    """A bundled song's dance repeated and cut to 180 s."""
    dance = load_choreography(SONGS_FOLDER / song / "choreo.toml")
    frames = int(180 * dance.fps)
    times = -(-frames // dance.frame_count)
    return Motion(dance.skeleton, dance.fps,
                  np.tile(dance.root_positions_m, (times, 1))[:frames],
                  np.tile(dance.local_quats, (times, 1, 1))[:frames])


def run(corpus: Path) -> list[Figure]:
    reference = three_minutes()
    body = Body.from_stature(0.8 * 1.72)
    contacts = detect_contacts(reference)
    detect_s = best_time_s(lambda: detect_contacts(reference), repeats=3)
    retarget_s = best_time_s(lambda: retarget(reference, body, contacts), repeats=5)
    return [
        Figure("retarget_3min_60fps.first_steps", retarget_s, "s"),
        Figure("retarget_per_frame.first_steps", retarget_s / reference.frame_count * 1e6, "us"),
        Figure("retarget_per_contact.first_steps", retarget_s / len(contacts) * 1e3, "ms"),
        Figure("contact_detection_3min_60fps.first_steps", detect_s, "s"),
    ]
