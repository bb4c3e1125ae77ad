"""Fault injection (issue 12, item 1): whole plays through the real-time host with a USB
tracker unplugged and replugged, frozen, stalling and sending garbage, and a NatNet stream
losing, reordering and blacking out, a camera freezing (scripts/faults.py; its long run is 200
schedules). The game never crashes, says the tracker's state while it is blind, judges nothing
it did not see, reconnects within a second of the replug and ends the song with a result."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from clonemotion.evaluate.judge import Tier
from tests.project_scripts import load

ROOT = Path(__file__).resolve().parents[1]


FAULTS = load("faults")


@pytest.fixture(scope="module")
def venue(tmp_path_factory):
    return FAULTS.make_venue(tmp_path_factory.mktemp("faults") / "venue")


def test_seeded_fault_schedules_never_crash_the_play_and_end_the_song():
    report = FAULTS.run(10, seed=12, max_blind_s=1.0)
    assert report["problems"] == []
    assert report["replugs"] >= 2  # the schedules did unplug the tracker
    assert report["reconnect_max_s"] <= FAULTS.RECONNECT_LIMIT_S
    assert report["flashes_unseen"] > 0 and report["flashes_judged"] > 0


def _unplugged_play(venue):
    schedule = FAULTS.Schedule("usb", (FAULTS.Fault("unplug", 3.0, 1.5),), seed=1)
    return FAULTS.play(venue, schedule)


@pytest.fixture(scope="module")
def unplugged(venue):
    return _unplugged_play(venue)


def test_an_unplugged_tracker_is_said_reconnected_and_its_blind_keys_unseen(unplugged):
    record = unplugged
    assert FAULTS.check_play(record) == []
    assert record.finished and record.result is not None
    statuses = [status.value for _, status, _ in record.statuses]
    assert statuses[:4] == ["connected", "lost", "reconnecting", "connected"]
    assert record.counters["reconnects"] == 1
    start = record.entered_s + 3.0
    shown_while_out = [shown for t, shown in record.shown if start + 0.1 < t < start + 1.5]
    assert shown_while_out and all(shown_while_out)
    assert not record.shown[-1][1]  # and gone by the end
    blind = [f for f in record.flashes
             if start - record.zero_s <= f.t_s - record.window_s
             and f.t_s + record.window_s <= start + 1.5 - record.zero_s]
    assert blind and all(f.tier is Tier.UNSEEN for f in blind)


def test_the_check_sees_a_blind_key_judged_a_missing_status_and_a_slow_reconnect(unplugged):
    record = unplugged
    blind = next(f for f in record.flashes if f.tier is Tier.UNSEEN)
    missed = dataclasses.replace(record, flashes=tuple(
        dataclasses.replace(f, tier=Tier.MISS) if f is blind else f for f in record.flashes))
    assert any("blind, was judged Miss" in p for p in FAULTS.check_play(missed))
    quiet = dataclasses.replace(record, shown=[(t, False) for t, _ in record.shown])
    assert any("no tracker status on the screen" in p for p in FAULTS.check_play(quiet))
    late = dataclasses.replace(record, replugs=[r - 1.5 for r in record.replugs])
    assert any("not connected again within 1 s" in p for p in FAULTS.check_play(late))
    crashed = dataclasses.replace(record, error="Traceback ...\nKeyError: 'x'\n")
    assert "raised KeyError" in FAULTS.check_play(crashed)[0]


def test_a_frozen_camera_is_said_and_its_blind_keys_unseen(venue):
    """One of two cameras stops delivering for 1.6 s mid-song (its driver blocked in a read):
    triangulation has one view, the markers are lost, the camera source says so after its
    second of silence, and the song ends normally."""
    schedule = FAULTS.Schedule("camera", (FAULTS.Fault("freeze", 3.0, 1.6, 0.001),), seed=4)
    record = FAULTS.play(venue, schedule)
    assert FAULTS.check_play(record) == []
    lost = [detail for _, status, detail in record.statuses if status.value == "lost"]
    assert len(lost) == 1 and "sent no frame" in lost[0]
    assert any(f.tier is Tier.UNSEEN for f in record.flashes)
    assert record.finished
