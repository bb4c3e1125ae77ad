"""Practice: after a song, the stretch the top advice points at, slow and then at full speed.

The plan is data for the cabinet: each step is a music-time range, a speed and what it is for.
A step is played by an ordinary :class:`~clonemotion.game.session.Session` over that range (the
same judging); the clock plays the music at the step's speed (time-stretched, or a click track),
so the Session still sees music time.
"""

from __future__ import annotations

from dataclasses import dataclass

from clonemotion.evaluate import Chart, Result
from clonemotion.evaluate.score import clock, sections

SLOW = 0.5
LEAD_IN_S = 1.0


@dataclass(frozen=True)
class PracticeStep:
    """Play ``start_s``..``end_s`` of the song (music time) at ``speed``; ``title`` says why."""

    start_s: float
    end_s: float
    speed: float
    title: str


def practice_plan(result: Result, chart: Chart) -> tuple[PracticeStep, ...]:
    """The steps to practise the stretch of the top piece of advice: at half speed, then at full
    speed. None when there is nothing to practise (no advice, or the tracker's own)."""
    advice = next((item for item in result.advice if item.kind in ("timing", "posture")), None)
    if advice is None:
        return ()
    song_start, song_end = float(chart.reference.t_s[0]), float(chart.reference.t_s[-1])
    cuts = sections(song_start, song_end + 1e-9, chart.labels)
    start_s, end_s, label = next((cut for cut in cuts if cut[0] <= advice.time_s < cut[1]),
                                 cuts[-1])
    start_s = max(song_start, start_s - LEAD_IN_S)
    end_s = min(song_end, end_s)
    what = f"the {label}" if label else f"{clock(start_s)}-{clock(end_s)}"
    return (PracticeStep(start_s, end_s, SLOW, f"Slowly: {what}"),
            PracticeStep(start_s, end_s, 1.0, f"Now at full speed: {what}"))
