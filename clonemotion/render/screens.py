"""The 2D HUD and every screen's text and shapes, drawn over the 3D scene from a
:class:`~clonemotion.render.view.FrameView` (the renderer's overlay: ``draw`` and ``release``).

One drawing function per screen state, chosen by ``view.state``; the screen's own description
(``view.screen``, what ``Machine.view`` gives) says what to show, and any state or page this
module does not know is shown as its name and keys. A value missing or of the wrong type is
drawn as absent, never raised: a screen that fails anyway is drawn again as that plain list
(``Hud.fallbacks`` counts it), so the cabinet's display cannot die of a screen's description.
The 3D parts (the character, the ghosts, the flashes' rings, the calibration silhouette) are the
scene's; this layer draws what is flat.

Layout: pixels, origin top left; every size is a 1280 x 720 design size times
``scale = min(width / 1280, height / 720)``, so the picture looks the same at 640 x 360 and
1920 x 1080. Colours are straight-alpha RGBA 0..1. The player's left (markers, ghosts) is on the
screen's left, as in a mirror. ``Hud.regions`` keeps where the last picture put its gauges and
its curve, and ``Hud.shown`` its strings (pixels), for the tests and for anything else that
must point at them.

Cost: three or four draw calls per picture (see :mod:`clonemotion.render.overlay`); text from
the cache's atlas (a string is rendered once while it stays in use); no GL object is made per
frame. The play HUD at 1280 x 720 takes about 1.1 ms on llvmpipe (``tests/make_hud_images.py
--bench``); the 2D screens' big panels are opaque backdrops, the cheapest pixels there are.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import moderngl
import numpy as np

from clonemotion.evaluate.judge import Tier
from clonemotion.game.states import NAME_LENGTH
from clonemotion.kinematics.markers import MARKER_WORDS, MARKERS
from clonemotion.render.overlay import Colour, Overlay
from clonemotion.render.text import TEXT_CACHE_SIZE, TextCache
from clonemotion.render.view import FLASH_S, FrameView

DESIGN_W, DESIGN_H = 1280, 720

WHITE: Colour = (1.0, 1.0, 1.0, 1.0)
DIM: Colour = (0.72, 0.76, 0.84, 1.0)
FAINT: Colour = (0.5, 0.54, 0.62, 1.0)
ACCENT: Colour = (0.25, 0.78, 1.0, 1.0)
GOLD: Colour = (1.0, 0.84, 0.25, 1.0)
AMBER: Colour = (1.0, 0.68, 0.2, 1.0)
ALERT: Colour = (1.0, 0.36, 0.3, 1.0)
SEEN: Colour = (0.3, 0.9, 0.4, 1.0)
UNSEEN: Colour = (0.9, 0.22, 0.2, 1.0)
PANEL: Colour = (0.03, 0.04, 0.08, 0.62)
BACKDROP = (0.035, 0.04, 0.075)  # opaque: the 2D screens' whole panels
TRACK: Colour = (1.0, 1.0, 1.0, 0.14)
REFERENCE: Colour = (0.92, 0.94, 1.0, 1.0)
PLAYER: Colour = (1.0, 0.55, 0.15, 1.0)
MARKED: Colour = (0.25, 0.78, 1.0, 0.22)
GRADE_COLOURS = {"S": GOLD, "A": (0.4, 0.95, 0.5, 1.0), "B": ACCENT,
                 "C": (0.75, 0.75, 0.9, 1.0), "D": AMBER, "E": ALERT}
TIER_RANK = {tier.title: rank for rank, tier in enumerate(Tier)}
MARKER_SHORT = {"head": "head", "left_hand": "L hand", "right_hand": "R hand",
                "left_foot": "L foot", "right_foot": "R foot"}
# Where each marker's light sits in the little body (units of the light spacing; screen left is
# the player's left).
MARKER_SPOTS = {"head": (0.0, -1.5), "left_hand": (-1.6, -0.55), "right_hand": (1.6, -0.55),
                "left_foot": (-0.75, 1.15), "right_foot": (0.75, 1.15)}
ATTRACT_STEPS = (
    "Put on the five markers: one on your head, one on each hand and each foot.",
    "Stand on the mat facing the screen and hold your arms out to be measured.",
    "Dance with the character as with a mirror: your left is on the left.",
    "Match each posture as its ghost slides into the character.",
    "After the song: your score, what to work on, and a practice of it.",
)


def _number(value: Any, default: float | None = None) -> float | None:
    """A finite number from a screen's value, or ``default``."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.number):
        return default
    value = float(value)
    return value if math.isfinite(value) else default


def _clamp(value: float, low: float = 0.0, high: float = 1.0) -> float:
    return low if value < low else high if value > high else value


def _text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def _sequence(value: Any) -> Sequence:
    return value if isinstance(value, list | tuple) else ()


def _mapping(value: Any) -> Mapping:
    return value if isinstance(value, Mapping) else {}


def _clock(seconds: float) -> str:
    seconds = max(0.0, seconds)
    return f"{int(seconds // 60)}:{int(seconds % 60):02d}"


def _with_alpha(colour: Colour, alpha: float) -> Colour:
    return (colour[0], colour[1], colour[2], colour[3] * alpha)


def _score_colour(score: float) -> Colour:
    if score >= 80:
        return GOLD
    if score >= 60:
        return SEEN
    if score >= 40:
        return ACCENT
    return AMBER


STATUS_SIZE = 18  # the status lines' text


def _blink(now_s: float, period_s: float = 1.0, on: float = 0.65) -> bool:
    return (now_s % period_s) < on * period_s


def _can_start(screen: Mapping) -> bool:
    """Whether START begins a game: the screen says so, or its credit line does ('' at home,
    'FREE PLAY', 'CREDITS 2')."""
    if isinstance(screen.get("can_start"), bool):
        return screen["can_start"]
    credits = _text(screen.get("credits"))
    if not credits or "FREE PLAY" in credits:
        return True
    found = re.search(r"CREDITS?\s+(\d+)", credits)
    return bool(found and int(found.group(1)) > 0)


class Hud:
    """The overlay the renderer draws after the scene: ``draw(view, width, height)`` into the
    bound framebuffer (blended, nothing cleared), ``release()`` frees its GL objects."""

    def __init__(self, ctx: moderngl.Context, text_cache_size: int = TEXT_CACHE_SIZE) -> None:
        self.ctx = ctx
        self.texts = TextCache(ctx, text_cache_size)
        self.overlay = Overlay(ctx, self.texts.atlas)
        self.regions: dict[str, tuple[float, float, float, float]] = {}
        self.shown: list[tuple[str, float, float]] = []  # the last picture's strings, (x, y)
        self.curve_range: tuple[float, float, float, float] | None = None
        self.fallbacks = 0
        self.last_error: str | None = None
        self.width = self.height = 1
        self.scale = 1.0
        self.now_s = 0.0
        self._screens: dict[str, Callable[[FrameView], None]] = {
            "attract": self._attract, "select": self._select,
            "calibration": self._calibration, "play": self._play, "practice": self._play,
            "results": self._results, "name_entry": self._name_entry,
            "practice_offer": self._practice_offer, "game_over": self._game_over,
            "operator": self._operator}
        self.status_lines: list[str] = []  # this picture's (see draw)

    # -- the overlay's interface ------------------------------------------------------------

    def draw(self, view: FrameView, width: int, height: int) -> None:
        self.width, self.height = max(int(width), 1), max(int(height), 1)
        self.scale = min(self.width / DESIGN_W, self.height / DESIGN_H)
        self.now_s = float(view.now_s)
        self.texts.next_frame()
        self.overlay.begin(self.width, self.height)
        self.regions = {}
        self.shown = []
        self.curve_range = None
        screen = view.screen if isinstance(view.screen, Mapping) else {}
        notices = screen.get("notices")
        self.status_lines = [_text(line) for line in [
            *view.status, *(notices if isinstance(notices, (list, tuple)) else ())]
            if _text(line)]
        draw = self._screens.get(view.state, self._generic)
        try:
            draw(view)
        except (KeyError, IndexError, TypeError, ValueError, AttributeError,
                ZeroDivisionError) as error:
            self.fallbacks += 1
            self.last_error = f"{view.state}: {type(error).__name__}: {error}"
            self.overlay.begin(self.width, self.height)
            self.regions = {}
            self.shown = []
            self._generic(view)
        if view.state != "operator":
            self._credits(screen)
        self._status(self.status_lines)
        self.overlay.flush()

    def release(self) -> None:
        self.overlay.release()
        self.texts.release()

    # -- drawing helpers (design pixels times the scale) ------------------------------------

    def px(self, value: float) -> float:
        return value * self.scale

    def size(self, design_px: float) -> int:
        return max(7, round(design_px * self.scale))

    def put(self, text: Any, x: float, y: float, size: float, colour: Colour = WHITE, *,
            bold: bool = False, align: str = "left", anchor: str = "top", alpha: float = 1.0,
            max_width: float | None = None) -> tuple[int, int]:
        """A string at ``(x, y)`` (pixels; ``align`` left/centre/right, ``anchor`` top/middle/
        bottom/baseline), ``size`` in design pixels; its width and height."""
        text = _text(text)
        if not text:
            return 0, 0
        size_px = self.size(size)
        if max_width is not None:
            text = self.texts.fit(text, size_px, max_width, bold)
        image = self.texts.image(text, size_px, tuple(round(255 * c) for c in colour[:3]), bold)
        if image is None:
            return 0, 0
        if align == "centre":
            x -= image.width / 2
        elif align == "right":
            x -= image.width
        if anchor == "middle":
            y -= image.height / 2
        elif anchor == "bottom":
            y -= image.height
        elif anchor == "baseline":
            y -= image.ascent_px
        self.overlay.text(image, x, y, (1.0, 1.0, 1.0, colour[3] * alpha))
        self.shown.append((text, x, y))
        return image.width, image.height

    def paragraph(self, text: Any, x: float, y: float, size: float, width: float,
                  colour: Colour = WHITE, *, bold: bool = False, align: str = "left",
                  max_lines: int = 0, spacing: float = 1.15) -> float:
        """Text wrapped to ``width`` pixels from ``y`` down; the y below it."""
        size_px = self.size(size)
        step = self.texts.line_height(size_px, bold) * spacing
        for line in self.texts.wrap(_text(text), size_px, width, bold, max_lines):
            self.put(line, x, y, size, colour, bold=bold, align=align)
            y += step
        return y

    def panel(self, x: float, y: float, w: float, h: float, colour: Colour = PANEL) -> None:
        self.overlay.rect(x, y, w, h, colour)

    def bar(self, name: str, x: float, y: float, w: float, h: float, fraction: float,
            colour: Colour, track: Colour = TRACK) -> None:
        """A gauge filled ``fraction`` (0..1) from the left; its rectangle kept in regions."""
        fraction = _clamp(float(fraction))
        self.overlay.rect(x, y, w, h, track)
        self.overlay.rect(x, y, w * fraction, h, colour)
        self.regions[name] = (x, y, w, h)

    def title(self, text: str, y: float | None = None, colour: Colour = WHITE,
              size: float = 44) -> float:
        """A screen's heading, centred; the y below it."""
        y = self.px(40) if y is None else y
        _, height = self.put(text, self.width / 2, y, size, colour, bold=True, align="centre",
                             max_width=self.width - self.px(80))
        return y + height

    def prompt(self, screen: Mapping, y: float | None = None) -> None:
        """PRESS START or INSERT COIN, blinking; with no song to play, that it is out of order
        (no coin should go in). Above the status lines, however many there are."""
        y = self.height - self.px(92) if y is None else y
        y = min(y, self._status_top() - self.texts.line_height(self.size(34)) - self.px(6))
        if screen.get("no_songs") is True:
            self.put("NO SONGS: CALL THE OPERATOR", self.width / 2, y, 34, ALERT, bold=True,
                     align="centre")
        elif _blink(self.now_s):
            text = "PRESS START" if _can_start(screen) else "INSERT COIN"
            self.put(text, self.width / 2, y, 34, GOLD, bold=True, align="centre")

    def lights(self, seen: Sequence[bool], cx: float, cy: float, spacing: float = 34) -> None:
        """The five markers as lights in a little body: green seen, red not."""
        step, radius = self.px(spacing), self.px(spacing * 0.32)
        for k, name in enumerate(MARKERS):
            dx, dy = MARKER_SPOTS[name]
            x, y = cx + dx * step, cy + dy * step
            on = bool(seen[k]) if k < len(seen) else False
            self.overlay.disc(x, y, radius + self.px(2), (0.0, 0.0, 0.0, 0.55))
            self.overlay.disc(x, y, radius, SEEN if on else UNSEEN)
            self.regions[f"light_{name}"] = (x - radius, y - radius, 2 * radius, 2 * radius)
            self.put(MARKER_SHORT[name], x, y + radius + self.px(3), 13, WHITE if on else DIM,
                     align="centre")

    def _credits(self, screen: Mapping) -> None:
        credits = _text(screen.get("credits"))
        if credits:
            self.put(credits, self.width - self.px(20), self.height - self.px(14), 18, DIM,
                     align="right", anchor="bottom")

    def _status_step(self) -> float:
        return self.texts.line_height(self.size(STATUS_SIZE)) + self.px(4)

    def _status_top(self) -> float:
        """Where the status lines' box begins (the picture's bottom without any)."""
        if not self.status_lines:
            return float(self.height)
        return self.height - self.px(12) - self._status_step() * len(self.status_lines) \
            - self.px(4)

    def _status(self, status: Sequence[str]) -> None:
        """The host's status lines (no tracker, no sound, reduced mode) and what the cabinet
        said a moment ago (a coin counted, a song too long), on every screen."""
        lines = [_text(line) for line in status if _text(line)]
        if not lines:
            return
        size = STATUS_SIZE
        step = self._status_step()
        width = self.width - 2 * self.px(240)
        top = self.height - self.px(12) - step * len(lines)
        widths = [self.texts.size(self.texts.fit(line, self.size(size), width),
                                  self.size(size))[0] for line in lines]
        box = max(widths) + self.px(24)
        self.panel(self.width / 2 - box / 2, top - self.px(4), box, step * len(lines) +
                   self.px(6), (0.12, 0.06, 0.0, 0.78))
        self.regions["status"] = (self.width / 2 - box / 2, top - self.px(4), box,
                                  step * len(lines) + self.px(6))
        for k, line in enumerate(lines):
            self.put(line, self.width / 2, top + k * step, size, AMBER, align="centre",
                     max_width=width)

    # -- dancing screens (play, practice, the attract demo) ---------------------------------

    def _play(self, view: FrameView) -> None:
        screen = view.screen
        if view.dance is None:  # the play screen without its figures: what the screen says
            self._generic(view)
            return
        self._dance(view)
        if view.state == "practice":  # under the song's panel: which step this is
            m = self.px(24)
            banner = _text(screen.get("title")) or "Practice"
            self.panel(m - self.px(12), m + self.px(92), self.px(444), self.px(40))
            self.put(banner, m, m + self.px(112), 22, ACCENT, bold=True, anchor="middle",
                     max_width=self.px(420))

    def _dance(self, view: FrameView) -> None:
        dance = view.dance
        w, m = self.width, self.px(24)
        # Song, artist, progress (top left).
        panel_w = self.px(420)
        self.panel(m - self.px(12), m - self.px(10), panel_w + self.px(24), self.px(96))
        self.put(dance.title, m, m, 30, WHITE, bold=True, max_width=panel_w)
        self.put(dance.artist, m, m + self.px(38), 18, DIM, max_width=panel_w * 0.7)
        elapsed = _clamp(dance.music_t_s - dance.start_s, 0.0, dance.end_s - dance.start_s)
        self.put(f"{_clock(elapsed)} / {_clock(dance.end_s - dance.start_s)}", m + panel_w,
                 m + self.px(40), 16, DIM, align="right")
        self.bar("progress", m, m + self.px(68), panel_w, self.px(8), dance.progress, ACCENT)
        # Score gauge (top right).
        gauge_w = self.px(360)
        x = w - m - gauge_w
        score = _clamp(_number(dance.moment_score, 0.0), 0.0, 100.0)
        self.panel(x - self.px(12), m - self.px(10), gauge_w + self.px(24), self.px(96))
        self.put("SCORE", x, m, 16, DIM, bold=True)
        self.put(f"{score:.0f}", w - m, m - self.px(6), 40, WHITE, bold=True, align="right")
        self.bar("score_gauge", x, m + self.px(52), gauge_w, self.px(22), score / 100.0,
                 _score_colour(score))
        for tick in (0.25, 0.5, 0.75):
            self.overlay.rect(x + gauge_w * tick - self.px(1), m + self.px(52), self.px(2),
                              self.px(22), (0.0, 0.0, 0.0, 0.45))
        if dance.speed != 1.0:
            self.put(f"speed {dance.speed:g}x", x, m + self.px(30), 16, ACCENT)
        # The five markers (bottom left).
        cx, cy = m + self.px(92), self.height - m - self.px(86)
        self.panel(m - self.px(12), cy - self.px(84), self.px(208), self.px(170))
        self.lights(dance.markers_seen, cx, cy)
        # Combo (bottom right, clear of the ghosts coming in; from 2 keys in a row).
        if dance.combo >= 2:
            self.put(str(dance.combo), w - m, self.height * 0.84, 60, GOLD, bold=True,
                     align="right", anchor="bottom")
            self.put("COMBO", w - m, self.height * 0.84, 22, GOLD, bold=True, align="right")
        self._flashes(dance.flashes)
        if dance.countdown_s > 0:
            seconds = dance.countdown_s / max(dance.speed, 1e-6)  # wall seconds
            pulse = 1.0 - 0.6 * (seconds % 1.0 if seconds > 0 else 0.0)
            self.put("GET READY", w / 2, self.height * 0.30, 30, WHITE, bold=True,
                     align="centre")
            self.put(str(math.ceil(seconds)), w / 2, self.height * 0.36, 120, GOLD, bold=True,
                     align="centre", alpha=0.4 + 0.6 * pulse)
        if view.state == "attract":
            self.put("DEMO", w / 2, m, 30, ACCENT, bold=True, align="centre")
            self.prompt(view.screen)

    def _flashes(self, flashes: Sequence) -> None:
        """The judgements' words in their tier's colour, fading and rising as they age; the
        best first (one line per distinct word)."""
        shown: dict[str, Any] = {}
        for flash in flashes:
            if flash.text not in shown or flash.age_s < shown[flash.text].age_s:
                shown[flash.text] = flash
        lines = sorted(shown.values(), key=lambda f: (TIER_RANK.get(f.tier, 9), f.age_s))[:4]
        y = self.height * 0.16
        for k, flash in enumerate(lines):
            age = _clamp(flash.age_s / FLASH_S)
            colour = (*flash.colour, 1.0)
            big = flash.text == flash.tier
            size = 40 if big and k == 0 else (30 if big else 24)
            rise = self.px(30) * age
            _, height = self.put(flash.text, self.width / 2, y - rise, size, colour, bold=big,
                                 align="centre", alpha=1.0 - age)
            y += height + self.px(4)

    # -- attract ----------------------------------------------------------------------------

    def _attract(self, view: FrameView) -> None:
        screen = view.screen
        which = screen.get("screen")
        if which == "demo" and view.dance is not None:
            self._dance(view)
            return
        w, h = self.width, self.height
        if which == "how_to_play":
            y = self.title("HOW TO PLAY", self.px(56)) + self.px(28)
            for k, step in enumerate(ATTRACT_STEPS, start=1):
                self.put(f"{k}", w * 0.14, y, 28, ACCENT, bold=True, align="right")
                y = self.paragraph(step, w * 0.14 + self.px(18), y, 26, w * 0.72) + self.px(10)
            y += self.px(10)
            x = w * 0.14 + self.px(18)
            for tier in (Tier.PERFECT, Tier.GOOD, Tier.OK, Tier.MISS):
                width, _ = self.put(tier.title, x, y, 28, (*[c / 255 for c in tier.colour], 1.0),
                                    bold=True)
                x += width + self.px(36)
        elif which == "high_scores":
            self._high_scores(_mapping(screen.get("high_scores")),
                              _mapping(screen.get("song_titles")))
        elif which == "demo":  # no song to dance
            self.title("DEMO", h * 0.4)
        else:  # the logo, and any attract screen this does not know
            self.put("CloneMotion", w / 2, h * 0.40, 104, WHITE, bold=True, align="centre",
                     anchor="bottom")
            self.overlay.rect(w / 2 - self.px(250), h * 0.41, self.px(500), self.px(6), ACCENT)
            self.put("dance with the character, as in a mirror", w / 2, h * 0.45, 28, DIM,
                     align="centre")
            for k in range(len(MARKERS)):
                phase = (self.now_s * 1.5 + k * 0.4) % 2.0
                x = w / 2 + (k - 2) * self.px(46)
                self.overlay.disc(x, h * 0.58, self.px(11), SEEN if phase < 1.0 else ACCENT)
        self.prompt(screen)

    def _high_scores(self, scores: Mapping, titles: Mapping) -> None:
        w = self.width
        y0 = self.title("HIGH SCORES", self.px(50)) + self.px(24)
        songs = list(scores.items())
        if not songs:
            self.put("no songs yet", w / 2, y0 + self.px(40), 28, DIM, align="centre")
            return
        columns = min(3, len(songs))
        column_w = (w - self.px(120)) / columns
        row_h = self.px(170)
        rows = max(1, int((self.height - y0 - self.px(120)) // row_h))
        for k, (song, entries) in enumerate(songs[:columns * rows]):
            x = self.px(60) + (k % columns) * column_w + self.px(16)
            y = y0 + (k // columns) * row_h
            self.put(_text(titles.get(song)) or song, x, y, 26, ACCENT, bold=True,
                     max_width=column_w - self.px(32))
            entries = _sequence(entries)
            if not entries:
                self.put("no scores yet", x, y + self.px(40), 22, FAINT)
            for rank, entry in enumerate(entries[:3], start=1):
                entry = _sequence(entry)
                name = _text(entry[0]) if entry else "?"
                score = _number(entry[1] if len(entry) > 1 else None)
                ey = y + self.px(40) + (rank - 1) * self.px(34)
                self.put(f"{rank}.", x, ey, 24, DIM)
                self.put(name, x + self.px(40), ey, 24, WHITE, bold=True,
                         max_width=column_w * 0.5)
                self.put("" if score is None else f"{score:.0f}",
                         x + column_w - self.px(48), ey, 24, GOLD, bold=True, align="right")

    # -- select -----------------------------------------------------------------------------

    def _select(self, view: FrameView) -> None:
        screen = view.screen
        w, h = self.width, self.height
        self.title("CHOOSE A SONG", self.px(40))
        songs = [_mapping(song) for song in _sequence(screen.get("songs"))]
        if not songs:
            self.put(_text(screen.get("message")) or "no songs", w / 2, h * 0.45, 34, DIM,
                     align="centre")
            return
        index = int(_number(screen.get("index"), 0)) % len(songs)
        cy = h * 0.47
        # The wheel: the chosen song in the middle, its neighbours smaller on either side.
        if len(songs) > 1:
            self._song_card(songs[(index + 1) % len(songs)], w / 2 + self.px(450), cy, 0.62,
                            False)
        if len(songs) > 2:
            self._song_card(songs[(index - 1) % len(songs)], w / 2 - self.px(450), cy, 0.62,
                            False)
        self._song_card(songs[index], w / 2, cy, 1.0, True, screen.get("preview"))
        if len(songs) > 1:
            for side, arrow in ((-1, "◀"), (1, "▶")):
                self.put(arrow, w / 2 + side * self.px(272), cy, 30, ACCENT, align="centre",
                         anchor="middle")
        self.put(f"{index + 1} of {len(songs)}", w / 2, cy + self.px(150), 18, DIM,
                 align="centre")
        time_left = _number(screen.get("time_left_s"))
        if time_left is not None:
            self.put(f"{math.ceil(time_left)}", w - self.px(40), self.px(36), 44, WHITE,
                     bold=True, align="right")
            self.put("time left", w - self.px(40), self.px(90), 16, DIM, align="right")
        stages = _number(screen.get("stages_left"))
        if stages is not None:
            self.put(f"stages left {stages:.0f}", self.px(40), self.px(52), 20, DIM)
        self.put("◀ ▶ choose    SELECT play", w / 2, h - self.px(92), 22, DIM, align="centre")

    def _song_card(self, song: Mapping, cx: float, cy: float, shrink: float, chosen: bool,
                   preview: Any = None) -> None:
        card_w, card_h = self.px(480) * shrink, self.px(250) * shrink
        x, y = cx - card_w / 2, cy - card_h / 2
        self.panel(x, y, card_w, card_h, (0.05, 0.07, 0.14, 0.88 if chosen else 0.6))
        if chosen:
            self.overlay.outline(x, y, card_w, card_h, ACCENT, self.px(3))
            self.regions["chosen_song"] = (x, y, card_w, card_h)
        fade = 1.0 if chosen else 0.7
        inner = card_w - self.px(36) * shrink
        ty = y + self.px(24) * shrink
        _, height = self.put(_text(song.get("title")) or _text(song.get("id")), cx, ty,
                             38 * shrink, WHITE, bold=True, align="centre", max_width=inner,
                             alpha=fade)
        ty += height + self.px(4) * shrink
        _, height = self.put(song.get("artist"), cx, ty, 22 * shrink, DIM, align="centre",
                             max_width=inner, alpha=fade)
        ty += height + self.px(22) * shrink
        difficulty = _number(song.get("difficulty"))
        if difficulty is not None:
            pip, gap = self.px(22) * shrink, self.px(6) * shrink
            total = 10 * pip + 9 * gap
            for k in range(10):
                colour = GOLD if k < round(difficulty) else TRACK
                self.overlay.rect(cx - total / 2 + k * (pip + gap), ty, pip, pip * 0.6,
                                  _with_alpha(colour, fade))
            ty += pip * 0.6 + self.px(10) * shrink
            self.put(f"difficulty {difficulty:.0f}", cx, ty, 18 * shrink, DIM, align="centre",
                     alpha=fade)
            ty += self.px(28) * shrink
        facts = []
        length = _number(song.get("length_s"))
        if length is not None:
            facts.append(_clock(length))
        best = _number(song.get("best_score", song.get("best")))
        if best is not None:
            facts.append(f"best {best:.0f}")
        if facts:
            self.put("   ".join(facts), cx, ty, 22 * shrink, WHITE, align="centre",
                     max_width=inner, alpha=fade)
        if chosen and isinstance(preview, Mapping):
            self.put("♪ preview", x + card_w - self.px(14), y + card_h - self.px(10), 16,
                     ACCENT, align="right", anchor="bottom")

    # -- calibration ------------------------------------------------------------------------

    def _calibration(self, view: FrameView) -> None:
        screen = view.screen
        w, h = self.width, self.height
        y = self.title("STAND IN THE T-POSE", self.px(36))
        self.put("arms out to the sides, feet under your hips, and hold still", w / 2,
                 y + self.px(8), 24, DIM, align="centre", max_width=w - self.px(80))
        advice = _text(screen.get("advice"))
        if advice:  # below the silhouette's feet
            self.panel(w * 0.2, h * 0.79, w * 0.6, self.px(66))
            self.paragraph(advice, w / 2, h * 0.79 + self.px(6), 22, w * 0.56, AMBER,
                           align="centre", max_lines=2)
        seen = view.calibration.markers_seen if view.calibration is not None else \
            (False,) * len(MARKERS)
        m = self.px(24)
        cx, cy = m + self.px(92), h - m - self.px(86)
        self.panel(m - self.px(12), cy - self.px(84), self.px(208), self.px(170))
        self.lights(seen, cx, cy)
        hold = _number(screen.get("hold_progress"))
        if hold is not None:
            self.put("HOLD", w / 2, h * 0.66 - self.px(26), 20, WHITE, bold=True,
                     align="centre")
            self.bar("hold", w / 2 - self.px(200), h * 0.66, self.px(400), self.px(14), hold,
                     SEEN)
        time_left = _number(screen.get("time_left_s"))
        if time_left is not None:
            self.put(f"{math.ceil(time_left)}", w - self.px(40), self.px(36), 44, WHITE,
                     bold=True, align="right")
            self.put("time left", w - self.px(40), self.px(90), 16, DIM, align="right")

    # -- results ----------------------------------------------------------------------------

    def _results(self, view: FrameView) -> None:
        screen = view.screen
        w, h = self.width, self.height
        m = self.px(40)
        left_w = w * 0.36
        self.overlay.backdrop(m - self.px(16), self.px(24), left_w + self.px(32),
                              h - self.px(48), BACKDROP)
        width, _ = self.put("RESULTS", m, self.px(40), 30, DIM, bold=True)
        song = _text(screen.get("song_title"))  # when the screen names its song
        if song:
            self.put(song, m + width + self.px(16), self.px(48), 20, WHITE,
                     max_width=left_w - width - self.px(16))
        score = _number(screen.get("score"))
        grade = _text(screen.get("grade"))
        y = self.px(78)
        width, height = self.put("--" if score is None else f"{score:.0f}", m, y, 110, WHITE,
                                 bold=True)
        self.regions["score"] = (m, y, width, height)
        if grade:
            self.put(grade, m + left_w, y, 110, GRADE_COLOURS.get(grade, WHITE), bold=True,
                     align="right")
        y += height
        moment = _number(screen.get("moment_score"))
        if moment is not None:
            self.put(f"moment by moment {moment:.0f}", m, y, 20, DIM)
            y += self.px(30)
        rank = _number(screen.get("high_score_rank"))
        if rank is not None:
            self.put(f"NEW HIGH SCORE  #{rank:.0f}", m, y, 24, GOLD, bold=True)
            y += self.px(34)
        y += self.px(8)
        limbs = view.results.limbs if view.results is not None else ()
        for marker, limb_score in limbs[:len(MARKERS)]:
            self.put(MARKER_WORDS.get(marker, marker), m, y, 18, WHITE)
            bar_x = m + self.px(120)
            bar_w = left_w - self.px(120) - self.px(44)
            limb_score = _clamp(_number(limb_score, 0.0), 0.0, 100.0)
            self.bar(f"limb_{marker}", bar_x, y + self.px(5), bar_w, self.px(12),
                     limb_score / 100.0, _score_colour(limb_score))
            self.put(f"{limb_score:.0f}", m + left_w, y, 18, WHITE, align="right")
            y += self.px(27)
        y += self.px(12)
        advice = [_text(item) for item in _sequence(screen.get("advice")) if _text(item)]
        for item in advice[:3]:
            if y > h - self.px(80):
                break
            self.put("•", m, y, 20, ACCENT)
            y = self.paragraph(item, m + self.px(18), y, 20, left_w - self.px(18), WHITE,
                               max_lines=2) + self.px(6)
        if not advice:
            self.put("no advice: well danced", m, y, 20, DIM)
        left = _number(screen.get("time_left_s"))
        hint_y = min(h - self.px(58), self._status_top() - self.texts.line_height(self.size(18))
                     - self.px(6))
        self.put("START: go on" + (f"   {left:.0f}" if left is not None else ""), m, hint_y, 18,
                 DIM)
        self._curve(view, m + left_w + self.px(48), self.px(24), w - m - left_w - self.px(48)
                    - self.px(24), h - self.px(48))

    def _curve(self, view: FrameView, x: float, y: float, w: float, h: float) -> None:
        """The advised limb's height over the song, the dance's against the player's, the
        advised stretch shaded (the paper's Fig. 10-11)."""
        results = view.results
        self.overlay.backdrop(x, y, w, h, BACKDROP)
        pad_l, pad_r, pad_t, pad_b = self.px(64), self.px(20), self.px(70), self.px(44)
        plot = (x + pad_l, y + pad_t, w - pad_l - pad_r, h - pad_t - pad_b)
        px0, py0, pw, ph = plot
        if results is None or results.limb is None or len(results.t_s) < 2:
            self.put("no curve for this play", x + w / 2, y + h / 2, 22, DIM, align="centre",
                     anchor="middle")
            return
        word = MARKER_WORDS.get(results.limb, results.limb)
        self.put(f"{word}: height over the song", x + self.px(20), y + self.px(16), 22, WHITE,
                 bold=True, max_width=w - self.px(40))
        lx = x + w - self.px(20)  # the legend, right to left
        for label, colour in (("you", PLAYER), ("the dance", REFERENCE)):
            label_w, _ = self.put(label, lx, y + self.px(46), 16, DIM, align="right")
            lx -= label_w + self.px(30)
            self.overlay.rect(lx, y + self.px(54), self.px(22), self.px(4), colour)
            lx -= self.px(24)
        t = np.asarray(results.t_s, dtype=np.float64)
        reference = np.asarray(results.reference, dtype=np.float64)
        player = np.asarray(results.player, dtype=np.float64)
        t0, t1 = float(t[0]), float(t[-1])
        if not t1 > t0:
            t1 = t0 + 1.0
        values = np.concatenate([reference[np.isfinite(reference)], player[np.isfinite(player)]])
        low, high = (float(values.min()), float(values.max())) if len(values) else (0.0, 1.0)
        margin = max((high - low) * 0.08, 0.02)
        low, high = low - margin, high + margin
        self.regions["curve_plot"] = plot
        self.curve_range = (t0, t1, low, high)

        def to_x(times: np.ndarray | float) -> np.ndarray | float:
            return px0 + (np.asarray(times) - t0) / (t1 - t0) * pw

        def to_y(heights: np.ndarray) -> np.ndarray:
            return py0 + (high - heights) / (high - low) * ph

        if results.marked_s is not None:
            start, end = (_clamp(float(v), t0, t1) for v in results.marked_s)
            if end > start:
                self.overlay.rect(to_x(start), py0, to_x(end) - to_x(start), ph, MARKED)
                self.regions["marked"] = (to_x(start), py0, to_x(end) - to_x(start), ph)
        step = _tick_step(t1 - t0)
        for tick in np.arange(math.ceil(t0 / step) * step, t1 + 1e-9, step):
            tx = float(to_x(tick))
            self.overlay.rect(tx, py0, max(1.0, self.px(1)), ph, (1.0, 1.0, 1.0, 0.07))
            self.put(_clock(tick), tx, py0 + ph + self.px(8), 14, FAINT, align="centre")
        for value in (low + margin, high - margin):
            self.put(f"{value:.2f}", px0 - self.px(8), float(to_y(np.array(value))), 14, FAINT,
                     align="right", anchor="middle")
        self.put("statures", px0 - self.px(8), py0 - self.px(22), 14, FAINT, align="right")
        stride = max(1, round(2 * len(t) / max(pw, 1.0)))  # a point every two pixels
        xs = to_x(t[::stride])
        self.overlay.polyline(np.stack([xs, to_y(reference[::stride])], axis=1), REFERENCE,
                              self.px(2.5))
        self.overlay.polyline(np.stack([xs, to_y(player[::stride])], axis=1), PLAYER,
                              self.px(2.5))

    # -- the screens after a song -----------------------------------------------------------

    def _name_entry(self, view: FrameView) -> None:
        screen = view.screen
        w, h = self.width, self.height
        y = self.title("NEW HIGH SCORE", self.px(60), GOLD, 52)
        self.put("ENTER YOUR NAME", w / 2, y + self.px(14), 28, WHITE, align="centre")
        name = _text(screen.get("name"))
        position = int(_number(screen.get("position"), len(name) - 1))
        slots = max(NAME_LENGTH, len(name))
        box_w, box_h, gap = self.px(92), self.px(112), self.px(20)
        x0 = w / 2 - (slots * box_w + (slots - 1) * gap) / 2
        top = h * 0.40
        for k in range(slots):
            x = x0 + k * (box_w + gap)
            current = k == position
            self.panel(x, top, box_w, box_h, (0.05, 0.07, 0.14, 0.85))
            if current:
                self.overlay.outline(x, top, box_w, box_h, ACCENT, self.px(4))
                self.regions["name_cursor"] = (x, top, box_w, box_h)
                self.put("▲", x + box_w / 2, top - self.px(8), 22, ACCENT, align="centre",
                         anchor="bottom")
                self.put("▼", x + box_w / 2, top + box_h + self.px(6), 22, ACCENT,
                         align="centre")
            else:
                self.overlay.outline(x, top, box_w, box_h, TRACK, self.px(2))
            letter = name[k] if k < len(name) else ""
            if current and letter == " ":
                self.put("space", x + box_w / 2, top + box_h / 2, 18, FAINT, align="centre",
                         anchor="middle")
            if letter.strip():
                self.put(letter, x + box_w / 2, top + box_h / 2, 72, WHITE, bold=True,
                         align="centre", anchor="middle")
        self.put("◀ ▶ letter    SELECT next    BACK previous    START done", w / 2,
                 top + box_h + self.px(60), 22, DIM, align="centre", max_width=w - self.px(60))
        time_left = _number(screen.get("time_left_s"))
        if time_left is not None:
            self.put(f"{math.ceil(time_left)}", w - self.px(40), self.px(36), 44, WHITE,
                     bold=True, align="right")

    def _practice_offer(self, view: FrameView) -> None:
        screen = view.screen
        w, h = self.width, self.height
        self.panel(w * 0.14, h * 0.12, w * 0.72, h * 0.72)
        y = self.title("PRACTICE?", h * 0.16, ACCENT, 56) + self.px(16)
        advice = _text(screen.get("advice"))
        if advice:
            y = self.paragraph(advice, w / 2, y, 26, w * 0.64, WHITE, align="centre",
                               max_lines=3) + self.px(16)
        for k, step in enumerate(_sequence(screen.get("steps"))[:4], start=1):
            self.put(f"{k}. {_text(step)}", w / 2, y, 24, DIM, align="centre",
                     max_width=w * 0.64)
            y += self.px(36)
        self.put("START practise    BACK skip", w / 2, h * 0.84 - self.px(50), 24, GOLD,
                 bold=True, align="centre")

    def _game_over(self, view: FrameView) -> None:
        screen = view.screen
        w, h = self.width, self.height
        self.put("GAME OVER", w / 2, h * 0.42, 96, WHITE, bold=True, align="centre",
                 anchor="bottom")
        left = _number(screen.get("continue_s"))
        if left is not None and left > 0:
            self.put(f"continue?  {math.ceil(left)}", w / 2, h * 0.47, 36, GOLD, bold=True,
                     align="centre")
            if _blink(self.now_s):
                self.put("insert a coin and press START", w / 2, h * 0.47 + self.px(56), 24,
                         DIM, align="centre")

    # -- the operator menu ------------------------------------------------------------------

    def _operator(self, view: FrameView) -> None:
        screen = view.screen
        w, h = self.width, self.height
        m = self.px(32)
        self.overlay.backdrop(0, 0, w, h, (0.02, 0.03, 0.06))
        page = screen.get("page")
        heading = "Are you sure?" if page == "confirm" else _text(screen.get("title"))
        self.put(heading or "Operator", m, m, 34, WHITE, bold=True, max_width=w - self.px(220))
        self.put("OPERATOR", w - m, m + self.px(6), 18, FAINT, bold=True, align="right")
        self.overlay.rect(m, m + self.px(50), w - 2 * m, max(1.0, self.px(2)), ACCENT)
        top, bottom = m + self.px(70), h - m - self.px(64)
        draw = {"pin": self._pin, "menu": self._menu, "choice": self._options,
                "confirm": self._confirm, "lines": self._lines,
                "tracker_test": self._tracker_test, "sync": self._sync}.get(page)
        if draw is None:
            self._key_values(screen, m, top, w - 2 * m, bottom,
                             skip=("state", "page", "title", "message", "footer"))
        else:
            draw(screen, m, top, w - 2 * m, bottom)
        message = _text(screen.get("message"))
        if message:
            self.put(message, m, h - m - self.px(50), 20, AMBER, max_width=w - 2 * m)
        footer = _text(screen.get("footer"))
        if footer:
            self.put(footer, m, h - m - self.px(20), 16, FAINT, max_width=w - 2 * m)

    def _rows(self, labels: Sequence[tuple[str, str]], selected: int, x: float, top: float,
              width: float, bottom: float, size: float = 24) -> None:
        """A list with one row highlighted, scrolled to keep it in view."""
        row = self.px(size * 1.7)
        fits = max(1, int((bottom - top) // row))
        first = int(_clamp(selected - fits // 2, 0, max(0, len(labels) - fits)))
        for k, (label, value) in enumerate(labels[first:first + fits], start=first):
            y = top + (k - first) * row
            if k == selected:
                self.overlay.rect(x, y, width, row - self.px(4), (0.25, 0.78, 1.0, 0.28))
                self.overlay.rect(x, y, self.px(5), row - self.px(4), ACCENT)
                self.regions["selected_row"] = (x, y, width, row - self.px(4))
            text_y = y + (row - self.px(4)) / 2
            self.put(label, x + self.px(18), text_y, size, WHITE, anchor="middle",
                     bold=k == selected, max_width=width * 0.62)
            self.put(value, x + width - self.px(14), text_y, size, DIM, align="right",
                     anchor="middle", max_width=width * 0.34)
        if first > 0:
            self.put("▲", x + width / 2, top - self.px(4), 16, FAINT, align="centre",
                     anchor="bottom")
        if first + fits < len(labels):
            self.put("▼", x + width / 2, top + fits * row, 16, FAINT, align="centre")

    def _menu(self, screen: Mapping, x: float, top: float, width: float, bottom: float) -> None:
        notice = _text(screen.get("notice"))
        if notice:
            top = self.paragraph(notice, x, top, 20, width, ALERT, max_lines=2) + self.px(8)
        items = [_mapping(item) for item in _sequence(screen.get("items"))]
        labels = [(_text(item.get("label")), _text(item.get("value"))) for item in items]
        self._rows(labels, int(_number(screen.get("cursor"), 0)), x, top, width, bottom)

    def _options(self, screen: Mapping, x: float, top: float, width: float,
                 bottom: float) -> None:
        setting = _text(screen.get("setting"))
        if setting:
            self.put(setting, x, top, 18, FAINT)
            top += self.px(34)
        options = [(_text(option), "") for option in _sequence(screen.get("options"))]
        index = int(_number(screen.get("index"), 0))
        if index < len(options):
            options[index] = (options[index][0], "◀ ▶   SELECT saves")
        self._rows(options, index, x, top, width, bottom)

    def _confirm(self, screen: Mapping, x: float, top: float, width: float,
                 bottom: float) -> None:
        y = self.paragraph(screen.get("title"), x + width / 2, top + self.px(20), 28, width * 0.8,
                           WHITE, align="centre", max_lines=4) + self.px(30)
        options = [_text(option) for option in _sequence(screen.get("options"))]
        index = int(_number(screen.get("index"), 0))
        button_w, button_h = self.px(180), self.px(64)
        for k, option in enumerate(options):
            bx = x + width / 2 + (k - len(options) / 2) * (button_w + self.px(30)) + \
                self.px(15)
            chosen = k == index
            self.panel(bx, y, button_w, button_h, (0.25, 0.78, 1.0, 0.35) if chosen else PANEL)
            self.overlay.outline(bx, y, button_w, button_h, ACCENT if chosen else TRACK,
                                 self.px(3 if chosen else 1))
            if chosen:
                self.regions["selected_row"] = (bx, y, button_w, button_h)
            self.put(option, bx + button_w / 2, y + button_h / 2, 30, WHITE, bold=chosen,
                     align="centre", anchor="middle")

    def _lines(self, screen: Mapping, x: float, top: float, width: float,
               bottom: float) -> None:
        lines = [_text(line) for line in _sequence(screen.get("lines"))]
        step = self.px(26)
        for k, line in enumerate(lines):
            if top + (k + 1) * step > bottom:
                break
            self.put(line, x, top + k * step, 19, WHITE, max_width=width)
        count, first = _number(screen.get("count")), _number(screen.get("top"), 0)
        if count is not None and count > len(lines):
            self.put(f"lines {first + 1:.0f}-{first + len(lines):.0f} of {count:.0f}   "
                     f"◀ ▶ scroll", x + width, bottom + self.px(4), 16, FAINT, align="right")

    def _tracker_test(self, screen: Mapping, x: float, top: float, width: float,
                      bottom: float) -> None:
        rate = _number(screen.get("rate_hz"))
        last = _number(screen.get("last_frame_s"))
        registration = ", ".join(_text(v) for v in _sequence(screen.get("registration")))
        facts = [("source", _text(screen.get("source"))),
                 ("rate", "--" if rate is None else f"{rate:.1f} Hz"),
                 ("frames", _text(screen.get("frames"))),
                 ("dropped", _text(screen.get("dropped"))),
                 ("last frame", "--" if last is None else f"{last * 1000:.0f} ms ago"),
                 ("registration", registration)]
        for k, (label, value) in enumerate(facts):
            column, row = k % 3, k // 3
            fx, fy = x + column * width / 3, top + row * self.px(48)
            self.put(label, fx, fy, 15, FAINT)
            self.put(value or "--", fx, fy + self.px(18), 22, WHITE, bold=True,
                     max_width=width / 3 - self.px(16))
        if rate is not None:
            self.regions["rate"] = (x + width / 3, top, width / 3, self.px(44))
        y = top + self.px(108)
        status = _text(screen.get("status"))
        if status:
            self.put(f"source says: {status}", x, y, 18, AMBER, max_width=width)
            y += self.px(28)
        notice = _text(screen.get("notice"))
        if notice:
            self.put(notice, x, y, 22, ALERT, max_width=width)
            y += self.px(34)
        headings = (("marker", 0.0), ("seen", 0.22), ("position (m)", 0.34),
                    ("seen last second", 0.72))
        for heading, at in headings:
            self.put(heading, x + width * at, y, 15, FAINT)
        y += self.px(26)
        for marker in [_mapping(marker) for marker in _sequence(screen.get("markers"))]:
            if y + self.px(36) > bottom:
                break
            name = _text(marker.get("name"))
            visible = marker.get("visible") is True
            self.put(MARKER_WORDS.get(name, name), x, y, 22, WHITE)
            radius = self.px(10)
            lx, ly = x + width * 0.22 + radius, y + self.px(13)
            self.overlay.disc(lx, ly, radius, SEEN if visible else UNSEEN)
            self.regions[f"test_{name}"] = (lx - radius, ly - radius, 2 * radius, 2 * radius)
            estimated = marker.get("estimated") is True
            if estimated:
                self.put("estimated", lx + radius + self.px(10), y + self.px(2), 15, AMBER)
            position = [_number(v) for v in _sequence(marker.get("position_m"))]
            where = "  ".join("--" if v is None else f"{v:+.3f}" for v in position) \
                if position else "not seen"
            self.put(where, x + width * 0.34, y, 22, WHITE if visible else FAINT)
            seen = _number(marker.get("seen"))
            if seen is not None:
                self.bar(f"seen_{name}", x + width * 0.72, y + self.px(6), width * 0.2,
                         self.px(14), seen, SEEN if seen > 0.9 else AMBER)
                self.put(f"{seen * 100:.0f}%", x + width, y, 20, WHITE, align="right")
            y += self.px(40)

    def _sync(self, screen: Mapping, x: float, top: float, width: float, bottom: float) -> None:
        click = _mapping(screen.get("click"))
        beat = _number(screen.get("beat"), -1)
        count_in = int(_number(click.get("count_in"), 4))
        taps, needed = _number(screen.get("taps"), 0), _number(screen.get("needed"), 24)
        self.paragraph("Tap SELECT on each click, after the first four.", x, top, 22, width,
                       DIM)
        first, period = _number(click.get("first_beat_s")), _number(click.get("period_s"))
        cx, cy = x + width / 2, top + self.px(120)
        if first is not None and period and self.now_s >= first:
            phase = ((self.now_s - first) / period) % 1.0
            self.overlay.disc(cx, cy, self.px(44), _with_alpha(ACCENT, max(0.15, 1.0 - 3 *
                                                                              phase)))
        else:
            self.overlay.disc(cx, cy, self.px(44), _with_alpha(ACCENT, 0.15))
        if beat < count_in:
            self.put(f"{max(0, count_in - beat):.0f}" if beat >= 0 else "get ready", cx, cy,
                     34, WHITE, bold=True, align="centre", anchor="middle")
        self.bar("taps", x + width * 0.2, top + self.px(200), width * 0.6, self.px(16),
                 taps / max(needed, 1.0), SEEN)
        self.put(f"taps {taps:.0f} of {needed:.0f}", cx, top + self.px(224), 20, WHITE,
                 align="centre")
        offset = _number(screen.get("offset_ms"))
        if offset is not None:
            self.put(f"offset now {offset:.0f} ms", cx, top + self.px(256), 20, DIM,
                     align="centre")
        result = _text(screen.get("result"))
        if result:
            self.paragraph(result, cx, top + self.px(296), 22, width * 0.9, GOLD,
                           align="centre", max_lines=2)
        options = [(_text(option), "") for option in _sequence(screen.get("options"))]
        if options:
            self._rows(options, int(_number(screen.get("index"), 0)), x + width * 0.3,
                       top + self.px(370), width * 0.4, bottom)

    def _pin(self, screen: Mapping, x: float, top: float, width: float, bottom: float) -> None:
        length = int(_clamp(_number(screen.get("length"), 4), 0, 16))
        entered = int(_number(screen.get("entered"), 0))
        digit = int(_number(screen.get("digit"), 0))
        self.put("◀ ▶ digit    SELECT next    BACK back", x + width / 2, top, 22, DIM,
                 align="centre")
        spacing, radius = self.px(96), self.px(18)
        y = top + self.px(140)
        x0 = x + width / 2 - (length - 1) * spacing / 2
        for k in range(length):
            cx = x0 + k * spacing
            if k < entered:
                self.overlay.disc(cx, y, radius, WHITE)
            elif k == entered:
                self.overlay.ring(cx, y, radius * 1.7, ACCENT, self.px(3))
                self.put(str(digit), cx, y, 44, WHITE, bold=True, align="centre",
                         anchor="middle")
                self.regions["pin_digit"] = (cx - radius * 2, y - radius * 2, radius * 4,
                                             radius * 4)
            else:
                self.overlay.ring(cx, y, radius, FAINT, self.px(2))

    def _key_values(self, screen: Mapping, x: float, top: float, width: float, bottom: float,
                    skip: Sequence[str] = ("state",)) -> None:
        """Any description as ``key: value`` lines (a screen or page this does not know)."""
        y = top
        for key, value in screen.items():
            if key in skip:
                continue
            if y + self.px(28) > bottom:
                break
            self.put(_text(key), x, y, 20, DIM, max_width=width * 0.3)
            self.put(_summary(value), x + width * 0.32, y, 20, WHITE, max_width=width * 0.68)
            y += self.px(28)

    # -- any other state --------------------------------------------------------------------

    def _generic(self, view: FrameView) -> None:
        screen = view.screen if isinstance(view.screen, Mapping) else {}
        m = self.px(40)
        self.panel(m - self.px(16), m - self.px(16), self.width - 2 * m + self.px(32),
                   self.height - 2 * m + self.px(32))
        self.put(_text(view.state).replace("_", " ").upper() or "?", m, m, 34, WHITE,
                 bold=True, max_width=self.width - 2 * m)
        self._key_values(screen, m, m + self.px(60), self.width - 2 * m,
                         self.height - m - self.px(40), skip=("state", "credits"))


def _summary(value: Any) -> str:
    """A value in one short line."""
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{k}: {_summary(v)}" for k, v in list(value.items())[:6]) + \
            ("…}" if len(value) > 6 else "}")
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_summary(v) for v in value[:8]) + \
            (", …]" if len(value) > 8 else "]")
    if isinstance(value, float):
        return f"{value:.3g}"
    return _text(value)[:200]


def _tick_step(span_s: float) -> float:
    """Seconds between time labels: about six over the span."""
    for step in (1, 2, 5, 10, 15, 20, 30, 60, 120, 300):
        if span_s / step <= 7:
            return float(step)
    return 600.0
