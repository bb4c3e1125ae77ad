"""Text for the display: strings drawn by ``pygame.font`` into RGBA images kept in one texture
atlas (a 2D texture array of a few pages), so a string shown every frame is rendered once, the
whole 2D layer draws with one texture in one call, and a long run holds a fixed set of GL objects.

The cache is a bounded LRU over strings, keyed by (text, size, colour, bold). Strings are packed
on shelves of a page; when no page has room the least recently drawn page is emptied (its
strings evicted, their space released for new ones) and filled again. A string of the picture
being made (:meth:`TextCache.next_frame` counts pictures) is never lost that way: it is drawn
again onto the emptied page, its :class:`TextImage` updated in place.

Conventions: sizes are pixel heights of the font (``size_px``, pygame's size); colours are
0..255 RGB; an image's rows run top to bottom (``v0`` is its top edge in the atlas). An image's
RGB is the colour everywhere and its alpha the glyph coverage (straight alpha, as SDL_ttf's
blended mode gives it), so fading a string is the overlay's vertex alpha, not a new image. The
atlas is sampled NEAREST: text is drawn at whole pixels, one texel per pixel.

Only ``pygame.font.init()`` is needed: no display, no window.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

import moderngl
import pygame
import pygame.font

from clonemotion.assets import assets_folder
from clonemotion.errors import DisplayError

ASSETS = assets_folder()
FONTS = ASSETS / "fonts"
REGULAR_FONT = "DejaVuSans.ttf"
BOLD_FONT = "DejaVuSans-Bold.ttf"
TEXT_CACHE_SIZE = 512  # strings; a busy screen shows about 60
PAGE_SIZE = (2048, 1024)  # the widest line at 1920 x 1080 fits
PAGES = 3
PADDING_PX = 1
MEASURE_CACHE_SIZE = 2048
MIN_SIZE_PX = 6
MAX_SIZE_PX = 400


@dataclass(slots=True)
class TextImage:
    """A rendered string: its box is ``width`` x ``height`` pixels (the advance and the line),
    ``ascent_px`` from its top edge down to the baseline; only its ink, ``ink_w`` x ``ink_h``
    pixels from ``(left, top)`` of the box, is kept, at ``(u0, v0)``..``(u1, v1)`` of the atlas's
    ``page`` (a quad over the empty rest of the box would cost llvmpipe its pixels). The cache
    moves an image (changing these in place) when it must empty the page it is on while a
    picture that shows it is being made, so the overlay reads them when it draws."""

    page: int
    u0: float
    v0: float
    u1: float
    v1: float
    width: int
    height: int
    ascent_px: int
    left: int = 0
    top: int = 0
    ink_w: int = 0
    ink_h: int = 0


class _Page:
    """One layer of the atlas: shelves (top, height, next free x) filled left to right."""

    def __init__(self) -> None:
        self.shelves: list[list[int]] = []
        self.keys: set[tuple] = set()
        self.used_frame = -1

    def place(self, width: int, height: int, page_w: int, page_h: int) -> tuple[int, int] | None:
        for shelf in self.shelves:  # a shelf of about this height with room left
            top, shelf_h, x = shelf
            if height <= shelf_h <= height + max(4, height // 4) and x + width <= page_w:
                shelf[2] = x + width + PADDING_PX
                return x, top
        top = self.shelves[-1][0] + self.shelves[-1][1] + PADDING_PX if self.shelves else 0
        if top + height > page_h:
            return None
        self.shelves.append([top, height, width + PADDING_PX])
        return 0, top


class Fonts:
    """The bundled fonts at every size asked for (pygame ``Font`` objects, made once each)."""

    def __init__(self, folder: Path = FONTS) -> None:
        pygame.font.init()
        self.folder = Path(folder)
        self.files = {False: self.folder / REGULAR_FONT, True: self.folder / BOLD_FONT}
        for path in self.files.values():
            self._check(path)
        self._fonts: dict[tuple[int, bool], pygame.font.Font] = {}

    @staticmethod
    def _check(path: Path) -> None:
        if not path.is_file():
            raise DisplayError(f"{path}: the display's font is missing: restore assets/fonts "
                               f"from the repository (git checkout -- assets/fonts)")

    def font(self, size_px: int, bold: bool = False) -> pygame.font.Font:
        size = int(min(max(size_px, MIN_SIZE_PX), MAX_SIZE_PX))
        key = (size, bool(bold))
        font = self._fonts.get(key)
        if font is None:
            path = self.files[bool(bold)]
            try:
                font = pygame.font.Font(str(path), size)
                font.render("Ag", True, (255, 255, 255))  # SDL_ttf opens some junk lazily
            except (OSError, pygame.error) as error:
                raise DisplayError(f"{path}: the display's font cannot be read ({error}): "
                                   f"restore assets/fonts from the repository "
                                   f"(git checkout -- assets/fonts)") from None
            self._fonts[key] = font
        return font


class TextCache:
    """Strings as images in one atlas (``atlas``, a texture array of ``pages`` layers of
    ``page_size`` pixels), cached by (text, size, colour, bold), at most ``capacity`` strings;
    ``hits``, ``misses`` and ``evictions`` count what the cache did."""

    def __init__(self, ctx: moderngl.Context, capacity: int = TEXT_CACHE_SIZE,
                 fonts: Fonts | None = None, page_size: tuple[int, int] = PAGE_SIZE,
                 pages: int = PAGES) -> None:
        if capacity < 1 or pages < 1:
            raise ValueError("a text cache holds at least one string on one page")
        self.ctx = ctx
        self.capacity = capacity
        self.fonts = fonts if fonts is not None else Fonts()
        self.page_size = (int(page_size[0]), int(page_size[1]))
        self.atlas = ctx.texture_array((*self.page_size, pages), 4)
        self.atlas.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.atlas.repeat_x = self.atlas.repeat_y = False
        self._pages = [_Page() for _ in range(pages)]
        self._images: OrderedDict[tuple, TextImage] = OrderedDict()
        self._sizes: OrderedDict[tuple, tuple[int, int]] = OrderedDict()
        self._used: dict[tuple, int] = {}  # the frame each string was last asked for in
        self.frame = 0
        self.hits = 0
        self.misses = 0
        self.evictions = 0
        self.moved = 0  # strings drawn again onto an emptied page (in the current picture)
        self.dropped = 0  # strings not drawn: the current picture's text fills the atlas

    def __len__(self) -> int:
        return len(self._images)

    def __contains__(self, key: tuple) -> bool:
        return key in self._images

    def next_frame(self) -> None:
        """A new picture begins: pages drawn from before it may be emptied again."""
        self.frame += 1

    def image(self, text: str, size_px: int, colour: tuple[int, int, int] = (255, 255, 255),
              bold: bool = False) -> TextImage | None:
        """The string's image (None for an empty string: nothing to draw)."""
        if not text:
            return None
        key = (text, int(size_px), tuple(int(c) for c in colour[:3]), bool(bold))
        image = self._images.get(key)
        if image is not None:
            self._images.move_to_end(key)
            self._pages[image.page].used_frame = self._used[key] = self.frame
            self.hits += 1
            return image
        self.misses += 1
        image = self._render(*key)
        if image is None:
            self.dropped += 1
            return None
        self._images[key] = image
        self._used[key] = self.frame
        self._pages[image.page].keys.add(key)
        while len(self._images) > self.capacity:
            old, evicted = self._images.popitem(last=False)
            self._pages[evicted.page].keys.discard(old)
            del self._used[old]
            self.evictions += 1
        return image

    def _render(self, text: str, size_px: int, colour: tuple[int, int, int],
                bold: bool) -> TextImage | None:
        ink, box, ascent = self._surface(text, size_px, colour, bold)
        where = self._place(*ink.get_size())
        if where is None:
            return None
        image = TextImage(0, 0.0, 0.0, 0.0, 0.0, box.width, box.height, ascent, box.x, box.y)
        self._store(image, ink, *where)
        return image

    def _surface(self, text: str, size_px: int, colour: tuple[int, int, int],
                 bold: bool) -> tuple[pygame.Surface, pygame.Rect, int]:
        """The string's ink (32-bit with alpha, at most a page), its box (size, and where the
        ink is in it) and the font's ascent."""
        font = self.fonts.font(size_px, bold)
        page_w, page_h = self.page_size
        if font.size(text)[0] > page_w:
            text = self.fit(text, size_px, page_w, bold)
        surface = font.render(text, True, colour)
        if surface.get_width() < 1 or surface.get_height() < 1:  # only zero-width characters
            surface = pygame.Surface((1, max(1, font.get_height())), pygame.SRCALPHA)
        if surface.get_bitsize() != 32 or not surface.get_flags() & pygame.SRCALPHA:
            surface = _with_alpha(surface)
        width, height = surface.get_size()
        ink = surface.get_bounding_rect(min_alpha=1).clip(pygame.Rect(0, 0, width, page_h))
        if ink.width < 1 or ink.height < 1:  # spaces: a transparent pixel
            ink = pygame.Rect(0, 0, 1, 1)
        box = pygame.Rect(ink.x, ink.y, width, height)  # x, y: where the ink starts
        return surface.subsurface(ink).copy(), box, font.get_ascent()

    def _store(self, image: TextImage, ink: pygame.Surface, page: int, x: int,
               y: int) -> None:
        """Write a string's ink at ``(x, y)`` of a page and point its image there."""
        page_w, page_h = self.page_size
        width, height = ink.get_size()
        self.atlas.write(pygame.image.tobytes(ink, "RGBA"),
                         viewport=(x, y, page, width, height, 1))
        self._pages[page].used_frame = self.frame
        image.page, image.ink_w, image.ink_h = page, width, height
        image.u0, image.v0 = x / page_w, y / page_h
        image.u1, image.v1 = (x + width) / page_w, (y + height) / page_h

    def _place(self, width: int, height: int) -> tuple[int, int, int] | None:
        page_w, page_h = self.page_size
        for number, page in enumerate(self._pages):
            spot = page.place(width, height, page_w, page_h)
            if spot is not None:
                return number, *spot
        # No room: empty the page drawn from longest ago. If every page is in this picture,
        # the strings of the picture on it are drawn again onto it first (moved in place).
        number = min(range(len(self._pages)), key=lambda n: self._pages[n].used_frame)
        self._empty(number)
        spot = self._pages[number].place(width, height, page_w, page_h)
        return None if spot is None else (number, *spot)

    def _empty(self, number: int) -> None:
        """Evict the strings on a page and give its space back, but for those asked for in the
        current picture, which are drawn again onto it."""
        page_w, page_h = self.page_size
        page = self._pages[number]
        keep = []
        for key in page.keys:
            if self._used.get(key) == self.frame:
                keep.append(key)
            elif self._images.pop(key, None) is not None:
                del self._used[key]
                self.evictions += 1
        page.keys.clear()
        page.shelves.clear()
        for key in sorted(keep, key=lambda k: -self._images[k].ink_h):  # tall first: packs
            surface, _, _ = self._surface(*key)
            spot = page.place(*surface.get_size(), page_w, page_h)
            if spot is None:  # packed in another order they may not all fit again
                del self._images[key], self._used[key]
                self.evictions += 1
                continue
            self._store(self._images[key], surface, number, *spot)
            page.keys.add(key)
            self.moved += 1

    def size(self, text: str, size_px: int, bold: bool = False) -> tuple[int, int]:
        """The string's width and height in pixels, without rendering it."""
        key = (text, int(size_px), bool(bold))
        size = self._sizes.get(key)
        if size is None:
            font = self.fonts.font(size_px, bold)
            size = font.size(text) if text else (0, font.get_height())
            self._sizes[key] = size
            if len(self._sizes) > MEASURE_CACHE_SIZE:
                self._sizes.popitem(last=False)
        return size

    def line_height(self, size_px: int, bold: bool = False) -> int:
        return self.fonts.font(size_px, bold).get_linesize()

    def fit(self, text: str, size_px: int, max_width: float, bold: bool = False) -> str:
        """The string, cut with an ellipsis where it is wider than ``max_width`` pixels."""
        if self.size(text, size_px, bold)[0] <= max_width:
            return text
        low, high = 0, len(text)
        while low < high:  # the longest prefix that fits with the ellipsis
            middle = (low + high + 1) // 2
            if self.size(text[:middle].rstrip() + "…", size_px, bold)[0] <= max_width:
                low = middle
            else:
                high = middle - 1
        return text[:low].rstrip() + "…" if low else "…"

    def wrap(self, text: str, size_px: int, max_width: float, bold: bool = False,
             max_lines: int = 0) -> list[str]:
        """The string broken into lines at spaces, each at most ``max_width`` pixels (a word
        wider than that is cut); with ``max_lines`` the last line shown ends in an ellipsis."""
        lines: list[str] = []
        for paragraph in str(text).split("\n"):
            line = ""
            for word in paragraph.split(" "):
                candidate = f"{line} {word}" if line else word
                if self.size(candidate, size_px, bold)[0] <= max_width or not line:
                    line = candidate
                else:
                    lines.append(line)
                    line = word
            lines.append(line)
        lines = [self.fit(line, size_px, max_width, bold) for line in lines]
        if max_lines and len(lines) > max_lines:
            lines = lines[:max_lines]
            lines[-1] = self.fit(lines[-1] + " …", size_px, max_width, bold)
        return lines

    def release(self) -> None:
        """Release the atlas (the cache cannot draw afterwards)."""
        self._images.clear()
        self._used.clear()
        for page in self._pages:
            page.keys.clear()
            page.shelves.clear()
        self.atlas.release()


def _with_alpha(surface: pygame.Surface) -> pygame.Surface:
    """A 32-bit per-pixel-alpha copy of a surface without a display to convert against."""
    copy = pygame.Surface(surface.get_size(), pygame.SRCALPHA, 32)
    copy.blit(surface, (0, 0))
    return copy
