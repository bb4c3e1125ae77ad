"""A recorded play filmed: the pictures the cabinet would have shown, at a steady frame rate,
rendered offscreen (``clonemotion replay --frames DIR`` or ``--video FILE``).

The session is fed the recording's frames up to each picture's time, exactly as the live play
fed them (the same Session, the same order), so the film's last pictures — the results screen —
show the result the replay gives. Time is music time; the film runs from the stretch's start
(less a lead-in) to its end, then holds the results screen for ``results_s``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from clonemotion.game.states import LEAD_IN_S, Dance
from clonemotion.render.view import FrameView, FrameViewer
from clonemotion.tracking.frame import MarkerFrame


@dataclass(frozen=True)
class Filmed:
    """What was filmed: the play's result, and how many pictures of play and of results."""

    result: object
    play_pictures: int
    results_pictures: int


def film_play(dance: Dance, frames: Sequence[MarkerFrame],
              render: Callable[[FrameView], np.ndarray],
              write: Callable[[np.ndarray], None], *, fps: float = 30.0,
              viewer: FrameViewer | None = None, results_s: float = 4.0,
              lead_in_s: float = LEAD_IN_S) -> Filmed:
    """Film ``dance`` (its session not yet fed) as ``frames`` play it: ``render`` makes each
    picture of a view, ``write`` keeps it."""
    if not fps > 0:
        raise ValueError(f"fps must be positive, got {fps}")
    viewer = viewer or FrameViewer()
    session = dance.session
    start_s = dance.start_s - lead_in_s * dance.speed
    end_s = max(dance.end_s, frames[-1].t_s if frames else dance.end_s)
    times = start_s + np.arange(int(np.floor((end_s - start_s) * fps / dance.speed)) + 1) \
        * dance.speed / fps
    fed = 0
    for k, music_t_s in enumerate(times):
        while fed < len(frames) and frames[fed].t_s <= music_t_s:
            session.feed(frames[fed])
            fed += 1
        shown = Dance(dance.song, dance.motion, session, float(music_t_s), dance.speed,
                      dance.calibration, dance.start_s, dance.end_s)
        write(render(viewer.play_frame(shown, k / fps)))
    for frame in frames[fed:]:
        session.feed(frame)
    result = session.finish()
    held = int(round(results_s * fps))
    for k in range(held):
        write(render(viewer.results_frame(result, session, dance.song.title,
                                          (len(times) + k) / fps)))
    return Filmed(result, len(times), held)
