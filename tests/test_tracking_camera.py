"""The camera source: frames to point clouds, grouping of several cameras by time, the reduced
one-camera mode, cameras that do not open or stop delivering, and a rendered video file
recorded end to end by `clonemotion record`."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from clonemotion.cli import main
from clonemotion.config import parse_config
from clonemotion.errors import TrackerError
from clonemotion.tracking import registry
from clonemotion.tracking.camera import (
    REDUCED_NOTE,
    CameraSource,
    FolderReader,
    FrameGrouper,
    Shot,
    make_reader,
)
from clonemotion.tracking.source import PointCloud, SourceStatus, StatusEvent
from tests.camera_scenes import cabinet_cameras, look_at, render

BODY = np.array([[0.0, 1.7, 0.0], [-0.5, 1.1, -0.1], [0.45, 1.2, -0.2], [-0.15, 0.08, 0.0],
                 [0.15, 0.08, 0.05]])


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


class FakeReader:
    """Frames from a list; ``fail_after`` reads it fails (a live camera unplugged), and
    ``reopen_fails`` times it refuses to open again."""

    def __init__(self, images, *, live=True, fail_after=None, reopen_fails=0, size=(640, 480),
                 fps=60.0, opens=True, cycle=False):
        self.images, self.live, self.fail_after = list(images), live, fail_after
        self.reopen_fails, self.size, self.fps, self.opens = reopen_fails, size, fps, opens
        self.cycle = cycle  # a live camera goes on delivering: the frames over again
        self.description = "fake camera"
        self.reads = self.opened = 0

    def open(self):
        self.opened += 1
        if not self.opens or (self.opened > 1 and self.opened - 1 <= self.reopen_fails):
            raise TrackerError("fake camera does not open: check the fake cable")
        return self.size

    def read(self):
        if self.fail_after is not None and self.reads >= self.fail_after and self.opened == 1:
            return None, math.nan
        if self.reads >= len(self.images) and not self.cycle:
            return None, math.nan
        image = self.images[self.reads % len(self.images)]
        self.reads += 1
        return image, (math.nan if self.live else (self.reads - 1) / self.fps)

    def close(self):
        pass


def _write_calibration(path, cameras, sources):
    from datetime import UTC, datetime

    from clonemotion.tracking.camera_calibration import (
        CalibratedCamera,
        write_camera_calibration,
    )
    from clonemotion.tracking.charuco import BoardSpec

    date = datetime(2026, 12, 16, tzinfo=UTC)
    write_camera_calibration(path, [CalibratedCamera(c, s, 0.1, 0.1, 20, date)
                                    for c, s in zip(cameras, sources)], BoardSpec())


def _images(camera, frames, rng):
    return [render(camera, frame, rng=rng)[0] for frame in frames]


def _moving_body(count: int) -> np.ndarray:
    sway = 0.05 * np.sin(np.linspace(0, np.pi, count))
    return BODY[None] + np.stack([sway, 0 * sway, 0 * sway], axis=1)[:, None, :]


def _clouds(items):
    return [item for item in items if isinstance(item, PointCloud)]


def test_frames_of_two_cameras_become_point_clouds_of_the_markers():
    cameras = cabinet_cameras(2)
    frames = _moving_body(6)
    rng = np.random.default_rng(0)
    readers = [FakeReader(_images(c, frames, rng), live=False) for c in cameras]
    clock = Clock()
    source = CameraSource(readers, cameras, clock=clock, threaded=False, paced=False)
    source.open()
    items = []
    while not source.finished:
        items += source.poll()
        clock.now += 0.01
    assert isinstance(items[0], StatusEvent) and items[0].status is SourceStatus.CONNECTED
    clouds = _clouds(items)
    assert len(clouds) == 6
    for k, cloud in enumerate(clouds):
        assert cloud.points_m.shape == (5, 3)
        error = np.linalg.norm(cloud.points_m[:, None] - frames[k][None], axis=2).min(axis=1)
        assert error.max() < 0.002
        assert cloud.source_t_s == pytest.approx(k / 60.0)
    assert [c.sequence for c in clouds] == list(range(1, 7))
    assert not source.reduced and "2 views" in source.name


def test_the_registry_puts_the_labeling_behind_the_cameras(tmp_path):
    cameras = cabinet_cameras(2)
    folders = []
    rng = np.random.default_rng(1)
    for k, camera in enumerate(cameras):
        folder = tmp_path / f"cam{k}"
        folder.mkdir()
        for i, image in enumerate(_images(camera, _moving_body(8), rng)):
            cv2.imwrite(str(folder / f"{i:04d}.png"), image)
        folders.append(folder)
    text = ("[tracker]\nsource = 'camera'\n[camera]\nfolder_fps = 50.0\ndevices = ["
            + ", ".join(f"'{f}'" for f in folders) + "]\n")
    source = registry.make_source(parse_config(text, str(tmp_path / "c.toml")),
                                  cameras=cameras, clock=Clock())
    assert source.name.startswith("camera (2 views)")
    assert isinstance(source.source, CameraSource)
    assert isinstance(source.source._cameras[0].reader, FolderReader)
    assert source.source._cameras[0].reader.fps == 50.0


def test_frames_are_grouped_by_time_and_a_missing_camera_is_waited_for_briefly():
    grouper = FrameGrouper(2, window_s=0.005)
    blobs = np.empty((0, 2))
    nan = math.nan
    grouper.add(Shot(0, 1.000, nan, blobs))
    assert grouper.groups(now_s=1.001) == []  # camera 1's frame of that moment may come
    grouper.add(Shot(1, 1.002, nan, blobs))
    (group,) = grouper.groups(now_s=1.002)
    assert sorted(s.camera for s in group) == [0, 1]
    grouper.add(Shot(0, 1.016, nan, blobs))
    grouper.add(Shot(1, 1.030, nan, blobs))  # too late for camera 0's frame: a later moment
    (alone,) = grouper.groups(now_s=1.030)
    assert [s.camera for s in alone] == [0]
    assert grouper.groups(now_s=1.031) == []
    (later,) = grouper.groups(now_s=1.040)  # its partner never came: it goes alone
    assert [s.camera for s in later] == [1]
    grouper.add(Shot(0, 2.0, nan, blobs))
    (silent,) = grouper.groups(now_s=2.0, silent=[False, True])  # a lost camera is not awaited
    assert [s.camera for s in silent] == [0]


def test_recordings_are_grouped_by_their_own_frame_times_not_arrival():
    grouper = FrameGrouper(2, window_s=0.005)
    blobs = np.empty((0, 2))
    for k in range(3):  # camera 0's file was read in a burst before camera 1's
        grouper.add(Shot(0, 5.0 + 0.001 * k, k / 30, blobs))
    for k in range(3):
        grouper.add(Shot(1, 5.5 + 0.001 * k, k / 30, blobs))
    groups = grouper.groups(now_s=5.6)
    assert [sorted(s.camera for s in g) for g in groups] == [[0, 1]] * 3


def test_one_camera_is_the_reduced_2d_mode_and_says_so():
    camera = look_at("solo", (0.0, 1.2, -2.5), (0.0, 1.0, 0.0))
    rng = np.random.default_rng(2)
    reader = FakeReader(_images(camera, BODY[None], rng), live=False)
    source = CameraSource([reader], [camera], standing_distance_m=2.5, clock=Clock(),
                          threaded=False, paced=False)
    source.open()
    items = source.poll()
    assert source.reduced and REDUCED_NOTE in source.name
    assert REDUCED_NOTE in items[0].detail
    (cloud,) = _clouds(items)
    depth = (cloud.points_m @ camera.rotation.T + camera.translation_m)[:, 2]
    np.testing.assert_allclose(depth, 2.5)
    truth = camera.project(BODY)
    error = np.linalg.norm(camera.project(cloud.points_m)[:, None] - truth[None], axis=2)
    assert error.min(axis=1).max() < 0.1


def test_a_camera_that_does_not_open_is_a_tracker_error_naming_what_to_check(tmp_path):
    cameras = cabinet_cameras(2)
    good = FakeReader([], live=True)
    source = CameraSource([good, FakeReader([], opens=False)], cameras, clock=Clock(),
                          threaded=False)
    with pytest.raises(TrackerError, match="check the fake cable"):
        source.open()
    with pytest.raises(TrackerError, match="does not exist"):
        CameraSource([str(tmp_path / "none.avi")], cameras[:1], threaded=False).open()
    with pytest.raises(TrackerError, match="holds no image files"):
        CameraSource([str(tmp_path)], cameras[:1], threaded=False).open()
    with pytest.raises(TrackerError, match="calibration holds 2"):
        CameraSource([0], cameras)
    wrong = FakeReader([], size=(1280, 720))
    with pytest.raises(TrackerError, match="1280x720.*calibrate it again"):
        CameraSource([wrong], cameras[:1], threaded=False).open()


def test_a_camera_index_that_does_not_exist_says_what_to_check():
    reader = make_reader("97")
    assert reader.live
    with pytest.raises(TrackerError, match="plugged in.*clonemotion doctor"):
        reader.open()


def test_a_camera_that_stops_delivering_is_lost_then_reconnected_without_raising():
    cameras = cabinet_cameras(2)
    rng = np.random.default_rng(3)
    images = [_images(c, _moving_body(10), rng) for c in cameras]
    flaky = FakeReader(images[1], live=True, fail_after=3, reopen_fails=2, cycle=True)
    steady = FakeReader(images[0], live=True, cycle=True)
    clock = Clock()
    source = CameraSource([steady, flaky], cameras, clock=clock, threaded=False,
                          reconnect_s=0.5, frames_per_poll=1)
    source.open()
    events = []
    for _ in range(200):
        events += [i for i in source.poll() if isinstance(i, StatusEvent)]
        clock.now += 0.0625  # exact in binary: the retry times are exact
    statuses = [e.status for e in events]
    assert statuses[:2] == [SourceStatus.CONNECTED, SourceStatus.LOST]
    assert "stopped delivering" in events[1].detail and "check its cable" in events[1].detail
    assert statuses[2] is SourceStatus.RECONNECTING and "trying again every 0.5 s" in \
        events[2].detail
    assert statuses.count(SourceStatus.RECONNECTING) == 1
    back = [e for e in events if e.status is SourceStatus.CONNECTED and "is back" in e.detail]
    assert len(back) == 1
    assert back[0].t_s - events[1].t_s == pytest.approx(1.5)  # 3 tries, 0.5 s apart


def test_a_camera_that_goes_silent_is_reported_lost():
    cameras = cabinet_cameras(2)

    clock = Clock()
    source = CameraSource([FakeReader([], live=True), FakeReader([], live=True)], cameras,
                          clock=clock, threaded=False, stall_s=1.0)
    source._cameras[0].step = lambda: []  # an open camera whose frames stop coming
    source._cameras[1].step = lambda: []
    source.open()
    source.poll()
    clock.now += 1.5
    events = [i for i in source.poll() if isinstance(i, StatusEvent)]
    assert [e.status for e in events] == [SourceStatus.LOST, SourceStatus.LOST]
    assert "sent no frame for 1.5 s" in events[0].detail
    assert source.poll() == []  # said once


def test_the_reader_threads_deliver_paced_frames(tmp_path):
    cameras = cabinet_cameras(2)
    rng = np.random.default_rng(4)
    readers = [FakeReader(_images(c, _moving_body(5), rng), live=False, fps=100.0)
               for c in cameras]
    source = CameraSource(readers, cameras, threaded=True, paced=True)
    source.open()
    clouds = []
    try:
        for _ in range(200):
            source.wait(0.05)
            clouds += _clouds(source.poll())
            if source.finished:
                break
    finally:
        source.close()
    assert len(clouds) == 5
    assert all(len(c.points_m) == 5 for c in clouds)
    arrivals = np.diff([c.t_s for c in clouds])
    assert arrivals.min() > 0.005  # paced at 100 frames a second, not read in a burst


def test_record_from_rendered_video_files_end_to_end(tmp_path, capsys):
    """The issue's "done when": a rendered scene in video files (MJPG .avi) and a folder of
    PNG frames, the settings pointing at them, `clonemotion record --source camera`."""
    from clonemotion.tracking.c3d import read_marker_c3d

    cameras = cabinet_cameras(3)
    count, fps = 24, 30.0
    frames = _moving_body(count)
    rng = np.random.default_rng(5)
    devices = []
    for k, camera in enumerate(cameras[:2]):
        path = tmp_path / f"cam{k}.avi"
        writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (640, 480),
                                 isColor=False)
        assert writer.isOpened()
        for image in _images(camera, frames, rng):
            writer.write(image)
        writer.release()
        devices.append(path.name)  # relative: taken from the settings file's folder
    folder = tmp_path / "cam2"
    folder.mkdir()
    for i, image in enumerate(_images(cameras[2], frames, rng)):
        cv2.imwrite(str(folder / f"{i:04d}.png"), image)
    devices.append("cam2")
    # The calibration file names each camera's source; camera.devices is left empty.
    _write_calibration(tmp_path / "cameras.toml", cameras, devices)
    settings = tmp_path / "cabinet.toml"
    settings.write_text("[tracker]\nsource = 'camera'\n[camera]\ncalibration_file = "
                        "'cameras.toml'\nfolder_fps = 30.0\n")
    out = tmp_path / "take.c3d"
    code = main(["--config", str(settings), "record", "--source", "camera", "--seconds", "5",
                 "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    recording = read_marker_c3d(out, up="y")
    assert recording.rate_hz == pytest.approx(30.0)
    assert recording.frame_count == count
    assert recording.visible[3:].all()  # the labeling seeds from the standing pose
    error = np.linalg.norm(recording.positions_m - frames, axis=2)[recording.visible]
    assert error.mean() < 0.005


def test_doctor_says_when_the_camera_source_runs_reduced(tmp_path):
    from clonemotion.tracking import doctor

    def config(text):
        return parse_config("[tracker]\nsource = 'camera'\n" + text, str(tmp_path / "c.toml"))

    one = config("[camera]\ndevices = [0]\n")
    assert any(line.startswith("camera: reduced 2D mode (one camera)")
               for line in doctor.camera_lines(one))
    assert any("calibrate cameras" in line for line in doctor.camera_lines(one))
    assert "camera source: 2 camera(s): 0, 1" in doctor.camera_lines(
        config("[camera]\ndevices = [0, 1]\n"))
    assert "no cameras listed" in doctor.camera_lines(config(""))[-1]
    assert doctor.camera_lines(parse_config("", "c.toml")) == []
    lines = doctor.diagnose(one, usb_backend=None, cameras=lambda: [], audio_outputs=lambda: [])
    assert any("reduced 2D mode" in line for line in lines)
    # the calibration file names the cameras when camera.devices does not
    _write_calibration(tmp_path / "cameras.toml", cabinet_cameras(1), ["/dev/video2"])
    lines = doctor.camera_lines(config(""))
    assert lines[0].endswith("cameras.toml, 1 camera(s)")
    assert "camera source: 1 camera(s): /dev/video2" in lines
    assert lines[-1].startswith("camera: reduced 2D mode (one camera)")


def test_a_corrupt_calibration_file_is_a_one_line_error(tmp_path, capsys):
    calibration = tmp_path / "cameras.toml"
    _write_calibration(calibration, cabinet_cameras(2), [0, 1])
    calibration.write_text(calibration.read_text().replace("translation_m", "translation"))
    settings = tmp_path / "cabinet.toml"
    settings.write_text("[tracker]\nsource = 'camera'\n")
    code = main(["--config", str(settings), "record", "--source", "camera", "--seconds", "1",
                 "--out", str(tmp_path / "x.c3d")])
    err = capsys.readouterr().err
    assert code == 1 and "cameras.toml" in err and err.count("\n") == 1
    assert not (tmp_path / "x.c3d").exists()
