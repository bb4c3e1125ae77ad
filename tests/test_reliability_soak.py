"""Soak (issue 12, item 4): the headless cabinet for simulated minutes — attract loops, demo
plays, coin-ups and games of synthetic dancers — with offscreen rendering at 320x180
(scripts/soak.py; its long run is 24 simulated hours): after a warm-up, resident memory grows
by less than 5 MB, and no file descriptor or GL object is left behind."""

from __future__ import annotations

import tracemalloc
from pathlib import Path

import numpy as np

from clonemotion.tracking.c3d import write_marker_c3d
from clonemotion.tracking.frame import MarkerFrame
from tests.project_scripts import load

ROOT = Path(__file__).resolve().parents[1]


SOAK = load("soak")


def test_simulated_minutes_of_the_cabinet_leak_no_memory_fds_or_gl_objects(tmp_path):
    figures = SOAK.soak(0.1, render_every=60, game_every_min=2.5, warmup_min=3.5,
                        songs_per_credit=1, offered=("first-steps",), folder=tmp_path)
    assert SOAK.problems(figures) == []
    assert figures["games"] >= 2 and figures["results"] >= 2  # games were played
    assert figures["pictures"] >= 300  # and drawn
    assert figures["gl_objects_warm"] > 0  # the count sees the renderer's objects


def test_the_checks_see_growth_in_memory_fds_and_gl_objects():
    figures = {"rss_peak_growth_mb": 5.5, "fds_warm": 20, "fds_end": 21, "fds_before": 9,
               "fds_after_close": 9, "gl_objects_warm": 57, "gl_objects_end": 58}
    found = SOAK.problems(figures)
    assert len(found) == 3
    assert "resident memory grew 5.5 MB" in found[0]


def test_writing_a_recording_keeps_nothing_behind():
    """Found by the soak: ezc3d kept a copy of every file's camera masks (336 bytes a frame;
    3.6 MB a 3-minute play) for the life of the process."""
    rng = np.random.default_rng(0)
    frames = [MarkerFrame(k / 60, rng.random((5, 3)), np.ones(5, bool)) for k in range(3000)]
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "markers.c3d"
        tracemalloc.start()
        try:
            write_marker_c3d(path, frames, 60.0, frame_times=True)
            first = tracemalloc.get_traced_memory()[0]
            for _ in range(4):
                write_marker_c3d(path, frames, 60.0, frame_times=True)
            grown = tracemalloc.get_traced_memory()[0] - first
        finally:
            tracemalloc.stop()
    assert grown < 100_000, f"{grown} bytes kept after four more files"
