"""Text on the display: strings drawn by pygame.font land in the atlas in their colour and where
the overlay puts them, a string shown again is not rendered again, and a long run of new
strings keeps a bounded cache on one fixed atlas (evicted strings give their space back; a
string drawn in the current picture is never overwritten under it)."""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

from clonemotion.errors import DisplayError  # noqa: E402
from clonemotion.render.gl import framebuffer, release_framebuffer  # noqa: E402
from clonemotion.render.overlay import Overlay  # noqa: E402
from clonemotion.render.text import BOLD_FONT, REGULAR_FONT, Fonts, TextCache  # noqa: E402

WIDTH, HEIGHT = 320, 120
GOLD = (255, 214, 64)


@pytest.fixture(scope="module")
def fonts():
    return Fonts()


def draw_text(ctx, cache, text, size_px, colour, x=20, y=30, alpha=1.0):
    """The text drawn over black at (x, y): (pixels top row first, its image)."""
    overlay = Overlay(ctx, cache.atlas)
    fbo = framebuffer(ctx, WIDTH, HEIGHT)
    try:
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 1.0)
        cache.next_frame()
        image = cache.image(text, size_px, colour)
        overlay.begin(WIDTH, HEIGHT)
        overlay.text(image, x, y, (1.0, 1.0, 1.0, alpha))
        overlay.flush()
        pixels = np.frombuffer(fbo.read(components=3), np.uint8).reshape(HEIGHT, WIDTH, 3)
        return pixels[::-1].astype(int), image
    finally:
        overlay.release()
        release_framebuffer(fbo)


def test_text_lands_where_it_is_put_in_its_colour(ctx, fonts):
    cache = TextCache(ctx, fonts=fonts)
    pixels, image = draw_text(ctx, cache, "Perfect", 30, GOLD)
    lit = pixels.max(axis=2) > 40
    rows, columns = np.nonzero(lit)
    assert lit.sum() > 150  # glyphs, not a speck
    # Every lit pixel inside the string's box at (20, 30); nothing outside it.
    assert columns.min() >= 20 and columns.max() < 20 + image.width
    assert rows.min() >= 30 and rows.max() < 30 + image.height
    # The glyphs' solid middles are the colour asked for (edges are blended with the black).
    solid = pixels[pixels.sum(axis=2) > 0.9 * sum(GOLD)]
    assert len(solid) > 30
    np.testing.assert_allclose(solid.mean(axis=0), GOLD, atol=6)
    cache.release()


def test_the_overlay_alpha_fades_a_string_without_a_new_image(ctx, fonts):
    cache = TextCache(ctx, fonts=fonts)
    full, _ = draw_text(ctx, cache, "Good", 30, (80, 220, 120))
    half, _ = draw_text(ctx, cache, "Good", 30, (80, 220, 120), alpha=0.5)
    assert cache.misses == 1 and cache.hits == 1
    assert half.sum() == pytest.approx(0.5 * full.sum(), rel=0.05)
    cache.release()


def test_a_string_shown_again_is_a_cache_hit_and_colour_size_and_weight_are_other_strings(
        ctx, fonts):
    cache = TextCache(ctx, fonts=fonts)
    first = cache.image("COMBO", 22, GOLD)
    assert cache.image("COMBO", 22, GOLD) is first
    assert (cache.hits, cache.misses) == (1, 1)
    others = [cache.image("COMBO", 22, (255, 255, 255)), cache.image("COMBO", 23, GOLD),
              cache.image("COMBO", 22, GOLD, bold=True)]
    assert cache.misses == 4 and len(cache) == 4
    assert all(other is not first for other in others)
    assert others[2].width > first.width  # bold is wider
    assert cache.image("", 22) is None and len(cache) == 4
    cache.release()


def test_the_cache_holds_at_most_its_capacity_and_evicted_strings_render_again(ctx, fonts):
    cache = TextCache(ctx, capacity=4, fonts=fonts)
    for k in range(6):
        cache.image(f"line {k}", 18)
    assert len(cache) == 4 and cache.evictions == 2
    assert ("line 0", 18, (255, 255, 255), False) not in cache
    assert ("line 5", 18, (255, 255, 255), False) in cache
    cache.image("line 0", 18)
    assert cache.misses == 7  # rendered again
    cache.release()


def test_a_long_run_of_new_strings_reuses_one_atlas_and_keeps_the_current_picture(ctx, fonts):
    # Small pages fill quickly: each picture shows the same title, a line made once and kept on
    # another page, and new numbers (a clock), so pages must be emptied while in use.
    cache = TextCache(ctx, capacity=64, fonts=fonts, page_size=(128, 64), pages=2)
    atlas = cache.atlas
    for frame in range(300):
        cache.next_frame()
        texts = ["SCORE", "kept line"] + [f"{frame}:{k:02d}" for k in range(3)]
        images = [cache.image(text, 16) for text in texts]
        assert all(image is not None for image in images)
        # Every string of this picture still owns its place: none was evicted, and no two of
        # them overlap in the atlas (one emptied under the others would).
        assert all((text, 16, (255, 255, 255), False) in cache for text in texts)
        boxes = [(i.page, round(i.u0 * 128), round(i.v0 * 64), i.ink_w, i.ink_h)
                 for i in images]
        for a, box in enumerate(boxes):
            for other in boxes[a + 1:]:
                assert box[0] != other[0] or box[1] + box[3] <= other[1] or \
                    other[1] + other[3] <= box[1] or box[2] + box[4] <= other[2] or \
                    other[2] + other[4] <= box[2]
        assert len(cache) <= 64
    assert cache.atlas is atlas and cache.evictions > 500 and cache.moved > 0
    assert cache.dropped == 0
    cache.release()
    assert type(atlas.mglo).__name__ == "InvalidObject"  # released


def test_a_string_moved_while_its_picture_is_made_is_drawn_from_its_new_place(ctx, fonts):
    cache = TextCache(ctx, capacity=64, fonts=fonts, page_size=(96, 40), pages=1)
    overlay = Overlay(ctx, cache.atlas)
    fbo = framebuffer(ctx, WIDTH, HEIGHT)
    try:
        fbo.use()
        for frame in range(2):
            fbo.clear(0.0, 0.0, 0.0, 1.0)
            cache.next_frame()
            overlay.begin(WIDTH, HEIGHT)
            overlay.text(cache.image("Miss", 16, (240, 70, 70)), 10, 10)
            moved = cache.moved
            for k in range(6):  # fill the only page: it is emptied and "Miss" moves
                cache.image(f"filler {frame}{k}", 16)
            overlay.flush()
            pixels = np.frombuffer(fbo.read(components=3), np.uint8).reshape(HEIGHT, WIDTH, 3)
        assert cache.moved > moved
        red = (pixels[..., 0] > 200) & (pixels[..., 1] < 110)
        assert red.sum() > 20  # still "Miss" in red, not a filler's white
        assert not ((pixels[..., 0] > 200) & (pixels[..., 1] > 200)).any()
    finally:
        overlay.release()
        release_framebuffer(fbo)
        cache.release()


def test_a_picture_with_more_text_than_the_atlas_drops_strings_and_the_next_recovers(
        ctx, fonts):
    cache = TextCache(ctx, capacity=64, fonts=fonts, page_size=(64, 32), pages=1)
    cache.next_frame()
    images = [cache.image(f"word {k}", 16) for k in range(12)]
    drawn = [image for image in images if image is not None]
    assert drawn and cache.dropped == len(images) - len(drawn) > 0
    cache.next_frame()
    assert cache.image("word 11", 16) is not None
    cache.release()


def test_fit_and_wrap_keep_lines_within_the_width(ctx, fonts):
    cache = TextCache(ctx, fonts=fonts)
    long = "Your right arm moves too little all through the song, mostly in the chorus"
    cut = cache.fit(long, 20, 200)
    assert cut.endswith("…") and cache.size(cut, 20)[0] <= 200
    assert cache.fit("short", 20, 200) == "short"
    lines = cache.wrap(long, 20, 260)
    assert len(lines) > 1 and " ".join(lines) == long
    assert all(cache.size(line, 20)[0] <= 260 for line in lines)
    two = cache.wrap(long, 20, 200, max_lines=2)
    assert len(two) == 2 and two[-1].endswith("…")
    cache.release()


def test_a_missing_font_names_the_file_and_what_to_do(tmp_path):
    with pytest.raises(DisplayError, match=rf"{REGULAR_FONT}.*missing.*assets/fonts"):
        Fonts(tmp_path)


def test_an_unreadable_font_names_the_file(tmp_path):
    for name in (REGULAR_FONT, BOLD_FONT):
        (tmp_path / name).write_bytes(b"not a font at all")
    fonts = Fonts(tmp_path)
    with pytest.raises(DisplayError, match=rf"{REGULAR_FONT}.*cannot be read"):
        fonts.font(20)


def test_only_a_strings_ink_is_kept_and_drawn_where_the_box_puts_it(ctx, fonts):
    cache = TextCache(ctx, fonts=fonts)
    padded = cache.image("   -   ", 30)
    assert padded.ink_w < padded.width / 3 and padded.ink_h < padded.height / 3
    assert padded.left > 0 and padded.top > 0
    pixels, image = draw_text(ctx, cache, "   -   ", 30, (255, 255, 255), x=20, y=30)
    rows, columns = np.nonzero(pixels.max(axis=2) > 40)
    assert columns.min() >= 20 + image.left and columns.max() < 20 + image.left + image.ink_w
    assert rows.min() >= 30 + image.top and rows.max() < 30 + image.top + image.ink_h
    assert cache.image(" ", 30).ink_w == 1  # a space is one transparent pixel
    cache.release()
