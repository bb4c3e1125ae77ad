"""Offscreen pictures and their writers: the picture comes back top row first in RGB, PNG
frames hold exactly what was rendered and are written whole, a video has every frame, and a
bad folder, file name or codec is an error that says what to do."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest

from clonemotion.errors import DisplayError
from clonemotion.render.offscreen import FOURCC_BY_SUFFIX, Offscreen, PngFrames, VideoFile
from clonemotion.render.renderer import BACKGROUND
from clonemotion.render.scene import project
from tests.make_reference_images import play_machine, play_views

SIZE = (160, 90)


@pytest.fixture(scope="module")
def offscreen():
    try:
        pictures = Offscreen(*SIZE)
    except DisplayError as error:  # no EGL on this machine: nothing here can run
        pytest.skip(f"no offscreen OpenGL: {error}")
    yield pictures
    pictures.close()


@pytest.fixture(scope="module")
def view(tmp_path_factory):
    return play_views(*play_machine(tmp_path_factory.mktemp("play")))["sliding"]


@pytest.fixture(scope="module")
def frames(offscreen, view):
    """Three different pictures: the ghosts a little further on each time."""
    viewer_ghosts = view.dance.ghosts
    pictures = []
    for shift in (0.0, 0.2, 0.4):
        ghosts = tuple(dataclasses.replace(g, joints_m=g.joints_m + [shift, 0, 0])
                       for g in viewer_ghosts)
        pictures.append(offscreen.render(dataclasses.replace(
            view, dance=dataclasses.replace(view.dance, ghosts=ghosts))))
    return pictures


def test_a_picture_is_rgb_top_row_first(offscreen, view):
    picture = offscreen.render(view)
    width, height = SIZE
    assert picture.shape == (height, width, 3) and picture.dtype == np.uint8
    background = np.round(np.array(BACKGROUND) * 255)
    assert np.abs(picture[0].astype(int) - background).max() <= 1  # the sky above the head
    # the character's feet are on the stage, below its head: where `project` says
    head, foot = project(view.dance.character_m[[5, 16]], width, height)
    assert head[1] < foot[1]
    x, y = np.round(project(view.dance.character_m[[0]], width, height)[0]).astype(int)
    assert np.abs(picture[y, x].astype(int) - background).max() > 30
    # blue is the background's strongest channel: RGB, not BGR
    assert picture[0, 0, 2] > picture[0, 0, 0]


def test_offscreen_makes_its_overlays_on_its_own_context_and_closes_them():
    made = []

    class Overlay:
        def __init__(self, ctx):
            self.ctx, self.released = ctx, False

        def draw(self, view, width, height):
            pass

        def release(self):
            self.released = True

    def overlays(ctx):
        made.append(Overlay(ctx))
        return made

    with Offscreen(32, 18, overlays) as pictures:
        assert made[0].ctx is pictures.ctx
    assert made[0].released
    pictures.close()  # a second close is harmless


def test_png_frames_are_numbered_whole_and_hold_what_was_rendered(tmp_path, frames):
    folder = tmp_path / "out" / "frames"
    with PngFrames(folder) as writer:
        paths = [writer.write(picture) for picture in frames]
    assert [p.name for p in paths] == ["frame_000000.png", "frame_000001.png",
                                       "frame_000002.png"]
    assert sorted(p.name for p in folder.iterdir()) == [p.name for p in paths]  # no temps
    for path, picture in zip(paths, frames):
        read = cv2.imread(str(path))
        assert read is not None and np.array_equal(read[..., ::-1], picture)
    assert not np.array_equal(frames[0], frames[2])


def test_png_frames_in_a_file_name_an_error_saying_so(tmp_path):
    blocker = tmp_path / "taken"
    blocker.write_text("not a folder")
    with pytest.raises(DisplayError, match="taken"):
        PngFrames(blocker)
    with pytest.raises(DisplayError, match="taken"):
        PngFrames(blocker / "frames")


@pytest.mark.parametrize("suffix", sorted(FOURCC_BY_SUFFIX))
def test_a_video_has_every_frame(tmp_path, frames, suffix):
    path = tmp_path / f"play{suffix}"
    with VideoFile(path, 30.0, SIZE) as video:
        for picture in frames * 2:
            video.write(picture)
    capture = cv2.VideoCapture(str(path))
    count = 0
    while True:
        ok, picture = capture.read()
        if not ok:
            break
        assert picture.shape == (SIZE[1], SIZE[0], 3)
        count += 1
    capture.release()
    assert count == 6


def test_a_video_needs_a_known_suffix_an_existing_folder_and_its_size(tmp_path, frames):
    with pytest.raises(DisplayError, match=r"\.mp4.*\.avi|\.avi.*\.mp4"):
        VideoFile(tmp_path / "play.mkv", 30.0, SIZE)
    with pytest.raises(DisplayError, match="missing"):
        VideoFile(tmp_path / "missing" / "play.avi", 30.0, SIZE)
    with pytest.raises(DisplayError, match="folder"):
        (tmp_path / "dir.avi").mkdir()
        VideoFile(tmp_path / "dir.avi", 30.0, SIZE)
    video = VideoFile(tmp_path / "play.avi", 30.0, SIZE)
    with pytest.raises(ValueError, match="80x45"):
        video.write(frames[0][::2, ::2])
    video.close()
    with pytest.raises(DisplayError, match="closed"):
        video.write(frames[0])


def test_a_video_appears_only_when_finished_and_a_failed_film_leaves_the_old_one(tmp_path,
                                                                                frames):
    """Written beside its name and renamed over it at the end: a run cut off leaves the old
    video (or none), never half of one."""
    path = tmp_path / "play.avi"
    with VideoFile(path, 30.0, SIZE) as video:
        video.write(frames[0])
        assert not path.exists()  # not yet: the frames go to a hidden file beside it
    old = path.read_bytes()
    with pytest.raises(RuntimeError, match="cut off"):
        with VideoFile(path, 30.0, SIZE) as video:
            video.write(frames[1])
            raise RuntimeError("the film was cut off")
    assert path.read_bytes() == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["play.avi"]  # nothing left behind
