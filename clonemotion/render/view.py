"""What the screen shows, as an immutable snapshot of the game: the one thing renderers read.

:class:`FrameViewer` turns the cabinet's state machine at a time into a :class:`FrameView`: the
screen's own description (``Machine.view``), and for the screens that dance the figures to draw
already placed in *display space*. Renderers (the window, the offscreen frames) draw a view and
change nothing; the viewer holds no GL object and reads the game without changing it (its only
state is the avatar's reconstruction, which only the display needs, so replay without a screen
never pays for it).

Display space: metres, Y up, the floor at Y = 0, the character standing at the origin; the
camera is on the +Z side looking toward -Z, so screen right is +X. Figures are game-skeleton
joint positions ``(22, 3)`` (``clonemotion.kinematics.game.GAME_JOINTS``), drawn as bones
between each joint and its parent (:data:`BONES`).

**Facing** (the ``display.facing`` setting): in ``mirror`` (the default) the character faces the
player and is the mirror image of the dance, as a teacher facing a class: its positions are the
dance's reflected in the screen plane (Z to -Z), so the hand the player should raise is on the
player's side of the screen. In ``behind`` it is seen from behind, unreflected. The player's
avatar and the ghosts are shown the same way. The judge never sees any of this: it compares
the player with the dance as the player should do it.

**Ghosts**: the next key postures, frozen, slide in from the right at :data:`GHOST_SLIDE_M_PER_S`
(of wall time) and reach the character exactly at their key's time (offset 0).

**Flashes**: a judgement shows from the moment it is made (the key's time plus the judging
window) for :data:`FLASH_S`, at the judged joint of the avatar (of the character when no avatar).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from clonemotion.body.calibrate import calibration_pose
from clonemotion.body.reconstruct import Reconstructor
from clonemotion.evaluate.judge import Tier
from clonemotion.game.states import DEFAULT_STATURE_M, Dance
from clonemotion.kinematics.body import Body
from clonemotion.kinematics.game import GAME_JOINTS, game_skeleton
from clonemotion.kinematics.markers import MARKER_JOINTS, MARKERS
from clonemotion.tracking.frame import MarkerFrame

GHOSTS = 4
GHOST_SLIDE_M_PER_S = 1.1
GHOST_FADE_IN_M = 3.0  # beyond this offset a ghost is off the side of the picture
FLASH_S = 0.8
FACINGS = ("mirror", "behind")
BONES: tuple[tuple[int, int], ...] = tuple(
    (int(child), int(parent)) for child, parent in enumerate(game_skeleton().parents)
    if parent >= 0 and GAME_JOINTS[child] not in ("spine",))
_TIER_BY_TITLE = {tier.title: tier for tier in Tier}
_PELVIS = GAME_JOINTS.index("pelvis")


def _frozen(array: np.ndarray) -> np.ndarray:
    array = np.array(array, dtype=np.float32)
    array.setflags(write=False)
    return array


def _freeze(value: Any) -> Any:
    """A read-only copy of a screen's plain description (dicts, lists, numbers, strings)."""
    if isinstance(value, Mapping):
        return MappingProxyType({key: _freeze(item) for key, item in value.items()})
    if isinstance(value, list | tuple):
        return tuple(_freeze(item) for item in value)
    return value


@dataclass(frozen=True)
class Ghost:
    """A key posture on its way: ``joints_m`` already slid ``offset_m`` to the right."""

    t_s: float
    due_s: float  # wall seconds until it reaches the character
    offset_m: float
    joints_m: np.ndarray
    alpha: float
    is_next: bool
    label: str | None


@dataclass(frozen=True)
class FlashMark:
    """A judgement at a joint: ``age_s`` since it was made (the mark grows and fades with it)."""

    marker: str
    position_m: np.ndarray
    colour: tuple[float, float, float]  # 0..1 RGB
    text: str
    tier: str
    age_s: float


@dataclass(frozen=True)
class DanceView:
    """A screen that dances: the character, the player, the ghosts, the flashes, the HUD's
    numbers."""

    song_id: str
    title: str
    artist: str
    music_t_s: float
    start_s: float
    end_s: float
    speed: float
    character_m: np.ndarray
    avatar_m: np.ndarray | None
    avatar_confidence: np.ndarray | None
    ghosts: tuple[Ghost, ...]
    flashes: tuple[FlashMark, ...]
    markers_seen: tuple[bool, ...]
    moment_score: float
    combo: int
    mirrored: bool

    @property
    def progress(self) -> float:
        """How far through its stretch the play is, 0 to 1."""
        span = max(self.end_s - self.start_s, 1e-9)
        return float(np.clip((self.music_t_s - self.start_s) / span, 0.0, 1.0))

    @property
    def countdown_s(self) -> float:
        """Music seconds until the stretch starts (0 once it has)."""
        return max(0.0, self.start_s - self.music_t_s)


@dataclass(frozen=True)
class CalibrationView:
    """The silhouette to match (a T-pose of an average body) and the player's markers."""

    silhouette_m: np.ndarray
    markers_m: np.ndarray | None  # (5, 3) display space, NaN where not seen
    markers_seen: tuple[bool, ...]


@dataclass(frozen=True)
class ResultsView:
    """The results screen's curve: the advised limb's height, reference against player (NaN
    where not seen), in statures, over the song; ``marked_s`` the advised stretch."""

    limb: str | None
    t_s: np.ndarray
    reference: np.ndarray
    player: np.ndarray
    marked_s: tuple[float, float] | None
    limbs: tuple[tuple[str, float], ...]


@dataclass(frozen=True)
class FrameView:
    """Everything one picture shows. ``screen`` is the state's own description (read-only)."""

    state: str
    now_s: float
    screen: Mapping[str, Any]
    dance: DanceView | None
    calibration: CalibrationView | None
    results: ResultsView | None
    status: tuple[str, ...]


def ghost_offset_m(due_s: float) -> float:
    """How far right of the character a ghost is ``due_s`` wall seconds before its time."""
    return GHOST_SLIDE_M_PER_S * max(0.0, due_s)


def display_space(positions_m: np.ndarray, origin_xz: np.ndarray, mirrored: bool) -> np.ndarray:
    """World positions ``(..., 3)`` moved so ``origin_xz`` is at the origin, reflected in the
    screen plane when ``mirrored``."""
    shown = np.array(positions_m, dtype=np.float64)
    shown[..., 0] -= origin_xz[0]
    shown[..., 2] -= origin_xz[1]
    if mirrored:
        shown[..., 2] *= -1.0
    return shown


def combo_of(flashes: Sequence) -> int:
    """Key postures in a row, counted back from the last judged one, where no seen marker
    was a Miss (a key whose markers were all unseen neither breaks nor counts)."""
    by_key: dict[float, list] = {}
    for flash in flashes:
        by_key.setdefault(flash.t_s, []).append(flash.tier)
    combo = 0
    for key_t in sorted(by_key, reverse=True):
        seen = [tier for tier in by_key[key_t] if tier is not Tier.UNSEEN]
        if not seen:
            continue
        if Tier.MISS in seen:
            break
        combo += 1
    return combo


class FrameViewer:
    """Makes the :class:`FrameView` of a machine at a time (see the module docstring)."""

    def __init__(self, facing: str = "mirror") -> None:
        if facing not in FACINGS:
            raise ValueError(f"facing must be one of {FACINGS}, not {facing!r}")
        self.mirrored = facing == "mirror"
        self._avatar: tuple[int, Reconstructor] | None = None
        self._silhouette: np.ndarray | None = None

    def view(self, machine: Any, now_s: float, status: Sequence[str] = ()) -> FrameView:
        screen = machine.view(now_s)
        state = screen["state"]
        dance = machine.dance(now_s)
        calibration = self._calibration(machine.state) if state == "calibration" else None
        results = None
        if state == "results" and machine.cabinet.result is not None:
            results = self._results(machine.cabinet.result, machine.cabinet.session)
        return FrameView(state, float(now_s), _freeze(screen),
                         self._dance(dance) if dance is not None else None, calibration,
                         results, tuple(status))

    def play_frame(self, dance: Dance, now_s: float, status: Sequence[str] = ()) -> FrameView:
        """The picture of a play without a cabinet around it (a replay rendered to frames):
        the play screen's view as :class:`~clonemotion.game.states.Play` gives it."""
        session = dance.session
        screen = {"state": "play", "song": dance.song.id, "music_t_s": dance.music_t_s,
                  "speed": dance.speed, "moment_score": session.moment_score,
                  "ghosts": [key.t_s for key in session.chart.upcoming(dance.music_t_s, GHOSTS)]}
        return FrameView("play", float(now_s), _freeze(screen), self._dance(dance), None, None,
                         tuple(status))

    def results_frame(self, result: Any, session: Any, song_title: str, now_s: float,
                      status: Sequence[str] = ()) -> FrameView:
        """The results screen of a finished play without a cabinet (a replay's last frames),
        as :class:`~clonemotion.game.states.Results` gives it (no high-score rank)."""
        screen = {"state": "results", "song_title": song_title, "score": result.score,
                  "grade": result.grade,
                  "moment_score": result.moment_score,
                  "advice": [item.text for item in result.advice], "high_score_rank": None}
        return FrameView("results", float(now_s), _freeze(screen), None, None,
                         self._results(result, session), tuple(status))

    def _dance(self, dance: Dance) -> DanceView:
        motion = dance.motion
        positions = motion.positions_m
        origin = positions[0, _PELVIS, [0, 2]]
        music = dance.music_t_s

        def pose_at(t_s: float) -> np.ndarray:
            frame = (t_s - dance.song.offset_s) * motion.fps
            lower = int(np.clip(np.floor(frame), 0, len(positions) - 1))
            upper = min(lower + 1, len(positions) - 1)
            weight = float(np.clip(frame - lower, 0.0, 1.0))
            return positions[lower] * (1.0 - weight) + positions[upper] * weight

        character = display_space(pose_at(music), origin, self.mirrored)
        ghosts = []
        upcoming = dance.session.chart.upcoming(music, GHOSTS)
        for k, key in enumerate(upcoming):
            due = (key.t_s - music) / dance.speed
            offset = ghost_offset_m(due)
            if offset > GHOST_FADE_IN_M + 1.0:
                continue
            joints = display_space(positions[min(key.frame, len(positions) - 1)], origin,
                                   self.mirrored)
            joints[:, 0] += offset
            fade = float(np.clip((GHOST_FADE_IN_M + 1.0 - offset), 0.0, 1.0))
            alpha = (0.6 if k == 0 else 0.35) * fade
            ghosts.append(Ghost(key.t_s, due, offset, _frozen(joints), alpha, k == 0, key.label))
        avatar, confidence, seen = self._player(dance, character)
        anchor = avatar if avatar is not None else character
        window_s = dance.session.settings.judge_window_s
        flashes = []
        for flash in dance.session.flashes:
            age = (music - (flash.t_s + window_s)) / dance.speed
            if 0.0 <= age <= FLASH_S:
                joint = GAME_JOINTS.index(MARKER_JOINTS[flash.joint])
                colour = tuple(c / 255.0 for c in flash.tier.colour)
                flashes.append(FlashMark(flash.joint, _frozen(anchor[joint]), colour,
                                         flash.text, flash.tier.title, age))
        song = dance.song
        return DanceView(song.id, song.title, song.artist, music, dance.start_s, dance.end_s,
                         dance.speed, _frozen(character),
                         None if avatar is None else _frozen(avatar),
                         None if confidence is None else _frozen(confidence),
                         tuple(ghosts), tuple(flashes), seen,
                         float(dance.session.moment_score),
                         combo_of(dance.session.flashes), self.mirrored)

    def _player(self, dance: Dance, character: np.ndarray):
        """The avatar, laid over the character (pelvis on pelvis, heights kept)."""
        latest = dance.session.latest()
        if latest is None:
            return None, None, (False,) * len(MARKERS)
        seen = tuple(bool(v) for v in latest.visible)
        if self._avatar is None or self._avatar[0] != id(dance.session):
            self._avatar = (id(dance.session), Reconstructor(dance.calibration))
        positions = np.nan_to_num(latest.positions_m)
        pose = self._avatar[1].update(MarkerFrame(latest.t_s, positions, latest.visible))
        joints = np.array(pose.positions_m, dtype=np.float64)
        pelvis = joints[_PELVIS, [0, 2]].copy()
        avatar = display_space(joints, pelvis, self.mirrored)
        avatar[:, 0] += character[_PELVIS, 0]
        avatar[:, 2] += character[_PELVIS, 2]
        return avatar, pose.confidence, seen

    def _calibration(self, state: Any) -> CalibrationView:
        if self._silhouette is None:
            joints, _ = calibration_pose(Body.from_stature(DEFAULT_STATURE_M))
            self._silhouette = _frozen(display_space(joints, np.zeros(2), self.mirrored))
        latest = state.latest()
        if latest is None:
            return CalibrationView(self._silhouette, None, (False,) * len(MARKERS))
        markers = np.where(latest.visible[:, None], latest.positions_m, np.nan)
        centre = np.nanmean(markers[3:5, [0, 2]], axis=0) if latest.visible[3:5].any() \
            else np.zeros(2)
        shown = display_space(markers, np.nan_to_num(centre), self.mirrored)
        return CalibrationView(self._silhouette, _frozen(shown),
                               tuple(bool(v) for v in latest.visible))

    def _results(self, result: Any, session: Any) -> ResultsView:
        curves = result.curves
        limbs = tuple((limb.marker, float(limb.score)) for limb in result.limbs)
        advice = next((item for item in result.advice if item.limb in MARKERS), None)
        limb = advice.limb if advice is not None else (limbs[0][0] if limbs else None)
        if limb is None or not len(curves.t_s):
            empty = _frozen(np.empty(0))
            return ResultsView(None, empty, empty, empty, None, limbs)
        column = MARKERS.index(limb)
        player = np.where(curves.seen[:, column], curves.player[:, column, 1], np.nan)
        marked = None
        if advice is not None:
            labelled = [(start, end) for name, start, end in session.chart.labels
                        if name == advice.label]
            marked = labelled[0] if labelled else (advice.time_s - 1.5, advice.time_s + 1.5)
        return ResultsView(limb, _frozen(curves.t_s), _frozen(curves.reference[:, column, 1]),
                           _frozen(player), marked, limbs)

