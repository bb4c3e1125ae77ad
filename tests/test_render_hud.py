"""The HUD and the screens drawn from real views of the headless cabinet: every screen draws
without falling back to its plain key list, what a screen shows is where it should be (the score
gauge's fill follows the moment score, the results curve's two lines and the shaded advice at
their times, marker lights by seen or not, status lines on every screen), a description it
does not expect is drawn and never raised, the layout scales with the picture, a frame makes no
GL object and ``release`` frees them all; and the play HUD and the results screen match their
reference pictures."""

from __future__ import annotations

import dataclasses
import os
from types import MappingProxyType

import numpy as np
import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

from clonemotion.kinematics.markers import MARKERS  # noqa: E402
from clonemotion.render.screens import AMBER, PLAYER, REFERENCE, SEEN, UNSEEN, Hud  # noqa: E402
from clonemotion.render.view import FrameView  # noqa: E402
from tests.make_hud_images import (  # noqa: E402
    BACKGROUND,
    IMAGES,
    MARKED_S,
    REFERENCE_SIZE,
    STATUS,
    attract_and_operator_views,
    evening_views,
    load_png,
    render,
)

W, H = REFERENCE_SIZE  # 640 x 360: small pictures keep the file fast


@pytest.fixture(scope="module")
def hud(ctx):
    made = Hud(ctx)
    yield made
    made.release()


@pytest.fixture(scope="module")
def views(tmp_path_factory):
    found = evening_views(tmp_path_factory.mktemp("evening"))
    found.update(attract_and_operator_views(tmp_path_factory.mktemp("attract")))
    return found


def draw(hud, ctx, view, width=W, height=H):
    return render(view, width, height, hud, ctx).astype(int)


def near(pixels, colour, tolerance=40):
    """Where a picture is within ``tolerance`` (0..255 per channel) of a 0..1 colour."""
    target = np.array(colour[:3]) * 255
    return (np.abs(pixels[..., :3] - target) <= tolerance).all(axis=-1)


def box(region):
    x, y, w, h = region
    return slice(int(round(y)), int(round(y + h))), slice(int(round(x)), int(round(x + w)))


def test_the_scenes_cover_every_screen_and_page(views):
    states = {view.state for view in views.values()}
    assert states >= {"attract", "select", "calibration", "play", "results", "name_entry",
                      "game_over", "operator"}
    assert {v.screen.get("screen") for v in views.values() if v.state == "attract"} == \
        {"logo", "how_to_play", "demo", "high_scores"}
    assert {v.screen.get("page") for v in views.values() if v.state == "operator"} == \
        {"menu", "tracker_test", "choice", "lines", "pin", "confirm", "sync"}


@pytest.mark.parametrize("name", ["calibration", "select", "play", "results", "name_entry",
                                  "game_over", "attract_logo", "attract_how_to_play",
                                  "attract_demo", "attract_high_scores", "operator_menu",
                                  "operator_tracker_test", "operator_choice", "operator_lines",
                                  "operator_pin", "operator_confirm", "operator_sync"])
def test_every_screen_draws_its_own_picture(hud, ctx, views, name):
    before = hud.fallbacks
    pixels = draw(hud, ctx, views[name])
    assert hud.fallbacks == before, hud.last_error
    background = near(pixels, BACKGROUND, 3)
    assert (~background).mean() > 0.01  # something was drawn
    assert (pixels[..., 3] == 255).all()  # blending kept the picture opaque


def test_the_calibration_hold_bar_fills_as_far_as_the_hold_and_is_gone_without_one(hud, ctx,
                                                                                  views):
    calibration = views["calibration"]
    assert calibration.screen["hold_progress"] > 0  # the scripted player holds a T-pose
    for progress in (0.0, 0.3, 1.0):
        view = dataclasses.replace(calibration, screen={**calibration.screen,
                                                        "hold_progress": progress})
        pixels = draw(hud, ctx, view)
        x, y, w, h = hud.regions["hold"]
        row = pixels[int(y + h / 2), int(round(x)):int(round(x + w))]
        filled = near(row, SEEN, 40)
        assert filled.sum() == pytest.approx(w * progress, abs=2.5)
    hud.regions.pop("hold")
    draw(hud, ctx, dataclasses.replace(calibration, screen={**calibration.screen,
                                                            "hold_progress": None}))
    assert "hold" not in hud.regions and "HOLD" not in shown(hud)


def test_the_score_gauge_fills_as_far_as_the_moment_score(hud, ctx, views):
    play = views["play"]
    for score in (0.0, 25.0, 62.0, 100.0):
        view = dataclasses.replace(play, dance=dataclasses.replace(play.dance,
                                                                   moment_score=score))
        pixels = draw(hud, ctx, view)
        x, y, w, h = hud.regions["score_gauge"]
        row = pixels[int(y + h / 2), int(round(x)):int(round(x + w))]
        filled = row[:, :3].max(axis=1) > 110  # the fill, not the dim track
        assert filled.sum() == pytest.approx(w * score / 100, abs=2.5)
        if score:
            assert filled[0] and filled[:int(w * score / 100) - 3].all()


def test_the_progress_bar_follows_the_song(hud, ctx, views):
    play = views["play"]
    draw(hud, ctx, play)
    x, y, w, h = hud.regions["progress"]
    pixels = draw(hud, ctx, play)
    row = pixels[int(y + h / 2), int(round(x)):int(round(x + w))]
    filled = row[:, 2] > 150  # the accent blue
    assert filled.sum() == pytest.approx(w * play.dance.progress, abs=2.5)
    assert 0.1 < play.dance.progress < 0.3  # 12 s into a 65 s song


def test_marker_lights_are_green_when_seen_and_red_when_not(hud, ctx, views):
    play = views["play"]
    seen = (True, False, True, False, True)
    view = dataclasses.replace(play, dance=dataclasses.replace(play.dance, markers_seen=seen))
    pixels = draw(hud, ctx, view)
    for name, on in zip(MARKERS, seen):
        x, y, w, h = hud.regions[f"light_{name}"]
        centre = pixels[int(y + h / 2), int(x + w / 2)]
        assert near(centre[None], SEEN if on else UNSEEN, 12)[0], (name, centre)


def test_the_results_curve_draws_both_lines_and_shades_the_advised_stretch(hud, ctx, views):
    results = views["results"].results
    # The player a fixed 0.12 statures below the dance, so the two lines are apart everywhere.
    lowered = dataclasses.replace(results, player=results.reference - 0.12)
    view = dataclasses.replace(views["results"], results=lowered)
    pixels = draw(hud, ctx, view, 1280, 720)
    px0, py0, pw, ph = hud.regions["curve_plot"]
    t0, t1, low, high = hud.curve_range

    def x_of(t):
        return px0 + (t - t0) / (t1 - t0) * pw

    def y_of(v):
        return py0 + (high - v) / (high - low) * ph

    # The shaded stretch spans the advised seconds.
    sx, sy, sw, sh = hud.regions["marked"]
    assert sx == pytest.approx(x_of(MARKED_S[0]), abs=0.5)
    assert sx + sw == pytest.approx(x_of(MARKED_S[1]), abs=0.5)
    row = int(py0 + 4)
    inside = pixels[row, int(x_of(sum(MARKED_S) / 2))]
    outside = pixels[row, int(x_of(MARKED_S[0]) - 12)]
    assert inside[2] > outside[2] + 20  # bluer
    # Both lines pass where their values are, at times all over the song.
    checked = 0
    for t in np.linspace(t0 + 2, t1 - 2, 9):
        k = int(np.searchsorted(results.t_s, t))
        column = int(round(x_of(results.t_s[k])))
        strip = pixels[:, column - 1:column + 2]
        for value, colour in ((results.reference[k], REFERENCE), (lowered.player[k], PLAYER)):
            y = int(round(y_of(value)))
            assert near(strip[y - 4:y + 5], colour, 60).any(), (t, colour)
        checked += 1
    assert checked == 9


def test_the_player_curve_breaks_where_the_player_was_not_seen(hud, ctx, views):
    results = views["results"].results
    player = results.player.copy()
    gap = (results.t_s > 30.0) & (results.t_s < 40.0)
    player[gap] = np.nan
    view = dataclasses.replace(views["results"], results=dataclasses.replace(
        results, player=player - 0.12))
    pixels = draw(hud, ctx, view, 1280, 720)
    px0, py0, pw, ph = hud.regions["curve_plot"]
    t0, t1, _, _ = hud.curve_range
    column = int(px0 + (35.0 - t0) / (t1 - t0) * pw)
    plot_column = pixels[int(py0):int(py0 + ph), column - 1:column + 2]
    assert not near(plot_column, PLAYER, 60).any()
    assert near(plot_column, REFERENCE, 60).any()


def test_status_lines_show_on_every_screen(hud, ctx, views):
    for name in ("play", "results", "select", "operator_menu", "attract_logo"):
        view = dataclasses.replace(views[name], status=STATUS)
        pixels = draw(hud, ctx, view)
        assert "status" in hud.regions, name
        assert near(pixels[box(hud.regions["status"])], AMBER, 50).sum() > 40, name
        without = dataclasses.replace(views[name], status=())
        draw(hud, ctx, without)
        assert "status" not in hud.regions


def test_what_the_cabinet_just_said_shows_with_the_status_lines(hud, ctx, views):
    for name in ("select", "attract_logo"):
        view = views[name]
        said = dataclasses.replace(view, screen=MappingProxyType(
            {**view.screen, "notices": ["Thunder Stomp is a long song: it needs 2 stages"]}))
        pixels = draw(hud, ctx, said)
        assert "Thunder Stomp is a long song: it needs 2 stages" in shown(hud), name
        assert near(pixels[box(hud.regions["status"])], AMBER, 50).sum() > 40, name


def test_the_prompt_stays_above_the_status_lines_however_many_there_are(hud, ctx, views):
    logo = views["attract_logo"]
    for lines in (0, 1, 4):
        view = dataclasses.replace(logo, now_s=0.0, status=tuple(
            f"status line {k}" for k in range(lines)), screen=MappingProxyType(
            {**logo.screen, "no_songs": True, "can_start": False}))
        draw(hud, ctx, view)
        [(_, _, prompt_y)] = [(t, x, y) for t, x, y in hud.shown
                              if t == "NO SONGS: CALL THE OPERATOR"]
        prompt_bottom = prompt_y + hud.texts.line_height(hud.size(34))
        status_top = hud.regions["status"][1] if lines else H
        assert prompt_bottom <= status_top, lines


def test_the_results_say_how_to_go_on_and_how_long_they_stay(hud, ctx, views):
    results = views["results"]
    draw(hud, ctx, dataclasses.replace(results, screen=MappingProxyType(
        {**results.screen, "time_left_s": 7.2})))
    assert "START: go on   7" in shown(hud)


def test_high_scores_are_under_the_songs_titles(hud, ctx, views):
    logo = views["attract_logo"]
    view = dataclasses.replace(logo, screen=MappingProxyType(
        {**logo.screen, "screen": "high_scores", "high_scores": {"first-steps": [("ACE", 91.0)]},
         "song_titles": {"first-steps": "First Steps"}}))
    draw(hud, ctx, view)
    assert "First Steps" in shown(hud) and "first-steps" not in shown(hud)


def test_with_no_songs_the_prompt_says_to_call_the_operator_not_for_a_coin(hud, ctx, views):
    logo = views["attract_logo"]
    for now_s in (0.0, 0.8):  # on and off of the prompt's blink
        view = dataclasses.replace(logo, now_s=now_s, screen=MappingProxyType(
            {**logo.screen, "no_songs": True, "can_start": False}))
        draw(hud, ctx, view)
        assert "NO SONGS: CALL THE OPERATOR" in shown(hud)
        assert "INSERT COIN" not in shown(hud) and "PRESS START" not in shown(hud)


def test_flashes_show_in_their_tier_colour_and_fade_as_they_age(hud, ctx, views):
    play = views["play"]
    flash = play.dance.flashes[0]
    middle = (slice(0, H // 2), slice(W // 3, 2 * W // 3))  # clear of the panels
    light = []
    for age in (0.0, 0.4, 0.75):
        aged = tuple(dataclasses.replace(f, age_s=age) for f in play.dance.flashes)
        pixels = draw(hud, ctx, dataclasses.replace(play, dance=dataclasses.replace(
            play.dance, flashes=aged)))[middle]
        if age == 0.0:
            assert near(pixels, (*flash.colour, 1.0), 8).sum() > 100  # solid, in its colour
        light.append((pixels[..., :3] - np.array(BACKGROUND) * 255).clip(0).sum())
    assert light[0] > 1.5 * light[1] > 1.5 * 2 * light[2] > 0


def test_the_countdown_shows_before_the_stretch_starts(hud, ctx, views):
    play = views["play"]
    early = dataclasses.replace(play.dance, music_t_s=play.dance.start_s - 1.5, flashes=())
    assert early.countdown_s == pytest.approx(1.5)
    without = draw(hud, ctx, dataclasses.replace(play, dance=dataclasses.replace(
        play.dance, flashes=())))
    with_count = draw(hud, ctx, dataclasses.replace(play, dance=early))
    middle = (slice(int(H * 0.25), int(H * 0.6)), slice(W // 3, 2 * W // 3))
    assert (np.abs(with_count[middle] - without[middle]).sum(axis=-1) > 60).sum() > 500


def test_descriptions_it_does_not_expect_are_drawn_never_raised(hud, ctx):
    before = hud.fallbacks
    odd = [
        FrameView("bonus_round", 1.0, MappingProxyType({"state": "bonus_round", "stars": 3,
                                                        "nested": {"a": [1, 2.5]}, "x": None}),
                  None, None, None, ("reduced 2D mode (one camera)",)),
        FrameView("select", 1.0, MappingProxyType({"songs": "not a list", "index": "x"}),
                  None, None, None, ()),
        FrameView("select", 1.0, MappingProxyType({"songs": [{"title": None}, 3],
                                                   "index": 7}), None, None, None, ()),
        FrameView("results", 1.0, MappingProxyType({"score": "high", "advice": [None, 3]}),
                  None, None, None, ()),
        FrameView("operator", 1.0, MappingProxyType({"page": "menu", "items": None,
                                                     "cursor": 99}), None, None, None, ()),
        FrameView("operator", 1.0, MappingProxyType({"page": "tracker_test", "markers": [
            {"name": "left_hand", "visible": True, "position_m": ["a", None]}]}),
            None, None, None, ()),
        FrameView("operator", 1.0, MappingProxyType({"page": "new_kind", "title": "New"}),
                  None, None, None, ()),
        FrameView("play", 1.0, MappingProxyType({}), None, None, None, ()),
        FrameView("name_entry", 1.0, MappingProxyType({"name": 1234}), None, None, None, ()),
        FrameView("attract", 1.0, MappingProxyType({"screen": "high_scores",
                                                    "high_scores": {"a": [("X",)]}}),
                  None, None, None, ()),
    ]
    for view in odd:
        pixels = draw(hud, ctx, view)
        assert (~near(pixels, BACKGROUND, 3)).any(), view.state
    assert hud.fallbacks == before  # each drawn as what it is, what it lacks left out
    # Something that breaks a screen's drawing anyway falls back to the plain list of its
    # keys, and says why.
    broken = FrameView("play", 1.0, MappingProxyType({"state": "play", "song": "first-steps"}),
                       "not a dance", None, None, ())
    pixels = draw(hud, ctx, broken)
    assert hud.fallbacks == before + 1 and hud.last_error.startswith("play: AttributeError")
    assert (~near(pixels, BACKGROUND, 3)).any()


def test_the_layout_scales_with_the_picture(hud, ctx, views):
    sizes = {}
    for width, height in ((640, 360), (1280, 720), (1920, 1080)):
        draw(hud, ctx, views["play"], width, height)
        sizes[width] = dict(hud.regions)
        for name, (x, y, w, h) in hud.regions.items():
            assert 0 <= x and x + w <= width and 0 <= y and y + h <= height, (width, name)
    for name, (x, y, w, h) in sizes[1280].items():
        if name == "status":  # as wide as its text, and text does not scale exactly
            continue
        for width in (640, 1920):
            scaled = np.array(sizes[width][name])
            np.testing.assert_allclose(scaled, np.array((x, y, w, h)) * width / 1280, atol=1.5)


def test_a_frame_makes_no_gl_object_and_release_frees_them_all(ctx, views):
    hud = Hud(ctx)
    draw(hud, ctx, views["play"])
    objects = hud.overlay.gl_objects() + (hud.texts.atlas,)
    misses = hud.texts.misses
    for _ in range(20):
        draw(hud, ctx, views["play"])
    assert hud.overlay.gl_objects() + (hud.texts.atlas,) == objects
    assert hud.texts.misses == misses  # the same picture: its strings all from the cache
    assert hud.overlay.draw_calls <= 3
    hud.release()
    assert all(type(thing.mglo).__name__ == "InvalidObject" for thing in objects)


# Reference pictures. Differences of up to 16 of 255 on a channel are ignored: blending and the
# soft edges' float arithmetic may round another way on another Mesa (a level or two over whole
# panels). At most 40 pixels (0.02% of 640 x 360) may differ by more: text is rasterised by the
# FreeType and SDL_ttf inside the pygame wheel, so glyphs are the same wherever the same pygame
# is installed, and GL's rasterisation rules fix which pixels a shape covers. The smallest
# change the HUD can make is bigger than that: one marker light turning red changes 121
# pixels, the credit line missing 125, the score 100 -> 98 (its number and its gauge) 257, the
# combo 7 -> 8 229, a status line missing 874.
@pytest.mark.parametrize("name", ["play", "results"])
def test_the_picture_matches_its_reference(hud, ctx, views, name):
    reference = load_png(IMAGES / f"hud_{name}.png").astype(int)
    pixels = draw(hud, ctx, views[name])
    assert pixels.shape == reference.shape
    difference = np.abs(pixels[..., :3] - reference[..., :3]).max(axis=-1)
    assert (difference > 16).sum() <= 40, \
        f"{(difference > 16).sum()} pixels differ; run tests/make_hud_images.py if meant"


def test_the_overlay_layers_backdrops_shapes_lines_then_text_whatever_the_order_added(ctx, hud):
    from clonemotion.render.gl import framebuffer, release_framebuffer
    from clonemotion.render.overlay import Overlay

    overlay = Overlay(ctx, hud.texts.atlas)
    fbo = framebuffer(ctx, 100, 60)
    try:
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 1.0)
        hud.texts.next_frame()
        overlay.begin(100, 60)
        overlay.text(hud.texts.image("█", 40, (0, 0, 255)), 4, 4)  # a solid block of text
        overlay.disc(30, 30, 20, (0.0, 1.0, 0.0, 1.0))
        overlay.rect(0, 0, 100, 60, (1.0, 0.0, 0.0, 0.5))  # translucent, over the backdrop
        overlay.backdrop(0, 0, 100, 60, (1.0, 1.0, 1.0))  # added last, drawn first
        overlay.flush()
        pixels = np.frombuffer(fbo.read(components=3), np.uint8).reshape(60, 100, 3)[::-1]
    finally:
        overlay.release()
        release_framebuffer(fbo)
    assert tuple(pixels[55, 95]) == pytest.approx((255, 128, 128), abs=2)  # red over white
    assert tuple(pixels[30, 45]) == pytest.approx((0, 255, 0), abs=2)  # the disc over both
    assert tuple(pixels[20, 14]) == pytest.approx((0, 0, 255), abs=2)  # the text over all


def shown(hud):
    return [text for text, _, _ in hud.shown]


@pytest.mark.parametrize("name, expected", [
    ("select", ["CHOOSE A SONG", "First Steps", "Neon Shuffle", "Thunder Stomp",
                "difficulty 2", "1:05", "♪ preview", "stages left 3", "30"]),
    ("calibration", ["STAND IN THE T-POSE", "hold still", "HOLD", "head", "L hand",
                     "R foot"]),
    ("play", ["First Steps", "CloneMotion", "0:10 / 1:05", "SCORE", "100", "7", "COMBO",
              "Perfect", "tracker not answering", "FREE PLAY"]),
    ("results", ["96", "S", "moment by moment 100", "NEW HIGH SCORE  #1", "left hand",
                 "right hand", "95", "left hand: height over the song", "the dance", "you"]),
    ("name_entry", ["NEW HIGH SCORE", "ENTER YOUR NAME", "A"]),
    ("game_over", ["GAME OVER", "continue?  10"]),
    ("attract_logo", ["CloneMotion", "PRESS START", "FREE PLAY"]),
    ("attract_how_to_play", ["HOW TO PLAY", "Perfect", "Good", "OK", "Miss"]),
    ("attract_demo", ["DEMO", "SCORE"]),
    ("attract_high_scores", ["HIGH SCORES", "First Steps", "no scores yet"]),
    ("operator_menu", ["Operator menu", "Songs", "Judge strictness", "normal",
                       "Leave the operator menu"]),
    ("operator_tracker_test", ["Tracker test", "60.0 Hz", "right foot", "not seen", "0%"]),
    ("operator_choice", ["Tracker source", "tracker.source", "auto", "synthetic"]),
    ("operator_lines", ["Devices"]),
    ("operator_pin", ["Operator PIN", "7"]),
    ("operator_confirm", ["Are you sure?", "No", "Yes"]),
    ("operator_sync", ["Sync calibration", "taps 0 of 24", "offset now 0 ms"]),
])
def test_each_screen_shows_what_its_description_says(hud, ctx, views, name, expected):
    draw(hud, ctx, views[name])
    missing = [text for text in expected if text not in shown(hud)]
    assert not missing, (missing, shown(hud))


def test_the_prompt_asks_for_a_coin_only_without_credits(hud, ctx, views):
    logo = views["attract_logo"]
    cases = (("CREDITS 0  1/3", "INSERT COIN"), ("CREDIT 1", "PRESS START"),
             ("FREE PLAY", "PRESS START"), ("", "PRESS START"))
    for credits, prompt in cases:
        # the screen says whether START would begin a game; without that, the credit line
        # tells
        for said in ({"can_start": prompt == "PRESS START"}, {}):
            screen = {key: value for key, value in logo.screen.items() if key != "can_start"}
            view = dataclasses.replace(logo, screen=MappingProxyType(
                {**screen, "credits": credits, **said}))
            draw(hud, ctx, view)
            assert prompt in shown(hud) and (credits in shown(hud) or not credits)
