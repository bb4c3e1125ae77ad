"""The operator menu (the state named ``"operator"``, opened by the service key from anywhere):
songs, coins, judge, tracker, sync calibration, bookkeeping and settings, with three buttons.

Buttons. LEFT and RIGHT move (SERVICE moves on too, as on a coin door with only SERVICE and
TEST), SELECT, START or TEST chooses, BACK goes up a page. Every page can also be left with the
three cabinet buttons alone: each menu ends with a "Back" item, a setting's page confirms the
value shown (the one it had is its first choice), a confirmation starts on "No".

The model. The menu is a stack of pages (:class:`Page`). A :class:`Menu` is a list of
:class:`Item` (a label, its current value as text, what choosing does: open another page, or
do something and say what was done); :class:`Choice` sets one setting, :class:`Confirm` asks
before something that cannot be undone, :class:`Lines` shows text (bookkeeping, the devices);
:class:`TrackerTest` and :class:`SyncCalibration` watch the tracker and the player's taps. No
page draws: :meth:`Operator.view` describes what to show.

Settings. A change is written to the settings file the cabinet was started with
(``config.source``), the operator's comments kept (tomlkit), checked as a whole before it is
written, written atomically, then read back into ``cabinet.config`` (and the coin rules into
``cabinet.credits``). The file is taken as it is on disk at the change, so a hand edit made
since the start is kept (and takes effect too). A cabinet running on defaults, with no
settings file, gets one made at ``config.toml`` in the current folder — where the next start
looks for it — listing every setting with its help, like the project's own; the menu's first
page says so before the first change.

Every error a person can cause (a broken song, a settings file edited into nonsense, a full
disk, a missing USB stick) becomes a message on the screen, never an exception out of the
state. Time is an argument (``now_s``); the store's records take the wall-clock time the
cabinet's purse gives it (:class:`clonemotion.game.cabinet.Purse`).
"""

from __future__ import annotations

import glob
import hmac
import textwrap
import warnings
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np
import tomlkit
import tomlkit.exceptions

from clonemotion.atomicfile import write_atomic
from clonemotion.config import SETTINGS, Config, load_config, parse_config
from clonemotion.errors import CloneMotionError, ConfigError
from clonemotion.game.machine import Action
from clonemotion.kinematics.markers import MARKERS
from clonemotion.songs import SONG_FILE, SONG_LIST_FILE, SongList, load_song
from clonemotion.songs.library import Entry
from clonemotion.songs.operator import add_song, check_songs, remove_song
from clonemotion.tracking.frame import MarkerFrame
from clonemotion.tracking.source import StatusEvent

PIN_TIMEOUT_S = 30.0
IDLE_TIMEOUT_S = 600.0  # an operator who walks away: back to the attract loop
JUDGE_WINDOWS_S = (("hard", 0.15), ("normal", 0.2), ("easy", 0.25))
TRACKER_SOURCES = ("auto", "usb", "natnet", "camera", "replay", "synthetic")
MOUNT_GLOBS = ("/media/*", "/media/*/*", "/run/media/*/*", "/mnt/*")
# What "Reset settings" puts back: what this menu changes. Paths and the tracker's wiring
# (songs folder, database, registration, marker map) are the installer's and stay.
MENU_SETTINGS = ("cabinet.coin_mode", "cabinet.coins_per_credit", "cabinet.songs_per_credit",
                 "cabinet.max_credits", "cabinet.event_mode", "evaluation.judge_window_s",
                 "tracker.source", "plays.offset_ms")

SYNC_BPM = 120.0
SYNC_COUNT_IN = 4  # beats to get the tempo before taps count
SYNC_SAMPLES = 24
SYNC_SPARE_BEATS = 8  # beats after the 24th for taps the player missed
SYNC_LEAD_IN_S = 2.0
SYNC_MAX_SPREAD_MS = 30.0
SYNC_STEP_MS = 5
OFFSET_RANGE_MS = (-300, 300)  # plays.offset_ms's range (a test keeps them equal)

TEST_WINDOW_S = 1.0  # the tracker test's rate and visibility are over the last second


# -- settings ---------------------------------------------------------------------------------

def settings_file(config: Config) -> Path:
    """Where the menu writes settings: the file in effect, or ``./config.toml`` (where
    :func:`clonemotion.config.load_config` looks next time) when only defaults apply."""
    return Path(config.source) if config.source else Path.cwd() / "config.toml"


def _new_settings_document() -> tomlkit.TOMLDocument:
    """Every setting at its default with its help above it, as the project's config.toml."""
    document = tomlkit.document()
    document.add(tomlkit.comment("CloneMotion settings, made by the operator menu. Every "
                                 "setting is listed with its"))
    document.add(tomlkit.comment("default; `clonemotion config check` checks this file."))
    tables: dict[str, Any] = {}
    for setting in SETTINGS:
        if setting.section not in tables:
            tables[setting.section] = tomlkit.table()
            document.add(setting.section, tables[setting.section])
        table = tables[setting.section]
        for line in textwrap.wrap(setting.help, 96):
            table.add(tomlkit.comment(line))
        table.add(setting.key, _toml(setting.default))
    return document


def _toml(value: Any) -> Any:
    if isinstance(value, dict):
        inline = tomlkit.inline_table()
        inline.update(value)
        return inline
    return value


def change_settings(config: Config, changes: dict[str, Any]) -> Config:
    """Write ``changes`` (``{"cabinet.coin_mode": "pay"}``) into the settings file and read it
    back. The whole file is checked before it is written, and written atomically; raises
    :class:`ConfigError` or :class:`FileWriteError` leaving the file as it was."""
    path = settings_file(config)
    if path.is_file():
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as error:
            raise ConfigError(f"{path}: cannot be read ({error})") from None
        try:
            document = tomlkit.parse(text)
        except tomlkit.exceptions.ParseError as error:
            raise ConfigError(f"{path}: not valid TOML: {error}; fix the file by hand, "
                              "nothing was changed") from None
    else:
        document = _new_settings_document()
    for name, value in changes.items():
        section, key = name.split(".", 1)
        if section not in document:
            document.add(section, tomlkit.table())
        document[section][key] = _toml(value)
    text = tomlkit.dumps(document)
    checked = parse_config(text, str(path))
    if any(name.startswith("cabinet.") for name in changes):
        from clonemotion.game.credits import CreditRules

        CreditRules.from_config(checked)  # long_song_s below longer_song_s, and so on
    write_atomic(path, text)
    return load_config(path)


# -- sync calibration -------------------------------------------------------------------------

@dataclass(frozen=True)
class SyncResult:
    """What the taps say: ``offset_ms`` is the new setting, or None when it is not applied."""

    samples: int
    median_ms: float
    spread_ms: float
    offset_ms: int | None
    text: str


def sync_offset(errors_s: np.ndarray, *, samples: int = SYNC_SAMPLES,
                max_spread_ms: float = SYNC_MAX_SPREAD_MS, step_ms: int = SYNC_STEP_MS,
                range_ms: tuple[int, int] = OFFSET_RANGE_MS) -> SyncResult:
    """The offset from the taps' errors (tap time - beat time, seconds): their median in
    ``step_ms`` steps within ``range_ms``, applied only with ``samples`` taps whose standard
    deviation is under ``max_spread_ms`` (uneven taps measure the player, not the latency)."""
    errors_ms = np.asarray(errors_s, dtype=float) * 1000.0
    if len(errors_ms) < samples:
        return SyncResult(len(errors_ms), float("nan"), float("nan"), None,
                          f"only {len(errors_ms)} of {samples} beats tapped: try again")
    median = float(np.median(errors_ms))
    spread = float(np.std(errors_ms, ddof=1))
    if not spread < max_spread_ms:
        return SyncResult(len(errors_ms), median, spread, None,
                          f"the taps are too uneven ({spread:.0f} ms apart, under "
                          f"{max_spread_ms:.0f} ms needed): offset unchanged, try again")
    offset = int(np.clip(step_ms * round(median / step_ms), *range_ms))
    return SyncResult(len(errors_ms), median, spread, offset,
                      f"taps {median:+.0f} ms from the beat (spread {spread:.0f} ms)")


# -- the menu's model -------------------------------------------------------------------------

@dataclass
class Item:
    """One line of a menu: ``choose`` opens a page (returns it) or does something (returns a
    message, or None)."""

    label: str
    choose: Callable[[], Page | str | None]
    value: str = ""


class Page:
    """One screen of the menu. The menu gives its methods itself (``op``) to reach the
    cabinet and to open and close pages."""

    kind = "page"
    title = ""

    def action(self, op: Operator, action: Action, now_s: float) -> None:
        if action is Action.BACK:
            op.close()

    def tick(self, op: Operator, now_s: float) -> None:
        pass

    def frame(self, op: Operator, frame: MarkerFrame | StatusEvent, now_s: float) -> None:
        pass

    def view(self, op: Operator, now_s: float) -> dict:
        return {"title": self.title}


def _step(action: Action) -> int:
    return {Action.LEFT: -1, Action.RIGHT: 1, Action.SERVICE: 1}.get(action, 0)


def _chooses(action: Action) -> bool:
    return action in (Action.SELECT, Action.START, Action.TEST)


class Menu(Page):
    """A list of items, rebuilt each time it is shown (values change), ending with Back. Items
    that cannot be listed (a song list edited into nonsense) are a notice on the page."""

    kind = "menu"

    def __init__(self, title: str, items: Callable[[], list[Item]], *,
                 back: str = "Back") -> None:
        self.title = title
        self._items = items
        self.back = back
        self.cursor = 0
        self.notice = ""

    def items(self, op: Operator) -> list[Item]:
        try:
            listed, self.notice = self._items(), ""
        except (CloneMotionError, OSError) as error:
            listed, self.notice = [], str(error)
        return [*listed, Item(self.back, op.close)]

    def action(self, op: Operator, action: Action, now_s: float) -> None:
        items = self.items(op)
        self.cursor = min(self.cursor, len(items) - 1)
        if _step(action):
            self.cursor = (self.cursor + _step(action)) % len(items)
        elif _chooses(action):
            op.open(items[self.cursor].choose())
        else:
            super().action(op, action, now_s)

    def view(self, op: Operator, now_s: float) -> dict:
        items = self.items(op)
        self.cursor = min(self.cursor, len(items) - 1)
        return {"title": self.title, "cursor": self.cursor, "notice": self.notice,
                "items": [{"label": item.label, "value": item.value} for item in items]}


class Choice(Page):
    """One setting: LEFT and RIGHT go through its values, choosing saves the one shown."""

    kind = "choice"

    def __init__(self, title: str, setting: str, options: list[tuple[str, Any]],
                 current: Any) -> None:
        self.title = title
        self.setting = setting
        if all(value != current for _, value in options):  # a value set by hand
            options = [(f"{current} (as set)", current), *options]
        self.options = options
        self.current = current
        self.index = next(k for k, (_, value) in enumerate(options) if value == current)

    def action(self, op: Operator, action: Action, now_s: float) -> None:
        if _step(action):
            self.index = (self.index + _step(action)) % len(self.options)
        elif _chooses(action):
            label, value = self.options[self.index]
            op.close()
            if value != self.current:
                op.change({self.setting: value}, f"{self.title}: {label}")
        else:
            super().action(op, action, now_s)

    def view(self, op: Operator, now_s: float) -> dict:
        return {"title": self.title, "setting": self.setting,
                "value": self.options[self.index][0],
                "options": [label for label, _ in self.options], "index": self.index}


class Confirm(Page):
    """Asks before doing what cannot be undone; starts on No. ``closes`` is how many pages
    close after Yes (2: this and the one it was asked from, say a removed song's)."""

    kind = "confirm"

    def __init__(self, question: str, do: Callable[[], str | None], closes: int = 1) -> None:
        self.title = question
        self.do = do
        self.closes = closes
        self.yes = False

    def action(self, op: Operator, action: Action, now_s: float) -> None:
        if _step(action):
            self.yes = not self.yes
        elif _chooses(action):
            if not self.yes:
                op.close()
                return
            for _ in range(self.closes):
                op.close()
            op.say(self.do())
        else:
            super().action(op, action, now_s)

    def view(self, op: Operator, now_s: float) -> dict:
        return {"title": self.title, "options": ["No", "Yes"], "index": int(self.yes)}


class Lines(Page):
    """Text to read (bookkeeping, the devices): LEFT and RIGHT scroll, choosing closes."""

    kind = "lines"
    shown = 16

    def __init__(self, title: str, lines: list[str]) -> None:
        self.title = title
        self.lines = lines
        self.top = 0

    def action(self, op: Operator, action: Action, now_s: float) -> None:
        if _step(action):
            last = max(0, len(self.lines) - self.shown)
            self.top = int(np.clip(self.top + _step(action) * self.shown, 0, last))
        elif _chooses(action):
            op.close()
        else:
            super().action(op, action, now_s)

    def view(self, op: Operator, now_s: float) -> dict:
        return {"title": self.title, "lines": self.lines[self.top:self.top + self.shown],
                "top": self.top, "count": len(self.lines)}


class TrackerTest(Page):
    """The five markers live: where each is, whether it is seen (and over the last second how
    often), the frame rate, frames the source dropped (gaps in its sequence numbers), the
    source's last status. Choosing closes."""

    kind = "tracker_test"
    title = "Tracker test"

    def __init__(self) -> None:
        self.recent: deque[tuple[float, np.ndarray]] = deque()
        self.latest: MarkerFrame | None = None
        self.frames = 0
        self.dropped = 0
        self._sequence = -1
        self.status = ""

    def frame(self, op: Operator, frame: MarkerFrame | StatusEvent, now_s: float) -> None:
        if isinstance(frame, StatusEvent):
            self.status = f"{frame.status.value}" + (f": {frame.detail}" if frame.detail else "")
            return
        self.frames += 1
        if frame.sequence >= 0:
            if self._sequence >= 0 and frame.sequence > self._sequence + 1:
                self.dropped += frame.sequence - self._sequence - 1
            self._sequence = frame.sequence
        self.latest = frame
        self.recent.append((frame.t_s, frame.visible))
        while self.recent and self.recent[0][0] < frame.t_s - TEST_WINDOW_S:
            self.recent.popleft()

    def action(self, op: Operator, action: Action, now_s: float) -> None:
        if _chooses(action):
            op.close()
        else:
            super().action(op, action, now_s)

    def view(self, op: Operator, now_s: float) -> dict:
        config = op.cabinet.config
        view = {"title": self.title, "source": config["tracker.source"],
                "registration": list(config["tracker.registration"]), "frames": self.frames,
                "dropped": self.dropped, "status": self.status, "rate_hz": None,
                "last_frame_s": None, "markers": []}
        if self.latest is None:
            view["notice"] = "no frames from the tracker yet"
            return view
        t = np.array([t_s for t_s, _ in self.recent])
        seen = np.stack([visible for _, visible in self.recent]).mean(axis=0)
        if len(t) >= 2 and t[-1] > t[0]:
            view["rate_hz"] = round(float((len(t) - 1) / (t[-1] - t[0])), 1)
        view["last_frame_s"] = round(now_s - self.latest.t_s, 3)
        for k, name in enumerate(MARKERS):
            visible = bool(self.latest.visible[k])
            view["markers"].append({
                "name": name, "visible": visible, "estimated": bool(self.latest.estimated[k]),
                "position_m": [round(float(v), 3) for v in self.latest.positions_m[k]]
                if visible else None,
                "seen": round(float(seen[k]), 2)})
        return view


class SyncCalibration(Page):
    """A click at ``SYNC_BPM``: after a count-in of four, the player taps SELECT on the beat;
    24 taps give the offset (:func:`sync_offset`). The host plays the click that
    :meth:`view` describes (its beats' times on the host clock)."""

    kind = "sync"
    title = "Sync calibration"

    def __init__(self, now_s: float) -> None:
        self.period_s = 60.0 / SYNC_BPM
        self.beats = SYNC_COUNT_IN + SYNC_SAMPLES + SYNC_SPARE_BEATS
        self.first_beat_s = now_s + SYNC_LEAD_IN_S
        self.taps: dict[int, float] = {}
        self.result: SyncResult | None = None
        self.again = True

    def action(self, op: Operator, action: Action, now_s: float) -> None:
        if self.result is not None:  # done: Again or Back
            if _step(action):
                self.again = not self.again
            elif _chooses(action):
                if self.again:
                    op.close()
                    op.open(SyncCalibration(now_s))
                else:
                    op.close()
            else:
                super().action(op, action, now_s)
            return
        if _chooses(action):
            beat = round((now_s - self.first_beat_s) / self.period_s)
            if SYNC_COUNT_IN <= beat < self.beats and beat not in self.taps:
                self.taps[beat] = now_s - (self.first_beat_s + beat * self.period_s)
                if len(self.taps) >= SYNC_SAMPLES:
                    self._finish(op)
        else:
            super().action(op, action, now_s)

    def tick(self, op: Operator, now_s: float) -> None:
        end_s = self.first_beat_s + (self.beats - 0.5) * self.period_s
        if self.result is None and now_s >= end_s:
            self._finish(op)

    def _finish(self, op: Operator) -> None:
        self.result = sync_offset(np.array(list(self.taps.values())))
        if self.result.offset_ms is None:
            op.say(self.result.text)
            return
        old = op.cabinet.config["plays.offset_ms"]
        op.change({"plays.offset_ms": self.result.offset_ms},
                  f"{self.result.text}: offset {old} ms -> {self.result.offset_ms} ms")

    def view(self, op: Operator, now_s: float) -> dict:
        beat = int(np.floor((now_s - self.first_beat_s) / self.period_s))
        return {"title": self.title,
                "click": {"first_beat_s": self.first_beat_s, "period_s": self.period_s,
                          "beats": self.beats, "count_in": SYNC_COUNT_IN},
                "beat": beat, "taps": len(self.taps), "needed": SYNC_SAMPLES,
                "offset_ms": op.cabinet.config["plays.offset_ms"],
                "result": None if self.result is None else self.result.text,
                "options": ["Again", "Back"] if self.result is not None else [],
                "index": 0 if self.again else 1}


# -- the state --------------------------------------------------------------------------------

def store_of(cabinet: Any) -> Any:
    """The cabinet's store (:class:`clonemotion.game.store.Store`), behind its purse."""
    store = getattr(cabinet.credits, "store", None)
    if store is None:
        raise CloneMotionError("this cabinet keeps no bookkeeping (no store)")
    return store


def credits_of(cabinet: Any) -> Any:
    """The :class:`clonemotion.game.credits.Credits` (rules, service credits) behind the
    cabinet's purse."""
    return getattr(cabinet.credits, "credits", cabinet.credits)


def bookkeeping_lines(store: Any, now: datetime) -> list[str]:
    """The bookkeeping as lines: coins by day (7) and week (8), by weekday and hour of the day
    (the venue's busy times), plays per song."""
    since = store.bookkeeping_since()
    lines = [f"Coins since {since:%Y-%m-%d %H:%M}: {store.coins_total()}" if since
             else f"Coins in all: {store.coins_total()}", "", "Coins by day"]
    lines += [f"  {day:%a %Y-%m-%d}  {count:4d}" for day, count in store.coins_by_day(now)]
    lines += ["", "Coins by week"]
    lines += [f"  {week}  {count:4d}" for week, count in store.coins_by_week(now)]
    weekdays = store.coins_by_weekday()
    lines += ["", "Coins by weekday"]
    lines += ["  " + "  ".join(f"{name} {count}" for name, count in zip(
        ("Mon", "Tue", "Wed", "Thu", "Fri", "Sat", "Sun"), weekdays))]
    hours = store.coins_by_hour()
    busy = [f"{hour:02d}h {count}" for hour, count in enumerate(hours) if count]
    lines += ["", "Coins by hour", "  " + ("  ".join(busy) if busy else "none yet")]
    lines += ["", "Plays per song"]
    plays = store.plays_per_song()
    lines += [f"  {p.song}: {p.plays} plays, {p.stages} stages, best {p.best_score:.0f}, "
              f"mean {p.mean_score:.0f}" for p in plays] or ["  none yet"]
    return lines


def import_folders(config: Config) -> list[Path]:
    """Where song folders are looked for: ``input.import_folder``, or the usual mount points
    of removable media."""
    if config["input.import_folder"]:
        return [config.path("input.import_folder")]
    return sorted(Path(p) for pattern in MOUNT_GLOBS for p in glob.glob(pattern)
                  if Path(p).is_dir())


def song_folders(roots: list[Path], limit: int = 200) -> list[Path]:
    """Song folders (with a song.toml) in the roots, their folders and those folders'."""
    found: list[Path] = []
    level = list(roots)
    for _ in range(3):
        deeper = []
        for folder in level:
            try:
                if (folder / SONG_FILE).is_file():
                    found.append(folder)
                    continue
                deeper += sorted(p for p in folder.iterdir()
                                 if p.is_dir() and not p.name.startswith("."))
            except OSError:  # unreadable, or pulled out while we looked
                continue
        level = deeper[:limit]
    return found[:limit]


class Operator:
    """The operator menu, as a State of :class:`clonemotion.game.machine.Machine`.

    It asks for ``cabinet.service_pin`` first when one is set (digits with LEFT and RIGHT,
    SELECT for the next; a wrong PIN leaves). It answers ``"leave"`` when the operator leaves
    (or after ``IDLE_TIMEOUT_S`` without a button). ``diagnose`` lists the devices (the
    doctor's report, a function of the config), replaceable in tests.
    """

    name = "operator"

    def __init__(self, diagnose: Callable[[Config], list[str]] | None = None) -> None:
        self._diagnose = diagnose
        self._list_cache: tuple[Any, list[Entry]] | None = None
        self._titles: dict[str, str] = {}

    # -- State ------------------------------------------------------------------------------

    def enter(self, cabinet: Any, now_s: float) -> None:
        self.cabinet = cabinet
        self.now_s = self.entered_s = self.pressed_s = now_s
        self.pages: list[Page] = [Menu("Operator menu", self._root_items,
                                       back="Leave the operator menu")]
        self.outcome: str | None = None
        self.message = ""
        pin = str(cabinet.config["cabinet.service_pin"])
        self.pin = pin
        self.pin_digits: list[int] = []
        self.pin_digit = 0
        self.unlocked = not pin

    def action(self, cabinet: Any, action: Action, now_s: float) -> str | None:
        self.cabinet, self.now_s, self.pressed_s = cabinet, now_s, now_s
        if action is Action.COIN:
            self._coin(now_s)
            return None
        if not self.unlocked:
            return self._pin_action(action)
        self._guarded(lambda: self.pages[-1].action(self, action, now_s))
        return self.outcome

    def tick(self, cabinet: Any, now_s: float) -> str | None:
        self.cabinet, self.now_s = cabinet, now_s
        if not self.unlocked and now_s - self.pressed_s >= PIN_TIMEOUT_S:
            return "leave"
        if now_s - self.pressed_s >= IDLE_TIMEOUT_S:
            return "leave"
        self._guarded(lambda: self.pages[-1].tick(self, now_s))
        return self.outcome

    def frame(self, cabinet: Any, frame: MarkerFrame | StatusEvent, now_s: float) -> str | None:
        """A tracker frame (or a source's status), for the tracker test."""
        self.cabinet, self.now_s = cabinet, now_s
        if self.unlocked:
            self._guarded(lambda: self.pages[-1].frame(self, frame, now_s))
        return None

    def view(self, cabinet: Any, now_s: float) -> dict:
        self.cabinet = cabinet
        if not self.unlocked:
            return {"page": "pin", "title": "Operator PIN", "length": len(self.pin),
                    "entered": len(self.pin_digits), "digit": self.pin_digit,
                    "message": self.message}
        page = self.pages[-1]
        view = {"page": page.kind, **page.view(self, now_s), "message": self.message}
        if len(self.pages) == 1:
            path = settings_file(cabinet.config)
            view["settings_file"] = str(path)
            view["footer"] = (f"settings: {path}" if path.is_file() else
                              f"running on defaults: the first change makes {path}")
        return view

    # -- what pages use ---------------------------------------------------------------------

    def open(self, page: Page | str | None) -> None:
        """Open a page (what an item's choose gave), or show its message."""
        if isinstance(page, Page):
            self.pages.append(page)
        else:
            self.say(page)

    def close(self) -> None:
        """Close the page on top; closing the first leaves the menu."""
        if len(self.pages) > 1:
            self.pages.pop()
        else:
            self.outcome = "leave"

    def say(self, message: str | None) -> None:
        if message:
            self.message = message
            self.cabinet.messages.append(message)

    def change(self, changes: dict[str, Any], said: str) -> None:
        """Save settings (see :func:`change_settings`) and make them the cabinet's."""
        self.cabinet.config = change_settings(self.cabinet.config, changes)
        if any(name.startswith("cabinet.") for name in changes):
            from clonemotion.game.credits import CreditRules

            credits_of(self.cabinet).rules = CreditRules.from_config(self.cabinet.config)
        self.say(f"{said} (saved)")

    def wall_time(self) -> datetime:
        """Now on the wall clock, as the store keeps time (the purse's ``when``)."""
        when = getattr(self.cabinet.credits, "when", None)
        return when(self.now_s) if callable(when) else datetime.now().astimezone()

    # -- inside -----------------------------------------------------------------------------

    def _guarded(self, step: Callable[[], None]) -> None:
        try:
            step()
        except (CloneMotionError, OSError) as error:
            self.say(str(error))

    def _coin(self, now_s: float) -> None:
        """A coin while the menu is open still counts (the bookkeeping must see it)."""
        def insert() -> None:
            said = self.cabinet.credits.insert_coin(now_s)
            self.say(said if isinstance(said, str) and said else "coin counted")
        self._guarded(insert)

    def _pin_action(self, action: Action) -> str | None:
        if _step(action):
            self.pin_digit = (self.pin_digit + _step(action)) % 10
        elif _chooses(action):
            self.pin_digits.append(self.pin_digit)
            self.pin_digit = 0
            if len(self.pin_digits) == len(self.pin):
                entered = "".join(map(str, self.pin_digits))
                if not hmac.compare_digest(entered, self.pin):
                    self.say("wrong PIN")
                    return "leave"
                self.unlocked = True
                self.message = ""
        elif action is Action.BACK:
            if not self.pin_digits:
                return "leave"
            self.pin_digit = self.pin_digits.pop()
        return None

    @property
    def _config(self) -> Config:
        return self.cabinet.config

    def _root_items(self) -> list[Item]:
        return [
            Item("Songs", lambda: Menu("Songs", self._song_items)),
            Item("Coins and credits", lambda: Menu("Coins and credits", self._coin_items)),
            Item("Judge strictness", self._judge_choice, _judge_label(
                self._config["evaluation.judge_window_s"])),
            Item("Tracker", lambda: Menu("Tracker", self._tracker_items),
                 self._config["tracker.source"]),
            Item("Sync calibration", lambda: SyncCalibration(self.now_s),
                 f"{self._config['plays.offset_ms']} ms"),
            Item("Bookkeeping", lambda: Lines("Bookkeeping", bookkeeping_lines(
                store_of(self.cabinet), self.wall_time()))),
            Item("Clear bookkeeping", lambda: Confirm(
                "Clear the bookkeeping (coins, plays)? Credits held and high scores stay.",
                self._clear_bookkeeping)),
            Item("Reset settings", lambda: Confirm(
                "Put coins, judge, tracker choice and offset back to their defaults?",
                self._reset_settings)),
        ]

    # songs

    def _songs(self) -> SongList:
        """The song list as it is on disk now, for an edit."""
        return SongList.load(self.cabinet.songs_folder)

    def _listed(self) -> list[Entry]:
        """The song list's entries to show, read again only when the file has changed (a page
        is described every frame)."""
        path = Path(self.cabinet.songs_folder) / SONG_LIST_FILE
        try:
            stamp = path.stat()
            key = (stamp.st_ino, stamp.st_mtime_ns, stamp.st_size)
        except OSError:
            key = None
        if self._list_cache is None or self._list_cache[0] != key:
            self._list_cache = (key, self._songs().entries)
        return self._list_cache[1]

    def _title(self, song_id: str) -> str:
        if song_id not in self._titles:
            offered = {song.id: song.title for song in self.cabinet.songs}
            title = offered.get(song_id)
            if title is None:  # not offered: its song.toml says (the media are not checked)
                try:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        title = load_song(Path(self.cabinet.songs_folder) / song_id,
                                          check_media=False).title
                except CloneMotionError:
                    title = song_id
            self._titles[song_id] = title
        return self._titles[song_id]

    def _song_items(self) -> list[Item]:
        entries = self._listed()  # unreadable: the page says why (Menu.notice)
        offered = {song.id for song in self.cabinet.songs}
        items = [Item(f"{number}. {self._title(entry.id)}",
                      lambda song_id=entry.id: Menu(self._title(song_id),
                                                    lambda: self._one_song(song_id)),
                      "off" if not entry.enabled else "on" if entry.id in offered else
                      "not offered: broken")
                 for number, entry in enumerate(entries, start=1)]
        return items + [Item("Reload songs", self._reload),
                        Item("Check songs", self._check),
                        Item("Import a song", self._import_menu)]

    def _one_song(self, song_id: str) -> list[Item]:
        entries = self._listed()
        position = next((k for k, e in enumerate(entries) if e.id == song_id), None)
        if position is None:
            return []
        enabled = entries[position].enabled
        return [Item("Offered", lambda: self._set_enabled(song_id, not enabled),
                     "on" if enabled else "off"),
                Item("Move up", lambda: self._move(song_id, -1),
                     f"{position + 1} of {len(entries)}"),
                Item("Move down", lambda: self._move(song_id, +1)),
                Item("Remove", lambda: Confirm(
                    f"Remove {song_id} from the list and delete its folder?",
                    lambda: self._remove(song_id), closes=2))]

    def _edited(self, done: str) -> str:
        """After an edit of the list: the cabinet's songs again."""
        self._titles = {}
        before = len(self.cabinet.messages)
        self.cabinet.reload_songs()
        problems = self.cabinet.messages[before:]
        return f"{done}; {len(self.cabinet.songs)} songs offered" + "".join(
            f"; {problem}" for problem in problems)

    def _set_enabled(self, song_id: str, enabled: bool) -> str:
        songs = self._songs()
        songs.set_enabled(song_id, enabled)
        songs.save()
        return self._edited(f"{song_id} {'offered' if enabled else 'no longer offered'}")

    def _move(self, song_id: str, step: int) -> str:
        songs = self._songs()
        position = songs.position(song_id) + 1 + step
        if not 1 <= position <= len(songs.entries):
            return f"{song_id} is already {'first' if step < 0 else 'last'}"
        songs.move(song_id, position)
        songs.save()
        return self._edited(f"{song_id} moved to {position}")

    def _remove(self, song_id: str) -> str:
        remove_song(self.cabinet.songs_folder, song_id)
        return self._edited(f"{song_id} removed")

    def _reload(self) -> str:
        return self._edited("songs reloaded")

    def _check(self) -> Page:
        results = check_songs(Path(self.cabinet.songs_folder))
        bad = [r for r in results if r.error]
        lines = [f"{len(results)} songs, {len(bad)} with a problem"]
        lines += [f"{r.song_id}: {r.error}" if r.error else f"{r.song_id}: ok"
                  for r in results]
        return Lines("Check songs", lines)

    def _import_menu(self) -> Page:
        roots = import_folders(self._config)
        folders = song_folders(roots)
        if not folders:
            where = ", ".join(map(str, roots)) or "no removable media mounted (" + \
                ", ".join(MOUNT_GLOBS) + ")"
            return Lines("Import a song", [
                f"No song folders found in {where}.",
                f"A song folder holds {SONG_FILE}, its motion and its music; put it on a USB "
                "stick, or set input.import_folder."])
        library = Path(self.cabinet.songs_folder)
        return Menu("Import a song", lambda: [
            Item(str(folder), lambda folder=folder: self._import(folder),
                 "in the library" if (library / folder.name).exists() else "")
            for folder in folders])

    def _import(self, folder: Path) -> str:
        song = add_song(folder, Path(self.cabinet.songs_folder),
                        max_file_mb=self._config["songs.max_file_mb"])
        return self._edited(f"imported {song.title} ({song.id})")

    # coins

    def _choice(self, title: str, setting: str, options: list[tuple[str, Any]]) -> Item:
        current = self._config[setting]
        label = next((text for text, value in options if value == current), str(current))
        return Item(title, lambda: Choice(title, setting, options, self._config[setting]),
                    label)

    def _coin_items(self) -> list[Item]:
        return [
            self._choice("Coin mode", "cabinet.coin_mode",
                         [("home", "home"), ("free", "free"), ("pay", "pay")]),
            self._choice("Coins per credit", "cabinet.coins_per_credit",
                         [(str(n), n) for n in range(1, 17)]),
            self._choice("Songs per credit", "cabinet.songs_per_credit",
                         [(str(n), n) for n in range(1, 6)]),
            self._choice("Most credits", "cabinet.max_credits",
                         [(str(n), n) for n in range(20, 101, 10)]),
            self._choice("Event mode", "cabinet.event_mode", [("off", False), ("on", True)]),
            Item("Give a service credit", self._service_credit),
        ]

    def _service_credit(self) -> str:
        if self._config["cabinet.coin_mode"] != "pay":
            return "service credits are for pay mode"
        state = credits_of(self.cabinet).service_credit(self.wall_time())
        return f"service credit given: {getattr(state, 'text', state)}"

    # judge, tracker

    def _judge_choice(self) -> Page:
        return Choice("Judge strictness", "evaluation.judge_window_s",
                      [(f"{word} ({seconds:.2f} s)", seconds)
                       for word, seconds in JUDGE_WINDOWS_S],
                      self._config["evaluation.judge_window_s"])

    def _tracker_items(self) -> list[Item]:
        accepted = [s for s in SETTINGS if s.name == "tracker.source"][0]
        sources = [(name, name) for name in TRACKER_SOURCES
                   if accepted.check is None or accepted.check(name) is None]
        diagnose = self._diagnose
        if diagnose is None:
            from clonemotion.tracking.doctor import diagnose
        return [self._choice("Tracker source", "tracker.source", sources),
                Item("Tracker test", TrackerTest),
                Item("Devices (USB, cameras, audio)",
                     lambda: Lines("Devices", diagnose(self._config)))]

    # bookkeeping, reset

    def _clear_bookkeeping(self) -> str:
        store_of(self.cabinet).clear_bookkeeping(self.wall_time())
        return "bookkeeping cleared"

    def _reset_settings(self) -> str | None:
        defaults = {s.name: s.default for s in SETTINGS if s.name in MENU_SETTINGS}
        self.change(defaults, "settings reset to their defaults")
        return None


def _judge_label(window_s: float) -> str:
    for word, seconds in JUDGE_WINDOWS_S:
        if abs(window_s - seconds) < 1e-9:
            return word
    return f"custom ({window_s:.2f} s)"
