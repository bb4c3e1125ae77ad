"""The final score, the grade and the advice (section 5.3), from the curve fits.

For each important limb (the chart's important markers):

- the **timing award** falls as the mean horizontal shift per judged reference extreme grows,
  ``100 * s / (s + H)``: ``H`` sums the absolute shifts of matched extremes and counts each
  unmatched one as a whole match window (a player who makes no such move is not on time) —
  but only where the player was seen all around it (at the edge of a practice stretch or an
  occlusion their matching turn may lie outside what was seen);
- the **posture award** falls as the vertical moves per second of seen dance grow,
  ``100 * v / (v + V)``;
- the limb's score is ``w * timing + (1 - w) * posture``; the final score is the mean of the
  limbs' scores weighted by how long each was seen.

The paper leaves the scales and the weight to experiment. The defaults were chosen on the bundled
songs with constructed players (``tests/test_evaluate_score.py`` holds the experiment as tests): a
close follower (50 ms late, 5 mm of tracker noise) scores about 95, a player 0.3 s late with a good
shape still about 85, a limb at half its amplitude costs that limb a third of its score, and a
different dance scores below 40. Timing weighs less than posture (0.3): the paper does not wish to
penalise a trainee excessively for timing.

**Advice** comes from the same numbers: a run of matched extremes shifted beyond a reaction time
is timing advice ("late" or "early"); a cluster of vertical moves is posture advice, "too little"
when the player's curve stays nearer the reference's local mean than the reference does, "too
much" when it goes beyond. Each item says how many points fixing it would give (the score
recomputed without it); the three worth most are given, named by the song's labels where the song
names that time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields

import numpy as np

from clonemotion.errors import ConfigError, EvaluationError
from clonemotion.evaluate.bodyframe import body_origins_m, to_body_frame
from clonemotion.evaluate.chart import Chart
from clonemotion.evaluate.curvefit import LimbFit, fill_unseen, fit_limb, lowpass
from clonemotion.evaluate.judge import Flash, judge_take, moment_score
from clonemotion.kinematics.markers import MARKERS

LIMB_WORDS: dict[str, str] = {
    "head": "head", "left_hand": "left arm", "right_hand": "right arm",
    "left_foot": "left leg", "right_foot": "right leg"}
GRADES: tuple[tuple[float, str], ...] = (
    (95.0, "S"), (85.0, "A"), (70.0, "B"), (55.0, "C"), (40.0, "D"), (0.0, "E"))
# Samples of the player further apart than this are not bridged: the marker was not seen.
MAX_BRIDGE_S = 0.15
# Timing advice needs a run of this many shifted extremes, gaps between them at most RUN_GAP_S.
RUN_MIN = 2
RUN_GAP_S = 2.0
SECTION_S = 8.0
# A fault found in at least this share of a limb's sections is one advice for the song.
GENERAL_SHARE = 0.5
MIN_GAIN = 0.5


@dataclass(frozen=True)
class EvaluationSettings:
    """The evaluation's knobs; ``config.toml`` ``[evaluation]`` sets them."""

    judge_window_s: float = 0.2
    match_window_s: float = 0.6
    reaction_s: float = 0.2
    timing_scale_s: float = 1.0
    posture_scale: float = 0.06
    timing_weight: float = 0.3
    max_advice: int = 3

    @classmethod
    def from_config(cls, config) -> EvaluationSettings:
        """The settings of ``config.toml``'s ``[evaluation]`` (:mod:`clonemotion.config`)."""
        return cls(**{item.name: config[f"evaluation.{item.name}"] for item in fields(cls)})

    def __post_init__(self) -> None:
        positive = ("judge_window_s", "match_window_s", "reaction_s", "timing_scale_s",
                    "posture_scale")
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigError(f"evaluation.{name} must be a positive number, got {value!r}")
        if not 0.0 <= self.timing_weight <= 1.0:
            raise ConfigError(f"evaluation.timing_weight must be between 0 and 1, got "
                              f"{self.timing_weight!r}")
        if not (isinstance(self.max_advice, int) and 0 <= self.max_advice <= 10):
            raise ConfigError(f"evaluation.max_advice must be a whole number from 0 to 10, got "
                              f"{self.max_advice!r}")


@dataclass(frozen=True)
class LimbScore:
    """One limb's part of the score; ``weight`` is its share of the final score."""

    marker: str
    timing: float
    posture: float
    score: float
    weight: float
    mean_shift_s: float
    extremes: int
    matched: int


@dataclass(frozen=True)
class Advice:
    """One piece of advice. ``direction``: "late", "early", "too little" or "too much";
    ``magnitude`` is seconds for timing and metres for posture; ``gain`` is score points."""

    kind: str
    limb: str
    time_s: float
    direction: str
    magnitude: float
    text: str
    gain: float
    label: str | None = None


@dataclass(frozen=True)
class Curves:
    """What the results screen draws: ``(F, 5, 3)`` normalised body-frame curves at ``t_s``,
    the player's as measured, aligned (horizontal shift) and fitted (vertical shift too);
    ``warp_s`` ``(F, 5)`` the player's time aligned with each reference time (NaN for a limb
    not scored); ``matches_s`` and ``peaks_s`` per scored limb, in music time."""

    t_s: np.ndarray
    reference: np.ndarray
    player: np.ndarray
    aligned: np.ndarray
    fitted: np.ndarray
    seen: np.ndarray
    warp_s: np.ndarray
    matches_s: dict[str, np.ndarray] = field(default_factory=dict)
    peaks_s: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass(frozen=True)
class Result:
    score: float
    moment_score: float
    grade: str
    limbs: tuple[LimbScore, ...]
    flashes: tuple[Flash, ...]
    advice: tuple[Advice, ...]
    curves: Curves

    def summary(self) -> dict:
        """Everything but the curves, as plain numbers and strings (for JSON and records)."""
        return {
            "score": round(self.score, 3),
            "moment_score": round(self.moment_score, 3),
            "grade": self.grade,
            "limbs": [{"limb": limb.marker, "score": round(limb.score, 3),
                       "timing": round(limb.timing, 3), "posture": round(limb.posture, 3),
                       "mean_shift_s": round(limb.mean_shift_s, 4), "weight": round(limb.weight, 4)}
                      for limb in self.limbs],
            "flashes": [{"time_s": round(flash.t_s, 4), "joint": flash.joint,
                         "tier": flash.tier.title.lower(), "text": flash.text}
                        for flash in self.flashes],
            "advice": [{"kind": item.kind, "limb": item.limb, "time_s": round(item.time_s, 3),
                        "direction": item.direction, "magnitude": round(item.magnitude, 4),
                        "text": item.text, "gain": round(item.gain, 3), "label": item.label}
                       for item in self.advice],
        }


def grade_of(score: float) -> str:
    return next(grade for limit, grade in GRADES if score >= limit)


def clock(t_s: float) -> str:
    """Music time as a player reads it: ``0:42``, ``1:10``."""
    seconds = max(0, int(round(t_s)))
    return f"{seconds // 60}:{seconds % 60:02d}"


def sample_player(grid_t_s: np.ndarray, t_s: np.ndarray, body_m: np.ndarray,
                  visible: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The player's body-frame markers ``(F, 5, 3)`` at the grid times, and where they were
    seen ``(F, 5)``: between two seen samples at most ``MAX_BRIDGE_S`` apart."""
    values = np.full((len(grid_t_s), len(MARKERS), 3), np.nan)
    seen = np.zeros((len(grid_t_s), len(MARKERS)), dtype=bool)
    for marker in range(len(MARKERS)):
        times = t_s[visible[:, marker]]
        if len(times) < 2:
            continue
        after = np.clip(np.searchsorted(times, grid_t_s), 1, len(times) - 1)
        bridged = times[after] - times[after - 1] <= MAX_BRIDGE_S
        inside = (grid_t_s >= times[0]) & (grid_t_s <= times[-1])
        seen[:, marker] = bridged & inside
        points = body_m[visible[:, marker], marker]
        for axis in range(3):
            values[:, marker, axis] = np.interp(grid_t_s, times, points[:, axis])
    values[~seen] = np.nan
    return values, seen


@dataclass
class _Limb:
    marker: str
    fit: LimbFit
    seen_s: float
    fps: float

    def timing_sum(self, settings: EvaluationSettings, excused: np.ndarray | None = None) -> float:
        shifts = np.abs(self.fit.shifts_s)
        if excused is not None:
            shifts = np.where(excused, 0.0, shifts)
        return float(shifts.sum() + self.fit.unmatched * settings.match_window_s)

    def awards(self, settings: EvaluationSettings, excused_shifts: np.ndarray | None = None,
               excused_peaks: np.ndarray | None = None) -> tuple[float, float, float]:
        judged = len(self.fit.matches_s) + self.fit.unmatched
        mean_shift = self.timing_sum(settings, excused_shifts) / judged if judged else 0.0
        moves = np.abs(self.fit.differences).sum(axis=1)
        if excused_peaks is not None:
            moves = np.where(excused_peaks, 0.0, moves)
        per_second = float(moves.sum()) / self.seen_s
        timing = 100.0 * settings.timing_scale_s / (settings.timing_scale_s + mean_shift)
        posture = 100.0 * settings.posture_scale / (settings.posture_scale + per_second)
        return timing, posture, mean_shift


Excuses = dict[int, tuple[np.ndarray | None, np.ndarray | None]]


def _total(limbs: list[_Limb], settings: EvaluationSettings, excuses: Excuses | None = None
           ) -> float:
    """The final score; ``excuses`` maps a limb to the shifts and peaks to leave out of it."""
    excuses = excuses or {}
    weights = np.array([limb.seen_s for limb in limbs])
    scores = []
    for index, limb in enumerate(limbs):
        timing, posture, _ = limb.awards(settings, *excuses.get(index, (None, None)))
        scores.append(settings.timing_weight * timing + (1 - settings.timing_weight) * posture)
    return float(np.dot(weights, scores) / weights.sum())


def _runs(times: np.ndarray, keys: np.ndarray, gap_s: float) -> list[np.ndarray]:
    """Indices of runs of consecutive items with the same key and gaps at most ``gap_s``."""
    runs: list[list[int]] = []
    for index in range(len(times)):
        if runs and keys[runs[-1][-1]] == keys[index] \
                and times[index] - times[runs[-1][-1]] <= gap_s:
            runs[-1].append(index)
        else:
            runs.append([index])
    return [np.array(run) for run in runs]


def sections(start_s: float, end_s: float, labels: Sequence[tuple[str, float, float]]
             ) -> list[tuple[float, float, str | None]]:
    """The song cut into the stretches advice speaks of: its labelled ranges, and the time
    between them in near-equal pieces of at most ``SECTION_S``."""
    cuts: list[tuple[float, float, str | None]] = []
    cursor = start_s
    for name, label_start, label_end in sorted(labels, key=lambda label: label[1]):
        label_start, label_end = max(label_start, cursor), min(label_end, end_s)
        if label_end <= label_start:
            continue
        cuts += _pieces(cursor, label_start)
        cuts.append((label_start, label_end, name))
        cursor = label_end
    return cuts + _pieces(cursor, end_s)


def _pieces(start_s: float, end_s: float) -> list[tuple[float, float, str | None]]:
    if end_s <= start_s:
        return []
    count = int(np.ceil((end_s - start_s) / SECTION_S))
    edges = np.linspace(start_s, end_s, count + 1)
    return [(float(a), float(b), None) for a, b in zip(edges[:-1], edges[1:])]


@dataclass
class _Finding:
    kind: str
    direction: str
    section: int
    limb: int
    shifts: np.ndarray | None
    peaks: np.ndarray | None
    time_s: float
    size: float
    magnitude: float


def _findings(limbs: list[_Limb], reference: np.ndarray, t_s: np.ndarray,
              starts: np.ndarray, settings: EvaluationSettings) -> list[_Finding]:
    """Every late or early run and every section of posture moves, limb by limb."""
    found: list[_Finding] = []
    for index, limb in enumerate(limbs):
        shifts = limb.fit.shifts_s
        ref_times = limb.fit.matches_s[:, 0]
        beyond = np.flatnonzero(np.abs(shifts) > settings.reaction_s)
        for run in _runs(ref_times[beyond], np.sign(shifts[beyond]), RUN_GAP_S):
            if len(run) < RUN_MIN:
                continue
            chosen = beyond[run]
            excused = np.zeros(len(shifts), dtype=bool)
            excused[chosen] = True
            time_s = float(t_s[0] + ref_times[chosen[0]])
            section = int(np.searchsorted(starts, time_s, side="right")) - 1
            size = float(np.abs(shifts[chosen]).mean())
            found.append(_Finding("timing", "late" if shifts[chosen[0]] > 0 else "early",
                                  section, index, excused, None, time_s, size, size))
        peaks = limb.fit.peaks_s
        if not len(peaks):
            continue
        marker = MARKERS.index(limb.marker)
        frames = np.clip(np.round(peaks * limb.fps).astype(int), 0, len(t_s) - 1)
        axes = limb.fit.peak_axes
        # Moving "too little" is staying nearer the limb's usual place than the dance goes.
        usual = reference[:, marker].mean(axis=0)[axes]
        too_little = np.abs(limb.fit.aligned[frames, axes] - usual) \
            < np.abs(reference[frames, marker, axes] - usual)
        moves = np.abs(limb.fit.differences).sum(axis=1)
        peak_sections = np.searchsorted(starts, t_s[0] + peaks, side="right") - 1
        for section in np.unique(peak_sections):
            chosen = peak_sections == section
            little = moves[chosen & too_little].sum() >= moves[chosen].sum() / 2
            strongest = np.flatnonzero(chosen)[int(np.argmax(moves[chosen]))]
            found.append(_Finding("posture", "too little" if little else "too much",
                                  int(section), index, None, chosen,
                                  float(t_s[0] + peaks[strongest]), float(moves[chosen].sum()),
                                  float(moves[chosen].mean())))
    return found


def _advice(limbs: list[_Limb], reference: np.ndarray, t_s: np.ndarray, chart: Chart,
            stature_m: float, settings: EvaluationSettings, base: float) -> list[Advice]:
    """The advice worth most points: findings of the same kind, direction and section are one
    item for all the limbs they concern ("your arms move too little")."""
    cuts = sections(float(t_s[0]), float(t_s[-1]) + 1e-9, chart.labels)
    starts = np.array([cut[0] for cut in cuts])
    findings = _findings(limbs, reference, t_s, starts, settings)
    for index, limb in enumerate(limbs):
        seen_sections = len(np.unique(np.searchsorted(starts, t_s[limb.fit.seen], "right")))
        for direction in ("too little", "too much"):
            same = [finding for finding in findings if finding.limb == index
                    and finding.kind == "posture" and finding.direction == direction]
            if len(same) >= max(3, GENERAL_SHARE * seen_sections):
                for finding in same:
                    finding.section = -1
    groups: dict[tuple[str, str, int], list[_Finding]] = {}
    for finding in findings:
        groups.setdefault((finding.kind, finding.direction, finding.section), []).append(finding)
    items: list[Advice] = []
    for (kind, direction, section), findings in groups.items():
        excuses: Excuses = {}
        for finding in findings:
            shifts, peaks = excuses.get(finding.limb, (None, None))
            if finding.shifts is not None:
                shifts = finding.shifts if shifts is None else shifts | finding.shifts
            if finding.peaks is not None:
                peaks = finding.peaks if peaks is None else peaks | finding.peaks
            excuses[finding.limb] = (shifts, peaks)
        gain = _total(limbs, settings, excuses) - base
        main = max(findings, key=lambda finding: finding.size)
        names = {limbs[finding.limb].marker for finding in findings}
        who = _limbs_word(names)
        label = cuts[section][2] if section >= 0 else None
        if kind == "timing":
            time_s = min(finding.time_s for finding in findings)
            text = (f"You start the {label} too {direction} at {clock(time_s)}" if label
                    else f"You move your {who} too {direction} at {clock(time_s)}")
            magnitude = float(np.mean([finding.size for finding in findings]))
        else:
            time_s = main.time_s
            if section < 0:
                where = f"all through the song (most around {clock(time_s)})"
            elif label:
                where = f"in the {label} ({clock(time_s)})"
            else:
                where = f"around {clock(time_s)}"
            verb = "move" if len(names) > 1 else "moves"
            text = f"Your {who} {verb} {direction} {where}"
            magnitude = float(np.mean([finding.magnitude for finding in findings]) * stature_m)
        items.append(Advice(kind, limbs[main.limb].marker, time_s, direction, magnitude, text,
                            gain, label))
    items = [item for item in items if item.gain >= MIN_GAIN]
    items.sort(key=lambda item: -item.gain)
    return items[:settings.max_advice]


def _limbs_word(markers: set[str]) -> str:
    """"right arm", "arms", "arms and left leg", "head, arms and legs"."""
    words = []
    for part, left, right in (("arm", "left_hand", "right_hand"), ("leg", "left_foot",
                                                                    "right_foot")):
        if {left, right} <= markers:
            words.append(f"{part}s")
        else:
            words += [LIMB_WORDS[name] for name in (left, right) if name in markers]
    if "head" in markers:
        words.insert(0, "head")
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " and " + words[-1]


def evaluate_performance(chart: Chart, t_s: np.ndarray, markers_m: np.ndarray,
                         visible: np.ndarray, *, flashes: Sequence[Flash] | None = None,
                         settings: EvaluationSettings | None = None) -> Result:
    """The whole evaluation of a take: the player's markers ``(F, 5, 3)`` seen as ``visible``
    ``(F, 5)`` at music times ``t_s`` ``(F,)``, against the chart of the retargeted reference.
    ``flashes`` are those the live judge gave (judged again when None)."""
    settings = settings or EvaluationSettings()
    t_s = np.asarray(t_s, float)
    markers_m = np.asarray(markers_m, float)
    if t_s.ndim != 1 or markers_m.shape != (len(t_s), len(MARKERS), 3) \
            or np.shape(visible) != (len(t_s), len(MARKERS)):
        raise EvaluationError(f"a take is times (F,), markers (F, 5, 3) and visibility (F, 5); "
                              f"got {t_s.shape}, {markers_m.shape}, {np.shape(visible)}")
    visible = np.asarray(visible, bool) & np.isfinite(markers_m).all(axis=-1)
    if len(t_s) > 1 and not (np.diff(t_s) > 0).all():
        raise EvaluationError("the take's times must increase from frame to frame")
    if flashes is None:
        flashes = judge_take(chart, t_s, markers_m, visible, settings.judge_window_s)

    stature_m = chart.stature_m
    reference = chart.reference
    grid_t = reference.t_s
    player_body = to_body_frame(markers_m, body_origins_m(markers_m, visible)) / stature_m
    player, seen = sample_player(grid_t, t_s, player_body, visible)
    fps = reference.fps
    relative_t = grid_t - grid_t[0]
    reference_curves = reference.curves
    aligned = np.full_like(player, np.nan)
    fitted = np.full_like(player, np.nan)
    seen_aligned = np.zeros_like(seen)
    warp = np.full(seen.shape, np.nan)
    limbs: list[_Limb] = []
    for name in chart.important:
        marker = MARKERS.index(name)
        if seen[:, marker].sum() < fps:
            continue  # under a second seen: no evidence either way
        curve = lowpass(fill_unseen(relative_t, player[:, marker], seen[:, marker]), fps)
        fit = fit_limb(relative_t, reference_curves[:, marker], curve, seen[:, marker], fps,
                       settings.match_window_s, reference.extremes[marker])
        aligned[:, marker] = np.where(fit.seen[:, None], fit.aligned, np.nan)
        fitted[:, marker] = np.where(fit.seen[:, None], fit.fitted, np.nan)
        seen_aligned[:, marker] = fit.seen
        warp[:, marker] = fit.warp_s + grid_t[0]
        limbs.append(_Limb(name, fit, seen[:, marker].sum() / fps, fps))
    if not limbs:
        raise EvaluationError("the tracker saw none of the judged markers long enough to score "
                              "the dance: check that the markers are on and the tracker sees "
                              "the play area")

    score = _total(limbs, settings)
    limb_scores = []
    total_seen = sum(limb.seen_s for limb in limbs)
    for limb in limbs:
        timing, posture, mean_shift = limb.awards(settings)
        limb_scores.append(LimbScore(
            limb.marker, timing, posture,
            settings.timing_weight * timing + (1 - settings.timing_weight) * posture,
            limb.seen_s / total_seen, mean_shift, len(limb.fit.reference_extremes_s),
            len(limb.fit.matches_s)))
    advice = _advice(limbs, reference_curves, grid_t, chart, stature_m, settings, score)
    curves = Curves(grid_t, reference_curves, player, aligned, fitted, seen_aligned, warp,
                    {limb.marker: limb.fit.matches_s + grid_t[0] for limb in limbs},
                    {limb.marker: limb.fit.peaks_s + grid_t[0] for limb in limbs})
    return Result(score, moment_score(list(flashes)), grade_of(score), tuple(limb_scores),
                  tuple(flashes), tuple(advice), curves)


__all__ = ["Advice", "Curves", "EvaluationSettings", "LimbScore", "Result", "clock",
           "evaluate_performance", "grade_of"]
