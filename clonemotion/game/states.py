"""The cabinet's screens (see :mod:`clonemotion.game.machine`) and the flow between them.

Each screen keeps its own timers from the time it was entered. Timings follow the arcade
conventions in NOTES.md (StepMania's attract loop, its wheel and its name entry).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from clonemotion.body.calibrate import BodyCalibration, calibrate, calibration_of_body
from clonemotion.errors import CalibrationError
from clonemotion.game.cabinet import Cabinet, song_length_s
from clonemotion.game.dancer import DanceMarkers
from clonemotion.game.machine import Action
from clonemotion.game.practice import practice_plan
from clonemotion.game.session import PlaySetup, Session
from clonemotion.kinematics.body import Body
from clonemotion.motion import Motion
from clonemotion.songs import Song
from clonemotion.tracking.frame import MarkerFrame

ATTRACT_SCREENS = (("logo", 5.0), ("how_to_play", 25.0), ("demo", 60.0), ("high_scores", 10.0))
DEMO_RATE_HZ = 60.0
DEMO_DELAY_S = 0.12
DEMO_NOISE_M = 0.004
SELECT_TIMEOUT_S = 30.0
PREVIEW_AFTER_S = 0.25
CALIBRATION_HOLD_S = 2.0
CALIBRATION_TIMEOUT_S = 30.0
CALIBRATION_CHECK_S = 0.1
CALIBRATION_STILL_M = 0.15
DEFAULT_STATURE_M = 1.70
LEAD_IN_S = 2.0
TAIL_S = 1.0
RESULTS_S = 12.0
NAME_LENGTH = 4
NAME_TIMEOUT_S = 30.0
NAME_ALPHABET = "ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789 "
NO_NAME = "ANON"  # a name entered as spaces only (the store keeps no empty names)
PRACTICE_OFFER_S = 10.0
GAME_OVER_S = 10.0


@dataclass(frozen=True)
class Dance:
    """What a screen has danced, for the display (the play, practice, the attract demo):
    ``motion`` is the song's dance on ``calibration``'s body (motion time = music time minus the
    song's ``offset_s``), ``session`` the play judging it, at music time ``music_t_s``, of the
    stretch ``start_s``..``end_s`` (music time)."""

    song: Song
    motion: Motion
    session: Session
    music_t_s: float
    speed: float
    calibration: BodyCalibration
    start_s: float
    end_s: float


class _Screen:
    name = ""

    def enter(self, cabinet: Cabinet, now_s: float) -> None:
        self.entered_s = now_s

    def action(self, cabinet: Cabinet, action: Action, now_s: float) -> str | None:
        if action is Action.COIN:
            cabinet.messages.append(cabinet.credits.insert_coin(now_s))  # the corner shows it
        return None

    def tick(self, cabinet: Cabinet, now_s: float) -> str | None:
        return None

    def view(self, cabinet: Cabinet, now_s: float) -> dict:
        return {"credits": cabinet.credits.display(),
                "can_start": bool(cabinet.songs) and cabinet.credits.can_start(),
                "no_songs": not cabinet.songs, "notices": cabinet.notices(now_s)}

    @staticmethod
    def _game_started(cabinet: Cabinet, action: Action, now_s: float) -> bool:
        """START with a credit (or in free play) begins a game; without a song to play it does
        not, and the credit is kept."""
        if action is not Action.START:
            return False
        if not cabinet.songs:
            cabinet.say("no song can be played: call the operator", now_s)  # credits stay
            return False
        if cabinet.credits.can_start():
            cabinet.credits.start_game(now_s)
            return True
        return False


class Attract(_Screen):
    """Logo, how to play, a demo play by the synthetic dancer, high scores; round again."""

    name = "attract"

    def enter(self, cabinet: Cabinet, now_s: float) -> None:
        super().enter(cabinet, now_s)
        cabinet.player = None
        cabinet.credits.end_game(now_s)  # one the operator's service key interrupted
        self.demo: Session | None = None
        self.demo_song = None

    def _screen(self, cabinet: Cabinet, now_s: float) -> tuple[int, str, float]:
        screens = [(screen, seconds) for screen, seconds in ATTRACT_SCREENS
                   if cabinet.songs or screen != "demo"]  # no demo without a song to dance
        loop = sum(seconds for _, seconds in screens)
        elapsed = (now_s - self.entered_s) % loop
        rounds = int((now_s - self.entered_s) // loop)
        for screen, seconds in screens:
            if elapsed < seconds:
                return rounds, screen, elapsed
            elapsed -= seconds
        return rounds, screens[-1][0], elapsed

    def action(self, cabinet: Cabinet, action: Action, now_s: float) -> str | None:
        super().action(cabinet, action, now_s)
        return "start" if self._game_started(cabinet, action, now_s) else None

    def tick(self, cabinet: Cabinet, now_s: float) -> str | None:
        _, screen, elapsed = self._screen(cabinet, now_s)
        if screen == "demo" and cabinet.songs:
            if self.demo is None:
                self._start_demo(cabinet, now_s - elapsed)
            self._dance_demo(now_s)
        elif self.demo is not None:
            self.demo = None
        return None

    def _start_demo(self, cabinet: Cabinet, started_s: float) -> None:
        song = cabinet.rng.choice(cabinet.songs)
        calibration = calibration_of_body(Body.from_stature(DEFAULT_STATURE_M))
        motion, chart = cabinet.prepared(song, calibration)
        self.demo_calibration = calibration
        self.demo_markers = DanceMarkers(motion)
        self.demo_rng = np.random.default_rng(cabinet.rng.randrange(2**32))
        self.demo_song = song
        self.demo = Session(chart, settings=cabinet.settings)
        self.demo_started_s = started_s
        self.demo_fed_s = started_s

    def _dance_demo(self, now_s: float) -> None:
        times = np.arange(self.demo_fed_s, now_s, 1.0 / DEMO_RATE_HZ)
        if not len(times):
            return
        self.demo_fed_s = float(times[-1] + 1.0 / DEMO_RATE_HZ)
        music = times - self.demo_started_s
        markers = self.demo_markers.at(music - self.demo_song.offset_s - DEMO_DELAY_S)
        markers = markers + self.demo_rng.normal(0.0, DEMO_NOISE_M, markers.shape)
        seen = np.ones(markers.shape[1], dtype=bool)
        for t, m in zip(music, markers):
            self.demo.feed(MarkerFrame(float(t), m, seen))

    def dance(self, cabinet: Cabinet, now_s: float) -> Dance | None:
        """The demo play while it is shown."""
        if self.demo is None or self._screen(cabinet, now_s)[1] != "demo":
            return None
        motion, _ = cabinet.prepared(self.demo_song, self.demo_calibration)
        return Dance(self.demo_song, motion, self.demo, now_s - self.demo_started_s, 1.0,
                     self.demo_calibration, 0.0, song_length_s(self.demo_song))

    def view(self, cabinet: Cabinet, now_s: float) -> dict:
        rounds, screen, elapsed = self._screen(cabinet, now_s)
        every = cabinet.config["cabinet.attract_sound_every"]
        sound = every > 0 and rounds % every == 0
        view = {**super().view(cabinet, now_s), "screen": screen, "screen_s": elapsed,
                "demo_song": self.demo_song.id if self.demo_song and screen == "demo" else None,
                "sound": sound, "round": rounds}
        if screen == "high_scores":
            view["high_scores"] = {song.id: cabinet.credits.top_scores(song.id, 3)
                                   for song in cabinet.songs}
            view["song_titles"] = {song.id: song.title for song in cabinet.songs}
        return view


class Select(_Screen):
    """The wheel of songs; the music preview plays once the wheel has rested."""

    name = "select"

    def enter(self, cabinet: Cabinet, now_s: float) -> None:
        super().enter(cabinet, now_s)
        known = [song.id for song in cabinet.songs]
        self.index = known.index(cabinet.song.id) if cabinet.song and cabinet.song.id in known \
            else 0
        self.moved_s = now_s
        # the wheel's best scores: read once, they do not change while it turns
        self.best = {song.id: next((score for _, score in cabinet.credits.top_scores(song.id, 1)),
                                   None) for song in cabinet.songs}

    def action(self, cabinet: Cabinet, action: Action, now_s: float) -> str | None:
        super().action(cabinet, action, now_s)
        if not cabinet.songs:
            return None
        if action in (Action.LEFT, Action.RIGHT):
            step = -1 if action is Action.LEFT else 1
            self.index = (self.index + step) % len(cabinet.songs)
            self.moved_s = now_s
        elif action in (Action.SELECT, Action.START):
            return self._choose(cabinet, now_s)
        return None

    def _choose(self, cabinet: Cabinet, now_s: float) -> str | None:
        song = cabinet.songs[self.index]
        if not cabinet.credits.can_play(song_length_s(song)):
            cabinet.say(f"{song.title} is a long song: it needs "
                        f"{cabinet.credits.stage_cost(song_length_s(song))} stages", now_s)
            return None
        cabinet.song = song
        return "chosen"

    def tick(self, cabinet: Cabinet, now_s: float) -> str | None:
        if cabinet.songs and now_s - self.entered_s >= SELECT_TIMEOUT_S:
            # the song under the wheel, else the first that fits (said only if none does)
            fits = [k for k, song in enumerate(cabinet.songs)
                    if cabinet.credits.can_play(song_length_s(song))]
            if fits and self.index not in fits:
                self.index = fits[0]
            return self._choose(cabinet, now_s) or "no_song"
        return None

    def view(self, cabinet: Cabinet, now_s: float) -> dict:
        if not cabinet.songs:
            return {**super().view(cabinet, now_s), "songs": [], "message": "no songs"}
        song = cabinet.songs[self.index]
        rested = now_s - self.moved_s >= PREVIEW_AFTER_S
        return {**super().view(cabinet, now_s), "index": self.index,
                "songs": [{"id": s.id, "title": s.title, "artist": s.artist,
                           "difficulty": s.difficulty, "length_s": round(song_length_s(s), 1),
                           "best_score": self.best.get(s.id)}
                          for s in cabinet.songs],
                "preview": {"song": song.id, "from_s": song.preview_start_s,
                            "length_s": song.preview_length_s} if rested else None,
                "time_left_s": max(0.0, SELECT_TIMEOUT_S - (now_s - self.entered_s)),
                "stages_left": cabinet.credits.stages_left}


class Calibration(_Screen):
    """The player holds a calibration pose for ``CALIBRATION_HOLD_S``. The hold fills a bar
    while the pose of the moment is one (checked every ``CALIBRATION_CHECK_S``) and no marker
    strays ``CALIBRATION_STILL_M`` from where it began; a pose that is not one says at once
    what to change, and starts the hold again. A player who goes on to another song is not
    asked again."""

    name = "calibration"

    def enter(self, cabinet: Cabinet, now_s: float) -> None:
        super().enter(cabinet, now_s)
        self.frames: deque[MarkerFrame] = deque()  # the last hold's worth of tracker frames
        self.advice = "raise both arms to the sides and hold still"
        self.hold_start_s: float | None = None  # tracker time the hold began
        self._hold_from_m: np.ndarray | None = None  # the markers when it began
        self._checked_s = -math.inf

    def frame(self, cabinet: Cabinet, frame: MarkerFrame, now_s: float) -> str | None:
        positions = np.asarray(frame.positions_m, dtype=float)
        seen = np.asarray(frame.visible, dtype=bool) & np.isfinite(positions).all(axis=1)
        self.frames.append(MarkerFrame(frame.t_s, positions, seen))
        while self.frames[0].t_s < frame.t_s - CALIBRATION_HOLD_S - CALIBRATION_CHECK_S:
            self.frames.popleft()
        if self._hold_from_m is not None and (np.linalg.norm(
                positions[seen] - self._hold_from_m[seen], axis=1) > CALIBRATION_STILL_M).any():
            self._hold_broken("hold still: keep your arms out and your feet in place")
        # A marker lost for a moment does not break a hold (the calibration allows for it).
        if frame.t_s - self._checked_s >= CALIBRATION_CHECK_S and \
                (self.hold_start_s is None or seen.all()):
            self._checked_s = frame.t_s
            try:
                calibrate(np.array([frame.t_s]), positions[None], seen[None])
            except CalibrationError as error:
                self._hold_broken(str(error))
            else:
                if self.hold_start_s is None:
                    self.hold_start_s, self._hold_from_m = frame.t_s, positions
                    self.advice = "hold still"
        if self.hold_start_s is None or frame.t_s - self.hold_start_s < CALIBRATION_HOLD_S:
            return None
        hold = [f for f in self.frames if f.t_s >= frame.t_s - CALIBRATION_HOLD_S]
        try:
            cabinet.player = calibrate(np.array([f.t_s for f in hold]),
                                       np.stack([f.positions_m for f in hold]),
                                       np.stack([f.visible for f in hold]))
        except CalibrationError as error:
            self._hold_broken(str(error))
            return None
        return "calibrated"

    def _hold_broken(self, advice: str) -> None:
        self.advice = advice
        self.hold_start_s, self._hold_from_m = None, None

    def latest(self) -> MarkerFrame | None:
        """The last tracker frame seen here (for the silhouette the player matches)."""
        return self.frames[-1] if self.frames else None

    def hold_progress(self) -> float | None:
        """How much of the hold is done (0 to 1), None while the player is not holding."""
        if self.hold_start_s is None:
            return None
        return min(1.0, (self.frames[-1].t_s - self.hold_start_s) / CALIBRATION_HOLD_S)

    def tick(self, cabinet: Cabinet, now_s: float) -> str | None:
        if now_s - self.entered_s >= CALIBRATION_TIMEOUT_S:
            cabinet.player = calibration_of_body(Body.from_stature(DEFAULT_STATURE_M))
            cabinet.say("calibration timed out: playing with an average body", now_s)
            return "timeout"
        return None

    def view(self, cabinet: Cabinet, now_s: float) -> dict:
        return {**super().view(cabinet, now_s), "advice": self.advice,
                "hold_progress": self.hold_progress(),
                "time_left_s": max(0.0, CALIBRATION_TIMEOUT_S - (now_s - self.entered_s))}


class Play(_Screen):
    """The song: the music starts ``LEAD_IN_S`` after the screen; the Session judges."""

    name = "play"
    speed = 1.0

    def enter(self, cabinet: Cabinet, now_s: float) -> None:
        super().enter(cabinet, now_s)
        song = cabinet.song
        cabinet.credits.play_song(song_length_s(song), now_s)
        self._begin(cabinet, now_s, None, None)

    def _begin(self, cabinet: Cabinet, now_s: float, start_s: float | None,
               end_s: float | None) -> None:
        song = cabinet.song
        cabinet.setup = PlaySetup(song.id, cabinet.player, cabinet.settings, start_s=start_s,
                                  end_s=end_s, speed=self.speed,
                                  offset_ms=float(cabinet.config["plays.offset_ms"]))
        _, chart = cabinet.prepared(song, cabinet.setup.calibration)
        cabinet.session = Session(chart, settings=cabinet.setup.settings, start_s=start_s,
                                  end_s=end_s)
        self.music_start_s = start_s if start_s is not None else 0.0
        self.music_end_s = end_s if end_s is not None else song_length_s(song)
        self.zero_host_s = now_s + LEAD_IN_S

    def music_t_s(self, cabinet: Cabinet, host_s: float) -> float:
        latency_s = cabinet.setup.offset_ms / 1000.0
        return self.music_start_s + self.speed * (host_s - self.zero_host_s - latency_s)

    def dance(self, cabinet: Cabinet, now_s: float) -> Dance:
        motion, _ = cabinet.prepared(cabinet.song, cabinet.setup.calibration)
        return Dance(cabinet.song, motion, cabinet.session, self.music_t_s(cabinet, now_s),
                     self.speed, cabinet.setup.calibration, self.music_start_s, self.music_end_s)

    def frame(self, cabinet: Cabinet, frame: MarkerFrame, now_s: float) -> str | None:
        music = self.music_t_s(cabinet, frame.t_s)
        cabinet.session.feed(MarkerFrame(music, frame.positions_m, frame.visible,
                                         frame.source_t_s, frame.sequence, frame.estimated))
        return None

    def tick(self, cabinet: Cabinet, now_s: float) -> str | None:
        if self.music_t_s(cabinet, now_s) < self.music_end_s + TAIL_S:
            return None
        cabinet.result = cabinet.session.finish()
        if cabinet.record_play is not None:
            cabinet.record_play(cabinet, now_s)
        return "finished"

    def view(self, cabinet: Cabinet, now_s: float) -> dict:
        music = self.music_t_s(cabinet, now_s)
        chart = cabinet.session.chart
        return {**super().view(cabinet, now_s), "song": cabinet.song.id, "music_t_s": music,
                "speed": self.speed, "moment_score": cabinet.session.moment_score,
                "ghosts": [key.t_s for key in chart.upcoming(music, 4)]}


class Results(_Screen):
    name = "results"

    def enter(self, cabinet: Cabinet, now_s: float) -> None:
        super().enter(cabinet, now_s)
        cabinet.high_score_rank = cabinet.credits.high_score_rank(cabinet.song.id,
                                                                  cabinet.result.score)

    def action(self, cabinet: Cabinet, action: Action, now_s: float) -> str | None:
        super().action(cabinet, action, now_s)
        return "done" if action in (Action.START, Action.SELECT) else None

    def tick(self, cabinet: Cabinet, now_s: float) -> str | None:
        return "done" if now_s - self.entered_s >= RESULTS_S else None

    def view(self, cabinet: Cabinet, now_s: float) -> dict:
        result = cabinet.result
        return {**super().view(cabinet, now_s), "song_title": cabinet.song.title,
                "score": result.score, "grade": result.grade,
                "moment_score": result.moment_score,
                "advice": [item.text for item in result.advice],
                "high_score_rank": cabinet.high_score_rank,
                "time_left_s": max(0.0, RESULTS_S - (now_s - self.entered_s))}


class NameEntry(_Screen):
    """Up to four characters: left and right change the one at the cursor, select moves on
    (and at the fourth finishes), back goes back one, start (or the timer) ends it."""

    name = "name_entry"

    def enter(self, cabinet: Cabinet, now_s: float) -> None:
        super().enter(cabinet, now_s)
        self.letters = [0]

    @property
    def text(self) -> str:
        return "".join(NAME_ALPHABET[k] for k in self.letters)

    def action(self, cabinet: Cabinet, action: Action, now_s: float) -> str | None:
        super().action(cabinet, action, now_s)
        if action in (Action.LEFT, Action.RIGHT):
            step = -1 if action is Action.LEFT else 1
            self.letters[-1] = (self.letters[-1] + step) % len(NAME_ALPHABET)
        elif action is Action.SELECT:
            if len(self.letters) == NAME_LENGTH:
                return self._save(cabinet, now_s)
            self.letters.append(0)
        elif action is Action.BACK and len(self.letters) > 1:
            self.letters.pop()
        elif action is Action.START:
            return self._save(cabinet, now_s)
        return None

    def _save(self, cabinet: Cabinet, now_s: float) -> str:
        name = self.text.strip() or NO_NAME
        cabinet.credits.add_high_score(cabinet.song.id, name, cabinet.result.score, now_s)
        cabinet.names.append(name)
        return "done"

    def tick(self, cabinet: Cabinet, now_s: float) -> str | None:
        return self._save(cabinet, now_s) if now_s - self.entered_s >= NAME_TIMEOUT_S else None

    def view(self, cabinet: Cabinet, now_s: float) -> dict:
        return {**super().view(cabinet, now_s), "name": self.text,
                "position": len(self.letters) - 1,
                "time_left_s": max(0.0, NAME_TIMEOUT_S - (now_s - self.entered_s))}


class PracticeOffer(_Screen):
    name = "practice_offer"

    def enter(self, cabinet: Cabinet, now_s: float) -> None:
        super().enter(cabinet, now_s)
        self.plan = practice_plan(cabinet.result, cabinet.session.chart)

    def action(self, cabinet: Cabinet, action: Action, now_s: float) -> str | None:
        super().action(cabinet, action, now_s)
        if action in (Action.START, Action.SELECT):
            return "practice"
        return "skip" if action is Action.BACK else None

    def tick(self, cabinet: Cabinet, now_s: float) -> str | None:
        if not self.plan or now_s - self.entered_s >= PRACTICE_OFFER_S:
            return "skip"
        return None

    def view(self, cabinet: Cabinet, now_s: float) -> dict:
        return {**super().view(cabinet, now_s),
                "steps": [step.title for step in self.plan],
                "advice": cabinet.result.advice[0].text if cabinet.result.advice else None}


class Practice(Play):
    """The stretch of the top advice: slowly, then at full speed (no stage is charged)."""

    name = "practice"

    def enter(self, cabinet: Cabinet, now_s: float) -> None:
        _Screen.enter(self, cabinet, now_s)
        self.steps = list(practice_plan(cabinet.result, cabinet.session.chart))
        self.step_results = []
        self._next_step(cabinet, now_s)

    def _next_step(self, cabinet: Cabinet, now_s: float) -> None:
        step = self.steps.pop(0)
        self.speed = step.speed
        self.title = step.title
        self._begin(cabinet, now_s, step.start_s, step.end_s)

    def tick(self, cabinet: Cabinet, now_s: float) -> str | None:
        if self.music_t_s(cabinet, now_s) < self.music_end_s + TAIL_S:
            return None
        self.step_results.append(cabinet.session.finish())
        if cabinet.record_play is not None:
            cabinet.record_play(cabinet, now_s)
        if self.steps:
            self._next_step(cabinet, now_s)
            return None
        return "finished"

    def view(self, cabinet: Cabinet, now_s: float) -> dict:
        return {**super().view(cabinet, now_s), "title": self.title}


class GameOver(_Screen):
    """The stages are spent. A player who puts in another credit and presses start goes on,
    without calibrating again."""

    name = "game_over"

    def enter(self, cabinet: Cabinet, now_s: float) -> None:
        super().enter(cabinet, now_s)
        cabinet.credits.end_game(now_s)

    def action(self, cabinet: Cabinet, action: Action, now_s: float) -> str | None:
        super().action(cabinet, action, now_s)
        return "continue" if self._game_started(cabinet, action, now_s) else None

    def tick(self, cabinet: Cabinet, now_s: float) -> str | None:
        return "done" if now_s - self.entered_s >= GAME_OVER_S else None

    def view(self, cabinet: Cabinet, now_s: float) -> dict:
        return {**super().view(cabinet, now_s),
                "continue_s": max(0.0, GAME_OVER_S - (now_s - self.entered_s))}


def _after_results(cabinet: Cabinet) -> str:
    if cabinet.high_score_rank is not None:
        return "name_entry"
    return _after_name(cabinet)


def _after_name(cabinet: Cabinet) -> str:
    if practice_plan(cabinet.result, cabinet.session.chart):
        return "practice_offer"
    return _after_song(cabinet)


def _after_song(cabinet: Cabinet) -> str:
    return "select" if cabinet.credits.has_stages() else "game_over"


# Where each screen's outcome leads: the whole flow of the game.
FLOW = {
    ("attract", "start"): "calibration",
    ("calibration", "calibrated"): "select",
    ("calibration", "timeout"): "select",
    ("select", "chosen"): "play",
    ("select", "no_song"): "game_over",
    ("play", "finished"): "results",
    ("results", "done"): _after_results,
    ("name_entry", "done"): _after_name,
    ("practice_offer", "practice"): "practice",
    ("practice_offer", "skip"): _after_song,
    ("practice", "finished"): _after_song,
    ("game_over", "done"): "attract",
    ("game_over", "continue"): "select",
    ("operator", "leave"): "attract",
}

SCREENS = {screen.name: screen for screen in (
    Attract, Select, Calibration, Play, Results, NameEntry, PracticeOffer, Practice, GameOver)}
