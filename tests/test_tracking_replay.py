"""Replaying recordings (clonemotion.tracking.replay): the recorded pace on an injected clock,
as fast as possible in chunks, C3D files with a marker map, and files that cannot be replayed."""

from __future__ import annotations

import numpy as np
import pytest

from clonemotion.errors import TrackerError
from clonemotion.tracking import MarkerFrame
from clonemotion.tracking.c3d import MarkerRecording, write_marker_c3d
from clonemotion.tracking.replay import ReplaySource
from clonemotion.tracking.source import MarkerSource

TENNIS_MAP = ("head=LFHD+RFHD+LBHD+RBHD,left_hand=LFIN,right_hand=RFIN,left_foot=LANK,"
              "right_foot=RANK")


class FakeClock:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


def recording(frames: int = 20, rate_hz: float = 10.0) -> MarkerRecording:
    stance = np.array([[0, 1.7, 0], [-.3, 1, 0], [.3, 1, 0], [-.1, .1, 0], [.1, .1, 0]])
    positions = stance + np.arange(frames)[:, None, None] * [0.01, 0, 0]
    visible = np.ones((frames, 5), bool)
    visible[3, 1] = False
    positions[3, 1] = np.nan
    labels = {"head": ("head",), "left_hand": ("left_hand",), "right_hand": ("right_hand",),
              "left_foot": ("left_foot",), "right_foot": ("right_foot",)}
    return MarkerRecording(np.arange(frames) / rate_hz, positions, visible, rate_hz, labels, "y")


def test_paced_replay_follows_the_clock_from_open():
    clock = FakeClock()
    source = ReplaySource(recording(), paced=True, clock=clock)
    assert isinstance(source, MarkerSource)
    assert source.poll() == []  # not open yet
    clock.now += 5.0  # time before open does not count
    source.open()
    assert [f.sequence for f in source.poll()] == [0]
    clock.now += 0.25
    frames = source.poll()
    assert [f.sequence for f in frames] == [1, 2] and frames[1].t_s == pytest.approx(0.2)
    clock.now += 0.05
    assert [f.sequence for f in source.poll()] == [3]  # due at 0.3 s exactly
    assert source.poll() == [] and not source.finished
    clock.now += 100.0
    rest = source.poll()
    assert [f.sequence for f in rest] == list(range(4, 20)) and source.finished
    assert source.poll() == []


def test_fast_replay_gives_everything_or_chunks_with_gaps_kept():
    fast = ReplaySource(recording(), paced=False)
    fast.open()
    frames = fast.poll()
    assert len(frames) == 20 and fast.finished and all(isinstance(f, MarkerFrame)
                                                      for f in frames)
    assert not frames[3].visible[1] and np.isnan(frames[3].positions_m[1]).all()
    chunked = ReplaySource(recording(), paced=False, chunk=8)
    chunked.open()
    assert [len(chunked.poll()) for _ in range(4)] == [8, 8, 4, 0]
    chunked.open()  # open again: from the start
    assert chunked.poll()[0].sequence == 0
    with pytest.raises(ValueError):
        ReplaySource(recording(), paced=False, chunk=0)


def test_a_recorded_c3d_replays_the_frames_that_were_written(tmp_path):
    take = recording()
    path = tmp_path / "play.c3d"
    write_marker_c3d(path, [take.frame(k) for k in range(take.frame_count)], take.rate_hz)
    source = ReplaySource(path, paced=False)
    assert source.recording is None and "play.c3d" in source.name
    source.open()
    frames = source.poll()
    replayed = np.stack([f.positions_m for f in frames])
    np.testing.assert_allclose(replayed, take.positions_m, atol=1e-6)
    np.testing.assert_array_equal(np.stack([f.visible for f in frames]), take.visible)
    assert source.recording.rate_hz == 10.0


def test_a_missing_file_fails_at_open_naming_it(tmp_path):
    missing = ReplaySource(tmp_path / "gone.c3d", paced=True)
    with pytest.raises(TrackerError, match="gone.c3d: no such file"):
        missing.open()
    assert missing.poll() == [] and not missing.finished


def test_a_file_ezc3d_cannot_read_fails_at_open_naming_it(corpus):
    sgi = corpus / "c3d" / "format-suite" / "sgi_int.c3d"
    if not sgi.is_file():
        pytest.skip(f"{sgi} is not in this copy of the corpus")
    with pytest.raises(TrackerError, match="sgi_int.c3d: cannot be read as C3D"):
        ReplaySource(sgi, paced=False).open()


def test_the_real_tennis_serve_replays_at_50_hz_with_a_marker_map(corpus):
    path = corpus / "c3d" / "kinematics_tennis_serve.c3d"
    if not path.is_file():
        pytest.skip(f"{path} is not in this copy of the corpus")
    clock = FakeClock()
    source = ReplaySource(path, paced=True, clock=clock, marker_map=TENNIS_MAP)
    source.open()
    clock.now += 1.0
    frames = source.poll()
    assert len(frames) == 51  # samples 0..50 are due after one second at 50 Hz
    heights = frames[0].positions_m[:, 1]
    assert heights[0] > 1.4 and heights[3:].max() < 0.2  # Y up: head high, ankles low
