"""What the cabinet sounds like: the :class:`AudioDirector` turns the frames the display shows
into music and sounds.

The host calls :meth:`AudioDirector.update` once per display frame with that frame's
:class:`~clonemotion.render.view.FrameView`; the director compares it with the frame before and
drives the mixer:

- a dance (play, practice, the attract demo): its music starts when the dance's countdown ends,
  from the stretch's ``start_s`` at its ``speed`` (practice: time-stretched, prepared in the
  background during the lead-in), and stops when the dance ends or changes (the next practice
  step). The attract demo is heard only when the screen's ``sound`` allows
  (``cabinet.attract_sound_every``), as is the jingle at the start of each attract round;
- the song wheel's preview (``screen["preview"]``): faded in from the song's preview start,
  faded out when the wheel moves, looped after its length;
- a judgement sound when a key posture's flashes appear: one per key, the best tier among its
  markers (an unseen marker makes none);
- coin when the credits shown go up, start when a game starts, menu move and select on the
  song wheel, the name entry and the operator menu;
- the operator's sync calibration's click (``screen["click"]``: beats on the game's clock):
  made whole when the page shows it, silence up to its first beat then a click per beat
  (:func:`clonemotion.songs.synth.click_track`), and started at once, so its beats are exactly
  a period apart; it is heard from the next buffer the mixer takes, so it is made half a
  buffer early and its beats are heard within half a buffer of their times (12 ms at 1024
  samples: set a smaller buffer for a finer calibration). No menu sound plays on that page's
  taps.

**The clock**: :meth:`AudioDirector.clock_position_s` is what the host gives
:class:`~clonemotion.game.clock.MusicClock` as the audio position during a dance: seconds of
output into the dance's stretch, so that ``music_t_s = start_s + speed * position`` (less the
latency offset). It is the mixer's position while the music plays, and with no sound (no
device, a song whose music does not play, a failure mid-song) the system-clock continuation
from the moment the music should have started, so the game runs on. During the lead-in before
the music starts, and between dances, it is None: the host's clock runs the game then.

The director only reads the views; it changes nothing in the game. Host times are arguments.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from clonemotion.audio.mixer import RATE_HZ, Mixer, doctor_lines, mixer_lines, open_mixer
from clonemotion.audio.music import MusicPlayer
from clonemotion.audio.sounds import JUDGEMENTS, SoundBank, judgement_sound
from clonemotion.errors import CloneMotionError
from clonemotion.game.states import TAIL_S
from clonemotion.songs.synth import click_track

if TYPE_CHECKING:  # the views are only read: no need to import the display's code
    from clonemotion.render.view import FrameView

PREVIEW_FADE_IN_MS = 600
PREVIEW_FADE_OUT_MS = 250  # mostly done when the next preview starts (0.25 s at rest)
PREVIEW_REST_S = 1.0  # silence between the end of a preview and its next round
DANCE_FADE_OUT_MS = 250  # the music's end when a dance is left (no click)
SECTION_MARGIN_S = 0.5  # practice: music stretched past the stretch's tail, in music seconds
REOPEN_EVERY_S = 30.0  # without sound: how often the attract loop tries the mixer again
RESTART_S = 0.5  # a dance's time going back this much: the same stretch begun again
SAME_FLASH_S = 1e-3  # two flashes made this close in music time belong to one key posture
_CREDITS = re.compile(r"CREDITS? (\d+)(?:\s+(\d+)/\d+)?")
_GAME_STARTS = {("attract", "calibration"), ("game_over", "select")}

SongMusic = Path | Mapping[str, Path] | Callable[[str], Path | None]


def _music_lookup(songs: SongMusic) -> Callable[[str], Path | None]:
    """A function from a song id to its music file, from a songs folder, a mapping or one."""
    if callable(songs):
        return songs
    if isinstance(songs, Mapping):
        return lambda song_id: None if songs.get(song_id) is None else Path(songs[song_id])
    folder = Path(songs)
    cache: dict[str, Path | None] = {}

    def from_folder(song_id: str) -> Path | None:
        if song_id not in cache:
            from clonemotion.songs import load_song

            try:
                cache[song_id] = load_song(folder / song_id, check_media=False).music_file
            except CloneMotionError:
                cache[song_id] = None
        return cache[song_id]

    return from_folder


def _credits_shown(screen: Mapping[str, Any]) -> tuple[int, int] | None:
    """(credits, coins towards the next) from the credit line, None when it shows none."""
    match = _CREDITS.search(str(screen.get("credits") or ""))
    if match is None:
        return None
    return int(match.group(1)), int(match.group(2) or 0)


def _menu_place(view: FrameView) -> tuple[Any, Any] | None:
    """Where a menu is: (which page, where on it) — a change of the first is a select, of the
    second a move. None on screens without a menu."""
    screen = view.screen
    if view.state == "select":
        return ("wheel", screen.get("index"))
    if view.state == "name_entry":
        return (screen.get("position"), screen.get("name"))
    if view.state == "operator":
        return ((screen.get("page"), screen.get("title")),
                (screen.get("cursor"), screen.get("index"), screen.get("digit"),
                 screen.get("entered")))
    return None


class _DanceMusic:
    """The music of one dance: when it starts (host time) and from where."""

    def __init__(self, key: tuple, path: Path | None, start_s: float, end_s: float,
                 speed: float, from_s: float, starts_now_s: float, audible: bool) -> None:
        self.key = key
        self.path = path
        self.start_s = start_s
        self.speed = speed
        self.from_s = from_s
        self.until_s = None if speed == 1.0 else end_s + TAIL_S + SECTION_MARGIN_S
        self.starts_now_s = starts_now_s
        self.music_t_s = -math.inf  # the dance's time at the last frame
        self.wanted = audible  # whether it should be heard (the attract setting)
        self.audible = audible and path is not None
        self.started = False


class AudioDirector:
    """Drives the music and the sounds from the frames shown (see the module docstring).

    ``songs``: the songs folder, a mapping of song id to music file, or a function giving it.
    ``config``: the settings, or a function giving the settings in effect (the operator menu
    replaces the cabinet's when it saves one: ``lambda: machine.cabinet.config``); the
    director reads ``plays.offset_ms`` from it at each song. ``player`` and ``sounds`` default
    to the real ones on ``mixer``; tests give recorders."""

    def __init__(self, mixer: Mixer, songs: SongMusic, config=None, *,
                 player: MusicPlayer | None = None, sounds: SoundBank | None = None,
                 reopen: Callable[[Any], Mixer] | None = open_mixer,
                 submit: Callable[..., Future] | None = None) -> None:
        self.mixer = mixer
        self._reopen = reopen
        self._next_reopen_s: float | None = None
        self._reopening: Future | None = None
        self._worker: ThreadPoolExecutor | None = None
        self._submit = submit or self._in_background
        self.config = config
        self.player = player if player is not None else MusicPlayer(mixer)
        if sounds is None:
            sounds = SoundBank(mixer)
            sounds.prepare()  # made now, at start-up (0.2 s), not at the first coin
        self.sounds = sounds
        self._music_of = _music_lookup(songs)
        self._previous: FrameView | None = None
        self._dance: _DanceMusic | None = None
        self._flashes_seen: list[float] = []  # music times the flashes shown were made at
        self._preview: tuple | None = None  # (song, from_s, length_s) playing
        self._preview_restart_s: float | None = None
        self._jingle_round: int | None = None
        self._missing: dict[str, str] = {}  # song id: why its music does not play
        self._click: tuple | None = None  # the sync calibration's click playing

    # -- every frame -----------------------------------------------------------------------

    def update(self, view: FrameView, now_s: float) -> None:
        """One display frame: start, stop and play what changed since the last one."""
        previous = self._previous
        self._previous = view
        self._sync_click(view)
        self._interface(previous, view)
        self._attract(view)
        self._preview_music(view, now_s)
        self._dance_music(view, now_s)
        self._try_reopen(view, now_s)

    def clock_position_s(self, now_s: float) -> float | None:
        """The audio position for MusicClock while a dance's music plays: seconds of output
        into the dance's stretch (the system-clock continuation when it is heard nowhere).
        None when no dance is shown and during a dance's lead-in, before its music starts:
        the host's clock runs then, and the MusicClock starts afresh (seeks) at the first
        position."""
        dance = self._dance
        if dance is None:
            return None
        if not dance.started:  # the lead-in: the host's clock runs the countdown
            return None
        played_s = self.player.position_s(now_s) if dance.audible else \
            float(now_s) - dance.starts_now_s  # heard nowhere: the host's clock
        return (dance.from_s - dance.start_s) / dance.speed + played_s

    def music_position_s(self, now_s: float) -> float | None:
        """The window host's name for :meth:`clock_position_s`."""
        return self.clock_position_s(now_s)

    def device_lost(self, now_s: float) -> None:
        """The host saw the sound device go (pygame.AUDIODEVICEREMOVED, not a capture device):
        everything continues on the system clock, silent."""
        self.player.device_lost("the sound device was removed; the game runs on the system "
                                "clock", now_s)

    # -- what the operator sees -------------------------------------------------------------

    def status(self) -> tuple[str, ...]:
        """Lines for the HUD: nothing while the sound works."""
        if not self.mixer.available:
            return ("no sound: running on the system clock",)
        dance = self._dance
        if dance is not None and dance.wanted and dance.path is None:
            return (f"no music for {dance.key[1]}: running on the system clock",)
        if self.player.failed and self.player.on_system_clock:
            return ("music failed: running on the system clock",)
        return ()

    def doctor_lines(self) -> list[str]:
        """What ``clonemotion doctor`` and the operator's device page say about the sound in
        this running game (the mixer, a failure, songs whose music does not play)."""
        config = self._settings()
        lines = doctor_lines(config, self.mixer) if config is not None else \
            mixer_lines(self.mixer)
        if self.mixer.available and self.player.failed:
            lines.append(f"audio: last song: {self.player.failed}")
        lines += [f"audio: {song}: {why}" for song, why in sorted(self._missing.items())]
        return lines

    def close(self) -> None:
        self.player.close()
        if self._worker is not None:
            self._worker.shutdown(wait=True)  # a mixer being opened is closed with the rest
            self._worker = None
        if self._reopening is not None and self._reopening.done():
            mixer = self._reopening.result()
            if mixer is not self.mixer:
                mixer.close()

    def _in_background(self, work: Callable, *args: Any) -> Future:
        if self._worker is None:
            self._worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="mixer-open")
        return self._worker.submit(work, *args)

    def _settings(self):
        return self.config() if callable(self.config) else self.config

    # -- the parts ----------------------------------------------------------------------------

    def _interface(self, previous: FrameView | None, view: FrameView) -> None:
        if previous is None:
            return
        shown, before = _credits_shown(view.screen), _credits_shown(previous.screen)
        if shown is not None and before is not None and shown > before:
            self.sounds.play("coin")
        if (previous.state, view.state) in _GAME_STARTS:
            self.sounds.play("start")
        elif previous.state == "select" and view.state == "play":
            self.sounds.play("menu_select")
        elif previous.state == view.state:
            place, was = _menu_place(view), _menu_place(previous)
            if place is not None and was is not None and place != was:
                self.sounds.play("menu_select" if place[0] != was[0] else "menu_move")

    def _attract(self, view: FrameView) -> None:
        if view.state != "attract":
            self._jingle_round = None
            return
        screen = view.screen
        round_ = screen.get("round")
        if screen.get("screen") == "logo" and screen.get("sound") and \
                round_ != self._jingle_round:
            self._jingle_round = round_
            self.sounds.play("attract_jingle")

    def _try_reopen(self, view: FrameView, now_s: float) -> None:
        """Without sound, try to open the mixer again every :data:`REOPEN_EVERY_S` on the
        attract loop's still screens (a device plugged in again, a mixer someone closed),
        never during a song. The try runs on a worker thread (SDL's probing of the sound
        system takes a tenth of a second: frames would stutter); nothing touches the mixer
        meanwhile, as everything is silent, and the new one is taken when it is ready."""
        if self._reopening is not None:
            if self._reopening.done():
                job, self._reopening = self._reopening, None
                mixer = job.result()
                if mixer.available:
                    self.mixer = mixer
                    self.player.use(mixer)
                    self.sounds.use(mixer)
                    self._next_reopen_s = None
            return
        if self.mixer.available or self._reopen is None:
            return
        if self._next_reopen_s is None:
            self._next_reopen_s = now_s + REOPEN_EVERY_S
        config = self._settings()
        if now_s < self._next_reopen_s or config is None or view.state != "attract" \
                or view.dance is not None or self.player.playing:
            return
        self._next_reopen_s = now_s + REOPEN_EVERY_S
        self._reopening = self._submit(self._reopen, config)

    def _sync_click(self, view: FrameView) -> None:
        click = view.screen.get("click") if view.state == "operator" and \
            view.screen.get("page") == "sync" else None
        key = None if click is None else (float(click["first_beat_s"]),
                                          float(click["period_s"]), int(click["beats"]))
        if key == self._click:
            return
        if self._click is not None:
            self.sounds.stop_track()
        self._click = key
        if key is None:
            return
        first_beat_s, period_s, beats = key
        # the page's times are the game's, as the view's; a sound starts at the next buffer
        # the mixer takes, half a buffer later on average: the click is made that much earlier
        lead_s = first_beat_s - view.now_s - 0.5 * self.mixer.buffer_s
        skipped = max(0, math.ceil(-lead_s / period_s - 1e-9))  # beats already gone
        lead_s += skipped * period_s
        clicks = click_track(60.0 / period_s, (beats - skipped) * period_s, RATE_HZ)
        silence = np.zeros((int(round(lead_s * RATE_HZ)), 2), np.float32)
        self.sounds.play_track(np.concatenate([silence, clicks]))

    def _preview_music(self, view: FrameView, now_s: float) -> None:
        preview = view.screen.get("preview") if view.state == "select" else None
        wanted = None if preview is None else (preview.get("song"), float(preview["from_s"]),
                                               float(preview["length_s"]))
        if wanted != self._preview:
            if self._preview is not None:
                self.player.fade_out(PREVIEW_FADE_OUT_MS)
            self._preview = wanted
            self._preview_restart_s = None
            if wanted is not None:
                self._play_preview(now_s)
            return
        if wanted is None:
            return
        if self._preview_restart_s is None:
            if self.player.position_s(now_s) >= wanted[2]:
                self.player.fade_out(int(PREVIEW_REST_S * 1000))
                self._preview_restart_s = now_s + 2 * PREVIEW_REST_S
        elif now_s >= self._preview_restart_s:
            self._preview_restart_s = None
            self._play_preview(now_s)

    def _play_preview(self, now_s: float) -> None:
        song, from_s, _ = self._preview
        path = self._path(song)
        if path is not None:
            self.player.play(path, from_s, now_s=now_s, fade_in_ms=PREVIEW_FADE_IN_MS)

    def _dance_music(self, view: FrameView, now_s: float) -> None:
        dance = view.dance
        key = None if dance is None else (view.state, dance.song_id, dance.start_s,
                                          dance.end_s, dance.speed)
        current = self._dance
        restarted = current is not None and dance is not None and \
            dance.music_t_s < current.music_t_s - RESTART_S  # the same stretch again
        if current is not None and (current.key != key or restarted):
            if current.started and current.audible:
                self.player.fade_out(DANCE_FADE_OUT_MS)
            self._dance = current = None
        if dance is None:
            return
        audible = view.state != "attract" or bool(view.screen.get("sound"))
        if current is None:
            current = self._dance = self._begin(key, dance, now_s, audible)
            self._flashes_seen = [self._made_at(mark, dance) for mark in dance.flashes]
        else:
            self._judge(dance, audible)
        current.music_t_s = dance.music_t_s
        if not current.started and now_s >= current.starts_now_s:
            current.started = True
            if current.audible:
                self.player.play(current.path, current.from_s, current.speed, now_s=now_s,
                                 until_s=current.until_s)
                if self.player.failed and self.mixer.available:
                    self._missing[dance.song_id] = self.player.failed

    def _begin(self, key: tuple, dance, now_s: float, audible: bool) -> _DanceMusic:
        """A new dance: when its music starts, and (practice) its section prepared."""
        path = self._path(dance.song_id) if audible else None
        # A play's music time is what the player hears, the latency (plays.offset_ms) behind
        # what the mixer plays: the music starts that much before the dance's start. (The
        # attract demo's time is the host's own.)
        config = self._settings()
        latency_s = 0.0 if config is None or key[0] == "attract" else \
            float(config["plays.offset_ms"]) / 1000.0
        countdown_s = max(0.0, (dance.start_s - dance.music_t_s) / dance.speed - latency_s)
        from_s = dance.start_s
        if countdown_s == 0.0 and dance.speed == 1.0:  # joined after it began (the demo)
            from_s = max(dance.start_s, dance.music_t_s + latency_s)
        music = _DanceMusic(key, path, dance.start_s, dance.end_s, dance.speed, from_s,
                            float(now_s) + countdown_s, audible)
        if music.audible and music.speed != 1.0:
            self.player.prepare(path, music.from_s, music.speed, music.until_s)
        return music

    @staticmethod
    def _made_at(mark, dance) -> float:
        """The music time a flash was made at (its age is in wall seconds)."""
        return dance.music_t_s - mark.age_s * dance.speed

    def _judge(self, dance, audible: bool) -> None:
        """One judgement sound for the newest key posture whose flashes just appeared."""
        horizon = dance.music_t_s - 5.0 * max(dance.speed, 1.0)
        self._flashes_seen = [t for t in self._flashes_seen if t >= horizon]
        new: dict[float, list[str]] = {}
        for mark in dance.flashes:
            made = self._made_at(mark, dance)
            if any(abs(made - seen) <= SAME_FLASH_S for seen in self._flashes_seen):
                continue
            key = next((t for t in new if abs(t - made) <= SAME_FLASH_S), made)
            new.setdefault(key, []).append(mark.tier)
        if not new:
            return
        self._flashes_seen.extend(new)
        tiers = new[max(new)]
        best = min((tier for tier in tiers if tier in JUDGEMENTS), key=JUDGEMENTS.index,
                   default=None)
        if best is not None and audible:
            self.sounds.play(judgement_sound(best))

    def _path(self, song_id: str | None) -> Path | None:
        if song_id is None:
            return None
        path = self._music_of(song_id)
        if path is None:
            self._missing[song_id] = "no music file found"
        return path
