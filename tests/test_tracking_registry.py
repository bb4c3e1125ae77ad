"""Sources by name from the settings, the labeling wrapped around point-cloud sources,
`clonemotion record` and `clonemotion doctor` (against a simulated USB bus and fake probes)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import usb.core

from clonemotion.cli import main
from clonemotion.config import parse_config
from clonemotion.errors import ConfigError, TrackerError
from clonemotion.tracking import doctor, registry, usbproto
from clonemotion.tracking.frame import MarkerFrame
from clonemotion.tracking.natnet import NatNetSource
from clonemotion.tracking.source import PointCloud, SourceStatus, StatusEvent
from clonemotion.tracking.usb import UsbTrackerSource
from clonemotion.tracking.usbproto import ReportType
from tests.fake_usb import FakeBackend, FakeTracker

SONGS = Path(__file__).resolve().parents[1] / "songs"
# The five markers of a player standing as for calibration, device millimetres (Y up).
STANDING_MM = np.array([[0, 1700, 0], [-300, 1000, 0], [300, 1000, 0], [-100, 80, 0],
                        [100, 80, 0]], float)


def settings(text: str = ""):
    return parse_config(text, "cabinet.toml")


# --- choosing sources ------------------------------------------------------------------------

def test_usb_is_built_from_the_settings_behind_the_labeling():
    config = settings("[tracker]\nsource = 'usb'\nusb_vendor_id = 0x1234\n"
                      "usb_product_id = 0x4242\nusb_serial = 'CM-9'\nrate_hz = 200\n"
                      "[labeling]\nconfirm_frames = 7\nnoise_mm = 5.0\n")
    source = registry.make_source(config)
    assert source.name == "usb (labelled)"
    inner = source.source
    assert isinstance(inner, UsbTrackerSource)
    assert (inner.vendor_id, inner.product_id, inner.serial, inner.rate_hz) == (
        0x1234, 0x4242, "CM-9", 200)
    assert source.labeler.rate_hz == 200
    assert source.labeler.options.confirm_frames == 7  # the [labeling] settings reach it
    assert source.labeler.options.noise_m == pytest.approx(0.005)


def test_natnet_is_built_from_the_settings():
    config = settings("[tracker]\nsource = 'natnet'\nnatnet_server = '10.0.0.5'\n"
                      "natnet_multicast = ''\nnatnet_data_port = 3000\n"
                      "marker_map = { head = 'Player:HeadTop', left_foot = 'rigidbody:3' }\n"
                      "registration = [1, 0, 0, 0, 0, 0, 1, 0, 0, -1, 0, 0.5]\n")
    source = registry.make_source(config)
    assert isinstance(source, NatNetSource)
    assert (source.server, source.multicast, source.data_port) == ("10.0.0.5", "", 3000)
    assert sorted(source.picks) == [0, 3]
    np.testing.assert_array_equal(source._translation_m, [0, 0, 0.5])


def test_replay_plays_the_configured_c3d_through_the_marker_map(corpus, tmp_path):
    take = corpus / "c3d" / "kinematics_tennis_serve.c3d"
    if not take.is_file():
        pytest.skip("the corpus lacks the tennis serve take")
    config_file = tmp_path / "cabinet.toml"
    config_file.write_text(
        f"[tracker]\nsource = 'replay'\nreplay_file = '{take}'\nmarker_map = {{ "
        "head = 'LFHD+RFHD+LBHD+RBHD', left_hand = 'LFIN', right_hand = 'RFIN', "
        "left_foot = 'LANK', right_foot = 'RANK' }\n")
    from clonemotion.config import load_config

    now = [0.0]
    source = registry.open_source(load_config(config_file), clock=lambda: now[0])
    now[0] = 0.5  # the take is 50 Hz: 26 samples are due
    frames = [i for i in source.poll() if isinstance(i, MarkerFrame)]
    source.close()
    assert len(frames) == 26 and all(f.visible.all() for f in frames)
    head, feet = frames[0].positions_m[0], frames[0].positions_m[3:]
    assert head[1] > feet[:, 1].max() + 1.0  # Y up: the head well above the ankles


def test_a_replay_map_that_does_not_fit_the_file_fails_at_open(corpus, tmp_path):
    take = corpus / "c3d" / "kinematics_tennis_serve.c3d"
    if not take.is_file():
        pytest.skip("the corpus lacks the tennis serve take")
    config = settings(f"[tracker]\nsource = 'replay'\nreplay_file = '{take}'\n")
    with pytest.raises(TrackerError, match="cannot replay"):
        registry.open_source(config)  # the file has no labels called head, left_hand, ...


@pytest.mark.parametrize("text, name, phrase", [
    ("", "camera", "run `clonemotion calibrate cameras`"),
    ("", "synthetic", "--song"),
    ("", "replay", "tracker.replay_file"),
    ("", "kinect", "unknown tracker source"),
    ("[tracker]\nsource = 'natnet'\n", None, "marker_map is empty"),
])
def test_sources_that_cannot_be_built_say_why(text, name, phrase):
    with pytest.raises(TrackerError, match=phrase):
        registry.make_source(settings(text), name)


@pytest.mark.parametrize("text, phrase", [
    ("[tracker]\nsource = 'webcam'\n", "must be one of"),
    ("[tracker]\nregistration = [1, 0, 0]\n", "12 numbers"),
    ("[tracker]\nregistration = [2, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0]\n", "rotation"),
    ("[tracker]\nregistration = [-1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0]\n", "determinant"),
    ("[tracker]\nnatnet_multicast = '10.0.0.1'\n", "multicast address"),
    ("[tracker]\nnatnet_interface = 'eth0'\n", "IPv4 address"),
    ("[tracker]\nmarker_map = { nose = 'A:1' }\n", "unknown marker"),
    ("[tracker]\nusb_product_id = 70000\n", "between 0 and 65535"),
])
def test_bad_tracker_settings_are_refused(text, phrase):
    with pytest.raises(ConfigError, match=phrase):
        settings(text)


def drain(source, count: int, timeout_s: float = 3.0) -> list:
    items: list = []
    deadline = time.monotonic() + timeout_s
    while sum(isinstance(i, MarkerFrame) for i in items) < count:
        assert time.monotonic() < deadline, f"timed out; got {items}"
        source.source.wait(0.05)
        items += source.poll()
    return items


def test_point_clouds_from_the_usb_tracker_come_out_labelled_and_registered():
    rng = np.random.default_rng(3)
    tracker = FakeTracker(product_id=0x4242)
    for sequence in range(20):
        order = rng.permutation(5)
        tracker.feed(usbproto.encode_report(
            ReportType.POINTS_F32_MM, sequence, sequence * 8333,
            points_mm=STANDING_MM[order] + [0, 0, 2.0 * sequence]))
    lift = "[tracker]\nusb_product_id = 0x4242\n" \
           "registration = [1, 0, 0, 0, 0, 1, 0, 0.25, 0, 0, 1, 0]\n"
    source = registry.open_source(settings(lift), backend=FakeBackend(tracker))
    try:
        items = drain(source, 20)
    finally:
        source.close()
    frames = [i for i in items if isinstance(i, MarkerFrame)]
    assert len(frames) == 20
    assert not any(isinstance(i, PointCloud) for i in items)
    last = frames[-1]
    assert last.visible.all()
    expected = STANDING_MM / 1000 + [0, 0.25, 0.038]
    # Each marker is the right point, lifted by the registration. (The reports arrive in one
    # burst, so host times are bunched and the labeling's filtered z lags the 2 mm steps.)
    distances = np.linalg.norm(last.positions_m[:, None] - expected[None], axis=2)
    assert list(distances.argmin(axis=1)) == [0, 1, 2, 3, 4]
    np.testing.assert_allclose(last.positions_m[:, :2], expected[:, :2], atol=1e-3)


def test_frames_with_marker_ids_pass_the_labeling_unchanged():
    tracker = FakeTracker(product_id=0x4242)
    tracker.feed(usbproto.encode_report(ReportType.POINTS_F32_MM, 0, 0,
                                        points_mm=STANDING_MM[[4, 0]], marker_ids=[4, 0]))
    source = registry.open_source(settings("[tracker]\nusb_product_id = 0x4242\n"),
                                  backend=FakeBackend(tracker))
    try:
        (frame,) = [i for i in drain(source, 1) if isinstance(i, MarkerFrame)]
    finally:
        source.close()
    assert list(frame.visible) == [True, False, False, False, True]
    np.testing.assert_allclose(frame.positions_m[4], STANDING_MM[4] / 1000)


# --- recording -------------------------------------------------------------------------------

class ScriptedSource:
    """A source that delivers one scripted batch per poll and advances a fake clock."""

    name = "scripted"

    def __init__(self, batches, clock) -> None:
        self.batches, self.clock = list(batches), clock

    def open(self) -> None:
        pass

    def poll(self):
        self.clock[0] += 0.1
        return self.batches.pop(0) if self.batches else []

    def wait(self, timeout_s: float) -> bool:
        return bool(self.batches)

    def close(self) -> None:
        pass


def frame_at(t_s: float, k: int) -> MarkerFrame:
    return MarkerFrame(t_s + 100.0, STANDING_MM / 1000, np.ones(5, bool), source_t_s=t_s,
                       sequence=k)


def test_collect_keeps_frames_passes_status_events_and_stops_on_the_clock():
    now = [0.0]
    event = StatusEvent(0.0, SourceStatus.LOST, "gone")
    source = ScriptedSource([[frame_at(0.00, 0), event], [frame_at(0.01, 1)],
                             [frame_at(0.02, 2)], [frame_at(0.03, 3)], [frame_at(0.04, 4)]],
                            now)
    seen = []
    frames = registry.collect(source, 0.25, clock=lambda: now[0], on_status=seen.append)
    assert [f.sequence for f in frames] == [0, 1, 2]  # the clock passed 0.25 s after 3 polls
    assert seen == [event]


def test_ctrl_c_ends_the_collection_and_keeps_what_arrived():
    now = [0.0]

    class Interrupted(ScriptedSource):
        def poll(self):
            if not self.batches:
                raise KeyboardInterrupt
            return super().poll()

    source = Interrupted([[frame_at(0.0, 0)], [frame_at(0.01, 1)]], now)
    frames = registry.collect(source, None, clock=lambda: now[0])
    assert [f.sequence for f in frames] == [0, 1]


def test_the_rate_comes_from_the_source_stamps_and_lost_frames_stay_gaps():
    frames = [frame_at(k / 100, k) for k in (0, 1, 2, 5, 6)]
    assert registry.sample_rate_hz(frames) == 100.0
    grid = registry.on_grid(frames, 100.0)
    assert len(grid) == 7
    assert [bool(f.visible.all()) for f in grid] == [True, True, True, False, False, True, True]
    assert grid[3].t_s == pytest.approx(frames[0].t_s + 0.03)


def test_record_writes_the_synthetic_dancer_as_c3d(tmp_path, capsys):
    from clonemotion.tracking.c3d import read_marker_c3d

    out = tmp_path / "take.c3d"
    code = main(["record", "--out", str(out), "--seconds", "0.3", "--source", "synthetic",
                 "--song", "first-steps", "--folder", str(SONGS)])
    assert code == 0, capsys.readouterr().err
    recording = read_marker_c3d(out, up="y")
    assert recording.rate_hz == 120.0
    assert 30 <= recording.frame_count <= 40
    assert recording.visible.all()
    head_height = recording.positions_m[:, 0, 1]
    assert (head_height > 1.0).all()  # the head, not some other marker, is in the head column
    assert "wrote" in capsys.readouterr().out


def test_record_dances_the_song_on_a_body_of_the_height_asked_and_says_it(tmp_path, capsys):
    from clonemotion.tracking.c3d import read_marker_c3d

    heads = {}
    for height in ("1.50", "1.90"):
        out = tmp_path / f"take-{height}.c3d"
        assert main(["record", "--out", str(out), "--seconds", "0.2", "--source", "synthetic",
                     "--song", "first-steps", "--folder", str(SONGS), "--height", height]) == 0
        assert f"the synthetic dancer is {height} m tall" in capsys.readouterr().err
        heads[height] = np.median(read_marker_c3d(out, up="y").positions_m[:, 0, 1])
    assert heads["1.90"] - heads["1.50"] == pytest.approx(0.40, abs=0.04)


def test_record_says_when_the_dance_ends_before_the_seconds_asked(tmp_path, capsys):
    from tests.songs_fixtures import make_song

    song = make_song(tmp_path)  # 3 s of dance
    assert main(["record", "--out", str(tmp_path / "take.c3d"), "--seconds", "3.5",
                 "--source", "synthetic", "--song", str(song)]) == 0
    assert "the source stopped after 3.0 s, before the 3.5 s asked" in capsys.readouterr().err


@pytest.mark.parametrize("argv, phrase", [
    (["--source", "camera"], "run `clonemotion calibrate cameras`"),
    (["--seconds", "-1"], "positive number"),
    (["--source", "synthetic", "--height", "1.6"], "give --song too"),
])
def test_record_errors_are_one_line(tmp_path, capsys, argv, phrase):
    code = main(["record", "--out", str(tmp_path / "x.c3d")] + argv)
    err = capsys.readouterr().err
    assert code == 1 and phrase in err and err.count("\n") == 1
    assert not (tmp_path / "x.c3d").exists()


# --- doctor ----------------------------------------------------------------------------------

def test_doctor_lists_trackers_cameras_audio_and_settings():
    config = settings("[tracker]\nsource = 'usb'\nusb_product_id = 0x4242\n"
                      "usb_serial = 'CM-2'\n")
    backend = FakeBackend(FakeTracker(product_id=0x4242, serial="CM-1"),
                          FakeTracker(product_id=0x4242, serial="CM-2"),
                          FakeTracker(vendor_id=0x0483, product_id=0x5740))
    lines = doctor.diagnose(config, usb_backend=backend,
                            cameras=lambda: ["camera 0: 640x480 at 60 fps"],
                            audio_outputs=lambda: [])
    text = "\n".join(lines)
    assert lines[0] == "tracker source: usb"
    assert "tracker.usb_product_id = 0x4242" in text
    assert "USB devices of vendor 1209: 2" in text
    marked = [line for line in lines if "<- the configured tracker" in line]
    assert len(marked) == 1 and "serial CM-2" in marked[0]
    assert "0483" not in text
    assert "cameras:\n  camera 0: 640x480 at 60 fps" in text
    assert "audio outputs: none found" in text


def test_doctor_says_when_the_tracker_is_absent_and_when_libusb_is_missing(monkeypatch):
    lines = doctor.diagnose(settings(), usb_backend=FakeBackend(), cameras=lambda: [],
                            audio_outputs=lambda: ["Speakers"])
    assert any("is not plugged in" in line for line in lines)
    assert any("play the demo" in line for line in lines)  # the default source is auto

    def no_backend(**_):
        raise usb.core.NoBackendError("No backend available")

    monkeypatch.setattr(usb.core, "find", no_backend)
    lines = doctor.diagnose(settings(), cameras=lambda: [], audio_outputs=lambda: [])
    assert any("install libusb-1.0" in line for line in lines)


def test_a_failing_probe_is_a_line_not_a_traceback():
    def broken():
        raise RuntimeError("driver crashed")

    lines = doctor.diagnose(settings(), usb_backend=FakeBackend(), cameras=broken,
                            audio_outputs=broken)
    assert "cameras: cannot look (driver crashed)" in lines
    assert "audio outputs: cannot look (driver crashed)" in lines


def test_the_doctor_command_runs(capsys, monkeypatch):
    monkeypatch.setattr(doctor, "list_cameras", lambda: [])
    monkeypatch.setattr(doctor, "list_audio_outputs", lambda: ["Dummy"])
    assert main(["doctor"]) == 0
    out = capsys.readouterr().out
    assert "tracker source:" in out and "audio outputs:\n  Dummy" in out


def test_the_doctor_reports_a_wrong_setting_and_still_looks_at_the_devices(tmp_path, capsys,
                                                                          monkeypatch):
    monkeypatch.setattr(doctor, "list_cameras", lambda: [])
    monkeypatch.setattr(doctor, "list_audio_outputs", lambda: ["Dummy"])
    monkeypatch.setattr("clonemotion.tracking.usb.find_trackers", lambda vendor, backend: [])
    config = tmp_path / "cabinet.toml"
    config.write_text('[tracker]\nsource = "usbb"\nusb_vendor_id = 0x1234\n'
                      '[audio]\nmusic_volume = "loud"\n')
    assert main(["--config", str(config), "doctor"]) == 1
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("settings: ") and "tracker.source" in lines[0]
    assert lines[1].startswith("settings: ") and "audio.music_volume" in lines[1]
    assert lines[2] == "  the checks below take the default for each setting that is wrong"
    assert "tracker source: auto" in lines  # the wrong one at its default
    assert "USB devices of vendor 1234: none found" in lines  # the right one kept
    assert "audio outputs:" in lines and "  Dummy" in lines


def test_the_doctor_reads_the_replay_sources_recording(tmp_path):
    from clonemotion.body.calibrate import calibration_pose
    from clonemotion.kinematics import Body
    from clonemotion.tracking.c3d import write_marker_c3d

    missing = settings('[tracker]\nsource = "replay"\nreplay_file = "nowhere.c3d"\n')
    lines = doctor.diagnose(missing, usb_backend=FakeBackend(), cameras=list,
                            audio_outputs=list)
    assert any(line.startswith("replay file: cannot be played: ") and "nowhere.c3d" in line
               for line in lines)
    unset = doctor.replay_lines(settings('[tracker]\nsource = "replay"\n'))
    assert unset == ["replay file: cannot be played: the replay source plays a C3D file: set "
                     "tracker.replay_file"]
    take = tmp_path / "take.c3d"
    seen = np.ones(5, dtype=bool)
    _, standing = calibration_pose(Body.from_stature(1.7))
    write_marker_c3d(take, [MarkerFrame(k / 100, standing, seen) for k in range(50)], 100.0)
    found = doctor.replay_lines(settings(f'[tracker]\nsource = "replay"\n'
                                         f'replay_file = "{take}"\n'))
    assert found == [f"replay file: {take}: 50 frames at 100 Hz, 0.5 s"]


def test_auto_opens_the_usb_tracker_when_one_is_plugged_in():
    backend = FakeBackend(FakeTracker())
    source = registry.open_source(settings(), backend=backend)
    try:
        assert source.name == "usb (labelled)"
    finally:
        source.close()


def test_auto_with_no_tracker_says_what_each_said_and_offers_the_demo():
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:  # a free port, silent
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    config = settings(f"[tracker]\nnatnet_data_port = {port}\nnatnet_multicast = ''\n"
                      "natnet_interface = '127.0.0.1'\n"
                      "marker_map = { head = 'P:1', left_hand = 'P:2', right_hand = 'P:3',"
                      " left_foot = 'P:4', right_foot = 'P:5' }\n")
    with pytest.raises(TrackerError) as caught:
        registry.open_source(config, backend=FakeBackend(), probe_s=0.1)
    text = str(caught.value)
    assert text.startswith("no tracker answered (usb: ")
    assert "natnet: no frame from Motive within 0.1 s" in text
    assert 'tracker.source = "synthetic"' in text
