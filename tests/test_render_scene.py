"""The 3D scene drawn offscreen on Mesa's software renderer (llvmpipe through EGL): fixed
scenes against reference pictures, and what the pictures must show whatever the references
say — the character in the middle, each ghost right of it by its offset, the next ghost
highlighted, the character's face towards the player when mirrored, flashes in their tier's
colour, the calibration markers — so blindly regenerated references cannot hide a breakage.

Reference tolerance: the mean absolute difference over all pixels and channels at most 2 grey
levels, and at most 1 % of the pixels off by more than 40 in any channel. llvmpipe is
deterministic on one machine, but another CPU's vector width or another Mesa/LLVM can move a
triangle edge or a blend rounding by a pixel or a level; edges are about 1 % of a 320x180
picture of thin limbs, while a wrong colour, a missing ghost or a moved figure changes several
percent of the pixels by far more than 40.
"""

from __future__ import annotations

import dataclasses

import cv2
import moderngl
import numpy as np
import pytest

from clonemotion.errors import DisplayError
from clonemotion.kinematics.game import GAME_JOINTS
from clonemotion.render.gl import framebuffer, release_framebuffer
from clonemotion.render.renderer import BACKGROUND, Renderer
from clonemotion.render.scene import FACE, TARGET_M, camera, figure_slots, project
from clonemotion.render.view import FLASH_S, GHOST_FADE_IN_M, FrameViewer
from tests.make_reference_images import (
    REFERENCE_SIZE,
    calibration_view,
    play_machine,
    play_views,
    reference_path,
)

SIZE = (640, 360)  # the semantic checks' pictures: enough pixels on a face
PELVIS = GAME_JOINTS.index("pelvis")
MAD_LIMIT = 2.0
OFF_LIMIT, OFF_FRACTION = 40, 0.01


class Pictures:
    """A Renderer on a framebuffer of one size: ``draw(view)`` gives the RGB picture."""

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int]) -> None:
        self.ctx, self.size = ctx, size
        self.fbo = framebuffer(ctx, *size)
        self.renderer = Renderer(ctx, *size)

    def draw(self, view) -> np.ndarray:
        self.renderer.draw(view, self.fbo)
        width, height = self.size
        data = self.fbo.read(components=3, alignment=1)
        return np.frombuffer(data, np.uint8).reshape(height, width, 3)[::-1].astype(np.int16)

    def release(self) -> None:
        self.renderer.release()
        release_framebuffer(self.fbo)


@pytest.fixture(scope="module")
def small(ctx):
    pictures = Pictures(ctx, REFERENCE_SIZE)
    yield pictures
    pictures.release()


@pytest.fixture(scope="module")
def large(ctx):
    pictures = Pictures(ctx, SIZE)
    yield pictures
    pictures.release()


@pytest.fixture(scope="module")
def playing(tmp_path_factory):
    return play_machine(tmp_path_factory.mktemp("play"))


@pytest.fixture(scope="module")
def views(playing):
    return play_views(*playing)


@pytest.fixture(scope="module")
def calibration(tmp_path_factory):
    return calibration_view(tmp_path_factory.mktemp("calibration"))


def only(view, **changes):
    """The view's dance with some parts replaced (ghosts=(), avatar_m=None, ...)."""
    return dataclasses.replace(view, dance=dataclasses.replace(view.dance, **changes))


def alone(view):
    """The character alone on the stage."""
    return only(view, ghosts=(), avatar_m=None, avatar_confidence=None, flashes=())


def changed(a: np.ndarray, b: np.ndarray, levels: int = 12) -> np.ndarray:
    return np.abs(a - b).max(axis=2) > levels


def columns_rows(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    rows, columns = np.nonzero(mask)
    assert len(rows), "nothing was drawn"
    return columns, rows


@pytest.mark.parametrize("name", ["arriving", "sliding", "flash", "calibration"])
def test_fixed_scenes_look_like_their_reference_pictures(name, small, views, calibration):
    view = calibration if name == "calibration" else views[name]
    picture = small.draw(view)
    reference = cv2.imread(str(reference_path(name)))
    assert reference is not None, f"{reference_path(name)} is missing: run " \
        "tests/make_reference_images.py"
    difference = np.abs(picture - reference[..., ::-1].astype(np.int16))
    assert difference.mean() <= MAD_LIMIT
    assert (difference.max(axis=2) > OFF_LIMIT).mean() <= OFF_FRACTION


def test_the_scenes_are_what_they_say(views, calibration):
    """The fixed moments hold what their names promise (else the references prove little)."""
    arriving, sliding, flash = views["arriving"].dance, views["sliding"].dance, views["flash"].dance
    assert arriving.ghosts[0].is_next and arriving.ghosts[0].offset_m < 0.05
    assert len(sliding.ghosts) == 4 and all(g.offset_m > 0.3 for g in sliding.ghosts)
    assert any(f.age_s < 0.1 for f in flash.flashes)
    assert calibration.calibration is not None and calibration.dance is None


def test_a_screen_that_neither_dances_nor_calibrates_is_the_background(small, views):
    view = dataclasses.replace(views["arriving"], dance=None, calibration=None)
    picture = small.draw(view)
    expected = np.round(np.array(BACKGROUND) * 255)
    assert np.abs(picture - expected).max() <= 1


def test_not_a_black_frame(large, views):
    picture = large.draw(views["sliding"])
    background = np.round(np.array(BACKGROUND) * 255)
    drawn = np.abs(picture - background).max(axis=2) > 20
    assert 0.08 < drawn.mean() < 0.6
    assert picture.max() > 200


def test_the_camera_centres_the_character_and_puts_the_ghosts_entry_at_the_edge():
    width, height = SIZE
    centre = project(TARGET_M[None], width, height)[0]
    np.testing.assert_allclose(centre, [width / 2, height / 2], atol=0.5)
    entry = project(np.array([[GHOST_FADE_IN_M, TARGET_M[1], 0.0]]), width, height)[0]
    assert 0.93 * width < entry[0] < 1.05 * width
    view, projection = camera(width, height)
    assert view.shape == projection.shape == (4, 4)


def test_the_character_is_in_the_middle_with_room_for_the_hud(large, views):
    view = alone(views["sliding"])
    character = view.dance.character_m
    away = only(view, character_m=character + [100.0, 0.0, 0.0])
    columns, rows = columns_rows(changed(large.draw(view), large.draw(away)))
    width, height = SIZE
    expected = project(character, width, height)
    assert abs(np.median(columns) - np.median(expected[:, 0])) < 4
    assert abs(np.median(columns) - width / 2) < 0.05 * width
    # the whole body in the picture, the top and bottom eighths left to the HUD
    assert rows.min() > height / 8 and rows.max() < height * 7 / 8
    assert rows.min() < expected[:, 1].min() + 2 and rows.max() > expected[:, 1].max() - 6


def test_a_ghost_is_right_of_the_character_by_its_offset(large, views):
    view = views["sliding"]
    base = alone(view)
    character = base.dance.character_m
    without = large.draw(base)
    for ghost in view.dance.ghosts[1:3]:
        columns, _ = columns_rows(changed(large.draw(only(base, ghosts=(ghost,))), without))
        width, height = SIZE
        pixels = project(ghost.joints_m, width, height)
        shift = project(character[PELVIS] + [ghost.offset_m, 0.0, 0.0], width, height)[0, 0] \
            - project(character[PELVIS][None], width, height)[0, 0]
        assert shift > 0.1 * width * ghost.offset_m
        assert abs(np.median(columns) - np.median(pixels[:, 0])) < 6
        still = project(ghost.joints_m - [ghost.offset_m, 0.0, 0.0], width, height)
        assert abs(np.median(columns) - shift - np.median(still[:, 0])) < 6


def test_the_next_ghost_is_highlighted(large, views):
    base = alone(views["sliding"])
    ghost = views["sliding"].dance.ghosts[1]
    without = large.draw(base)
    looks = {}
    for is_next in (True, False):
        shown = dataclasses.replace(ghost, is_next=is_next)
        picture = large.draw(only(base, ghosts=(shown,)))
        mask = changed(picture, without)
        looks[is_next] = picture[mask].mean(axis=0)
    (r1, _, b1), (r0, _, b0) = looks[True], looks[False]
    luminance = np.array([0.299, 0.587, 0.114])
    assert looks[True] @ luminance > looks[False] @ luminance + 8  # brighter
    assert (r1 - b1) > (r0 - b0) + 30  # and warmer: gold against the others' pale blue


def test_mirrored_the_character_faces_the_player_and_from_behind_shows_its_back(
        large, playing):
    machine, now = playing
    width, height = SIZE
    darkness = {}
    for facing in ("mirror", "behind"):
        view = alone(FrameViewer(facing).view(machine, now - 0.5))
        picture = large.draw(view)
        face = project(figure_slots(view.dance.character_m)[FACE][None], width, height)[0]
        x, y = np.round(face).astype(int)
        darkness[facing] = picture[y - 1:y + 2, x - 1:x + 2].mean()
    assert darkness["mirror"] < 70  # the visor, towards the camera
    assert darkness["behind"] > darkness["mirror"] + 60  # the back of the head hides it


def test_a_flash_is_in_its_tiers_colour_and_grows_as_it_fades(large, views):
    view = views["flash"]
    young = [f for f in view.dance.flashes if f.age_s < 0.1][:1]
    base = alone(view)
    without = large.draw(base)
    shown = {}
    for age_s in (young[0].age_s, 0.5 * FLASH_S):
        mark = dataclasses.replace(young[0], age_s=age_s)
        picture = large.draw(only(base, flashes=(mark,)))
        shown[age_s] = (picture, changed(picture, without, 30))
    picture, mask = shown[young[0].age_s]
    strongest = np.abs(picture - without).sum(axis=2)
    top = picture[strongest >= np.percentile(strongest[mask], 90)]
    colour = np.array(young[0].colour) * 255
    assert np.abs(np.median(top, axis=0) - colour).max() < 40
    assert shown[0.5 * FLASH_S][1].sum() > 2 * mask.sum()  # a wider ring later


def test_an_unconfident_avatar_joint_is_not_drawn(large, views):
    view = only(views["sliding"], ghosts=(), flashes=())
    hidden = only(view, avatar_confidence=np.zeros(len(GAME_JOINTS)))
    assert np.array_equal(large.draw(hidden), large.draw(only(view, avatar_m=None,
                                                                  avatar_confidence=None)))
    assert not np.array_equal(large.draw(view), large.draw(hidden))


def test_calibration_shows_the_seen_markers_bright_and_skips_unseen_ones(large, calibration):
    width, height = SIZE
    markers = np.array(calibration.calibration.markers_m, dtype=np.float64)
    right_hand = 2
    unseen = markers.copy()
    unseen[right_hand] = np.nan
    view = dataclasses.replace(calibration, calibration=dataclasses.replace(
        calibration.calibration, markers_m=unseen))
    picture = large.draw(view)
    x, y = np.round(project(markers, width, height)).astype(int).T
    seen = picture[y[1], x[1]]  # the left hand's marker
    assert seen[1] > 180 and seen[1] > seen[0] + 40 and seen[1] > seen[2] + 40
    gone = picture[y[right_hand], x[right_hand]]
    assert not (gone[1] > gone[0] + 40 and gone[1] > gone[2] + 40)
    none_seen = dataclasses.replace(calibration, calibration=dataclasses.replace(
        calibration.calibration, markers_m=np.full((5, 3), np.nan)))
    assert large.draw(none_seen).shape == (height, width, 3)


def test_more_flashes_than_the_buffer_holds_grow_it(large, views):
    flash = views["flash"].dance.flashes[0]
    many = tuple(dataclasses.replace(flash, position_m=np.array([x, 1.0, 0.0]), age_s=0.2)
                 for x in np.linspace(-2.5, 2.5, 40))
    picture = large.draw(only(alone(views["flash"]), flashes=many))
    assert large.renderer.scene.flashes.capacity >= 40
    width, height = SIZE
    for x in (-2.4, 2.4):
        px, py = np.round(project(np.array([[x, 1.0, 0.0]]), width, height)[0]).astype(int)
        assert picture[py - 8:py + 9, px - 8:px + 9].max() > 120  # the rings at both ends


class Painter:
    """An overlay that paints a square in the top left corner and notes its calls."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx, self.calls, self.released = ctx, [], False

    def draw(self, view, width: int, height: int) -> None:
        self.calls.append((view.state, width, height))
        self.ctx.scissor = (0, height - 10, 10, 10)
        self.ctx.fbo.clear(1.0, 0.0, 1.0, 1.0)
        self.ctx.scissor = None

    def release(self) -> None:
        self.released = True


def test_the_renderer_draws_the_overlays_over_the_scene_and_releases_them(ctx, views):
    width, height = REFERENCE_SIZE
    painter = Painter(ctx)
    renderer = Renderer(ctx, width, height, [painter])
    fbo = framebuffer(ctx, width, height)
    try:
        renderer.draw(views["arriving"], fbo)
        data = fbo.read(components=3, alignment=1)
        picture = np.frombuffer(data, np.uint8).reshape(height, width, 3)[::-1]
        assert painter.calls == [("play", width, height)]
        assert tuple(picture[2, 2]) == (255, 0, 255)  # top left, over the scene
        assert tuple(picture[-3, -3]) != (255, 0, 255)
    finally:
        renderer.release()
        release_framebuffer(fbo)
    assert painter.released


def test_frames_reuse_the_scenes_buffers_and_release_frees_every_gl_object(ctx, views):
    width, height = REFERENCE_SIZE
    renderer = Renderer(ctx, width, height)
    fbo = framebuffer(ctx, width, height)
    scene = renderer.scene
    renderer.draw(views["flash"], fbo)
    flash_buffer = scene.flashes.buffer
    for name in ("arriving", "sliding", "flash"):
        renderer.draw(views[name], fbo)
    assert scene.flashes.buffer is flash_buffer  # written again, not made again
    owned = [*scene.figures.buffers, *scene.figures.vertex_arrays, *scene.figures.programs,
             scene.figures.shadow, scene.flashes.buffer, scene.flashes.indices,
             scene.flashes.vertex_array, scene.flashes.program, scene.stage,
             scene.stage_buffer, scene.stage_program]
    renderer.release()
    release_framebuffer(fbo)
    assert all(isinstance(thing.mglo, moderngl.InvalidObject) for thing in owned)


def test_a_missing_or_broken_shader_is_an_error_naming_the_file(ctx, tmp_path, monkeypatch):
    from clonemotion.render import scene

    shaders = scene.shader_folder()
    for path in shaders.glob("scene_*"):
        (tmp_path / path.name).write_text(path.read_text())
    monkeypatch.setattr(scene, "shader_folder", lambda: tmp_path)
    (tmp_path / "scene_flash.frag").unlink()
    with pytest.raises(DisplayError, match="scene_flash.frag"):
        scene.Scene(ctx)
    (tmp_path / "scene_flash.frag").write_text("#version 330 core\nvoid main() { oops; }\n")
    with pytest.raises(DisplayError, match="do not compile"):
        scene.load_program(ctx, "scene_flash.vert", "scene_flash.frag")
