"""Curve fitting of a player's motion curves to the reference's (section 5.2).

Curves are the markers' body-frame coordinates normalised by stature, ``(F, 5, 3)``, on the
reference's frame times; a limb is one marker and its three coordinates. Both curves are
low-passed first (``CUTOFF_HZ``): tracker noise must not make extremes.

**Horizontal shift** (5.2.1): the extremes of each coordinate curve (maxima and minima that stand
out by ``MIN_PROMINENCE``) of the reference are matched to the player's extremes of the same
coordinate and the same concavity within ``match_window_s``, none at all being no action
(Fig. 9b). Where several could match (Fig. 9c) the paper takes the closest; we take the one
whose neighbourhood fits the reference's best (the closest on a tie), because in a dance that
repeats every beat the closest extreme of a player half a beat late is the wrong beat's. Each
match's time is refined by that local fit too (an extreme on a held pose could be anywhere on
it). A match whose shift disagrees with its neighbours' is dropped, and the rest of a limb's
three coordinates are kept in time order (the longest increasing run of player times); the
player's curve is then time-warped piecewise linearly so that each matched extreme lands on the
reference's (Fig. 10).

**Vertical shift** (5.2.2): on the aligned curve, the local maxima of the absolute difference to
the reference above ``MIN_DIFFERENCE`` are moved onto the reference, and the frames around them
with them, by the multilevel B-spline (Fig. 11). The sizes of those moves measure how the player's
posture differs once timing is set aside.

Frames where the player's marker was not seen take part in neither: no extreme is looked for in
them and no difference is measured there.
"""

from __future__ import annotations

import functools
from bisect import bisect_left
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import median_filter
from scipy.optimize import linear_sum_assignment
from scipy.signal import butter, find_peaks, sosfiltfilt

from clonemotion.motion.mba import multilevel_bspline

CUTOFF_HZ = 3.0
MIN_PROMINENCE = 0.02
MIN_DIFFERENCE = 0.025
VERTICAL_SPACING_S = 0.25
REFINE_HALF_S = 0.4
REFINE_SEARCH_S = 0.15
OUTLIER_RUN = 9
OUTLIER_S = 0.12


@dataclass(frozen=True)
class LimbFit:
    """The fit of one limb. Times are seconds from the first frame of the curves.

    ``reference_extremes_s`` are the reference's extremes where the player was seen;
    ``matches_s`` ``(M, 2)`` pairs a reference extreme with the player's (shift = player - ref);
    ``unmatched`` counts the reference's extremes with no match where the player was seen
    all around them;
    ``warp_s`` ``(F,)`` is the player's time put at each reference time by the time warp;
    ``peaks_s`` and ``differences`` ``(P, 3)`` are the vertical-shift points and their moves.
    """

    reference_extremes_s: np.ndarray
    matches_s: np.ndarray
    unmatched: int
    warp_s: np.ndarray
    peaks_s: np.ndarray
    peak_axes: np.ndarray
    differences: np.ndarray
    aligned: np.ndarray
    fitted: np.ndarray
    seen: np.ndarray

    @property
    def shifts_s(self) -> np.ndarray:
        return self.matches_s[:, 1] - self.matches_s[:, 0]


def lowpass(curves: np.ndarray, fps: float, cutoff_hz: float = CUTOFF_HZ) -> np.ndarray:
    """Zero-phase low-pass along frames (axis 0); curves must be finite."""
    if cutoff_hz >= fps / 2 or len(curves) < 16:
        return curves.copy()
    return sosfiltfilt(_butterworth(float(cutoff_hz), float(fps)), curves, axis=0)


@functools.lru_cache(maxsize=16)
def _butterworth(cutoff_hz: float, fps: float) -> np.ndarray:
    """The second-order sections of the low-pass (designed once per rate and cut-off)."""
    return butter(2, cutoff_hz, fs=fps, output="sos")


def fill_unseen(t_s: np.ndarray, curves: np.ndarray, seen: np.ndarray) -> np.ndarray:
    """Curves ``(F, C)`` with unseen frames linearly bridged (for filtering only)."""
    filled = curves.copy()
    if seen.all() or not seen.any():
        return np.where(np.isfinite(filled), filled, 0.0)
    for column in range(curves.shape[1]):
        filled[~seen, column] = np.interp(t_s[~seen], t_s[seen], curves[seen, column])
    return filled


def extremes(curve: np.ndarray, seen: np.ndarray,
             prominence: float = MIN_PROMINENCE) -> tuple[np.ndarray, np.ndarray]:
    """Frames of a curve's seen extremes and their concavity (+1 maxima, -1 minima), in order."""
    maxima, _ = find_peaks(curve, prominence=prominence)
    minima, _ = find_peaks(-curve, prominence=prominence)
    frames = np.concatenate([maxima, minima])
    concavity = np.concatenate([np.ones(len(maxima)), -np.ones(len(minima))])
    keep = seen[frames]
    order = np.argsort(frames[keep], kind="stable")
    return frames[keep][order], concavity[keep][order]


@dataclass(frozen=True)
class ReferenceCurves:
    """The reference's side of every fit, computed once per chart: low-passed normalised
    body-frame curves ``(F, 5, 3)`` at music times ``t_s`` and each coordinate's extremes,
    ``extremes[marker][axis] = (frames, concavity)``."""

    t_s: np.ndarray
    curves: np.ndarray
    extremes: tuple[tuple[tuple[np.ndarray, np.ndarray], ...], ...]
    fps: float


def reference_curves(body_m: np.ndarray, fps: float, offset_s: float,
                     stature_m: float) -> ReferenceCurves:
    """The :class:`ReferenceCurves` of a reference's body-frame markers ``(F, 5, 3)``."""
    curves = lowpass((body_m / stature_m).reshape(len(body_m), -1), fps).reshape(body_m.shape)
    everywhere = np.ones(len(curves), dtype=bool)
    found = tuple(tuple(extremes(curves[:, marker, axis], everywhere) for axis in range(3))
                  for marker in range(curves.shape[1]))
    return ReferenceCurves(offset_s + np.arange(len(curves)) / fps, curves, found, fps)


def _increasing(pairs: np.ndarray) -> np.ndarray:
    """The matches that keep time in order: one per reference time (the smallest shift), then
    the longest run whose player times strictly rise with the reference times."""
    if len(pairs) < 2:
        return pairs
    pairs = pairs[np.lexsort((np.abs(pairs[:, 1] - pairs[:, 0]), pairs[:, 0]))]
    pairs = pairs[np.r_[True, np.diff(pairs[:, 0]) > 0]]
    tails: list[float] = []
    tail_index: list[int] = []
    previous = np.full(len(pairs), -1)
    for index, value in enumerate(pairs[:, 1]):
        position = bisect_left(tails, value)
        if position == len(tails):
            tails.append(value)
            tail_index.append(index)
        else:
            tails[position] = value
            tail_index[position] = index
        previous[index] = tail_index[position - 1] if position > 0 else -1
    chain = []
    index = tail_index[-1]
    while index >= 0:
        chain.append(index)
        index = previous[index]
    return pairs[chain[::-1]]


def _consistent(matches_s: np.ndarray) -> np.ndarray:
    """Which matches ``(M, 2)`` (in time order) have a shift that agrees with their
    neighbours' (the median of ``OUTLIER_RUN`` matches around each, within ``OUTLIER_S``). A
    player's lag drifts; it does not jump for one extreme and back: such a match paired two
    different moves."""
    if len(matches_s) < 3:
        return np.ones(len(matches_s), dtype=bool)
    shifts = matches_s[:, 1] - matches_s[:, 0]
    typical = median_filter(shifts, size=OUTLIER_RUN, mode="nearest")
    return np.abs(shifts - typical) <= OUTLIER_S


def warp_times(t_s: np.ndarray, matches_s: np.ndarray) -> np.ndarray:
    """The player's time for each reference time: piecewise linear through the matches,
    the first and last shifts held beyond them, the identity with no match."""
    if not len(matches_s):
        return t_s.copy()
    shifts = matches_s[:, 1] - matches_s[:, 0]
    return t_s + np.interp(t_s, matches_s[:, 0], shifts)


def _refine(reference: np.ndarray, player: np.ndarray, ref_frames: np.ndarray,
            player_frames: np.ndarray, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """The player's frame of each candidate pair of extremes, refined by the best local fit of
    the limb's curves ``(F, 3)``, and that fit's mean squared difference (inf: no fit).

    An extreme's own frame is ill-defined where the curve is nearly flat (a held pose): noise
    moves it anywhere on the plateau. The shift is therefore taken where the curve around the
    reference extreme (``REFINE_HALF_S`` either side, slopes included) fits the player's best,
    searched ``REFINE_SEARCH_S`` around the candidate, with a parabola for sub-frames. A best
    fit at the edge of the search means the two extremes were not the same move: no fit.
    """
    half = max(2, int(round(REFINE_HALF_S * fps)))
    search = max(1, int(round(REFINE_SEARCH_S * fps)))
    width = 2 * half + 1
    steps = 2 * search + 1
    # Curves extended by their end values, so every neighbourhood and lag is inside them.
    margin = width + steps + int(np.abs(player_frames - ref_frames).max(initial=0))
    ref_padded = np.pad(reference, ((margin, margin), (0, 0)), mode="edge")
    player_padded = np.pad(player, ((margin, margin), (0, 0)), mode="edge")
    ref_start = ref_frames - half + margin
    player_start = player_frames - half - search + margin
    ref_windows = ref_padded[ref_start[:, None] + np.arange(width)]              # (P, W, 3)
    segments = player_padded[player_start[:, None] + np.arange(width + steps - 1)]
    sliding = np.lib.stride_tricks.sliding_window_view(segments, width, axis=1)  # (P, L, 3, W)
    # Mean squared difference at each lag = (sum p^2 - 2 sum p r + sum r^2) / (3 W).
    cross = np.einsum("plcw,pwc->pl", sliding, ref_windows)
    squares = np.cumsum(np.pad((segments ** 2).sum(axis=2), ((0, 0), (1, 0))), axis=1)
    player_energy = squares[:, width:] - squares[:, :-width]
    ref_energy = (ref_windows ** 2).sum(axis=(1, 2))[:, None]
    costs = np.maximum(player_energy - 2 * cross + ref_energy, 0.0) / (3 * width)
    best = np.argmin(costs, axis=1)
    rows = np.arange(len(best))
    cost = costs[rows, best]
    inner = (best > 0) & (best < steps - 1)
    left = costs[rows, np.maximum(best - 1, 0)]
    right = costs[rows, np.minimum(best + 1, steps - 1)]
    curvature = left - 2 * cost + right
    with np.errstate(invalid="ignore", divide="ignore"):
        step = np.where(inner & (curvature > 0), 0.5 * (left - right) / curvature, 0.0)
    refined = player_frames + (best - search) + step
    return refined, np.where(inner, cost, np.inf)


def _candidates(ref_frames: np.ndarray, ref_c: np.ndarray, player_frames: np.ndarray,
                player_c: np.ndarray, window_frames: float) -> tuple[np.ndarray, np.ndarray]:
    """Indices of every (reference, player) pair of extremes of the same concavity within the
    window: the reference extreme's candidates."""
    gaps = np.abs(ref_frames[:, None] - player_frames[None, :])
    return np.nonzero((gaps <= window_frames) & (ref_c[:, None] == player_c[None, :]))


def _assign(ref_frames: np.ndarray, player_frames: np.ndarray, rows: np.ndarray,
            columns: np.ndarray, refined: np.ndarray, costs: np.ndarray) -> np.ndarray:
    """Pairs ``(M, 2)`` of reference frames and refined player frames of matched extremes.

    With several candidates (Fig. 9c) the one whose neighbourhood fits best wins; ties in fit
    (a flat stretch) go to the closer extreme, as the paper matches them; with none (Fig. 9b)
    there is no match. Each player extreme serves one reference extreme: an assignment over
    the fit costs.
    """
    fits = np.isfinite(costs)
    rows, columns, refined, costs = rows[fits], columns[fits], refined[fits], costs[fits]
    if not len(rows):
        return np.empty((0, 2))
    scale = max(float(costs.max()), 1e-12)
    gaps = np.abs(ref_frames[rows] - player_frames[columns])
    matrix = np.full((len(ref_frames), len(player_frames)), 10.0 * scale + 1.0)
    matrix[rows, columns] = costs + 1e-6 * scale * gaps
    chosen_rows, chosen_columns = linear_sum_assignment(matrix)
    values = np.full(matrix.shape, np.nan)
    values[rows, columns] = refined
    picked = values[chosen_rows, chosen_columns]
    real = np.isfinite(picked)  # an assignment of a non-candidate pair is no match
    return _in_order(np.stack([ref_frames[chosen_rows][real].astype(float), picked[real]],
                              axis=1)).reshape(-1, 2)


def _in_order(pairs: np.ndarray) -> np.ndarray:
    """Rows ``(M, C)`` sorted by their first, then their second column."""
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]


def fit_limb(t_s: np.ndarray, reference: np.ndarray, player: np.ndarray, seen: np.ndarray,
             fps: float, match_window_s: float,
             reference_extremes: Sequence[tuple[np.ndarray, np.ndarray]] | None = None
             ) -> LimbFit:
    """Fit one limb: ``reference`` and ``player`` ``(F, 3)`` low-passed curves, ``seen`` ``(F,)``;
    ``t_s`` are the frames' times, ``1 / fps`` apart. ``reference_extremes`` per coordinate, if
    known (:class:`ReferenceCurves`), saves finding them again."""
    ref_extremes, per_axis = [], []
    for axis in range(3):
        if reference_extremes is None:
            ref_frames, ref_c = extremes(reference[:, axis], seen)
        else:
            ref_frames, ref_c = reference_extremes[axis]
            keep = seen[ref_frames]
            ref_frames, ref_c = ref_frames[keep], ref_c[keep]
        player_frames, player_c = extremes(player[:, axis], seen, MIN_PROMINENCE / 2)
        ref_extremes.append(t_s[ref_frames])
        rows, columns = _candidates(ref_frames, ref_c, player_frames, player_c,
                                    match_window_s * fps)
        per_axis.append((ref_frames, player_frames, rows, columns))
    # One refinement for the candidates of all three coordinates: it fits the whole limb.
    starts = np.concatenate([frames[rows] for frames, _, rows, _ in per_axis])
    ends = np.concatenate([frames[columns] for _, frames, _, columns in per_axis])
    pairs, inverse = np.unique(np.stack([starts, ends], axis=1).reshape(-1, 2), axis=0,
                               return_inverse=True)
    refined, costs = _refine(reference, player, pairs[:, 0], pairs[:, 1], fps)
    refined, costs = refined[inverse.ravel()], costs[inverse.ravel()]
    matches, offset = [np.empty((0, 3))], 0
    for axis, (ref_frames, player_frames, rows, columns) in enumerate(per_axis):
        part = slice(offset, offset + len(rows))
        offset += len(rows)
        pairs = _assign(ref_frames, player_frames, rows, columns, refined[part], costs[part])
        matches.append(np.hstack([pairs, np.full((len(pairs), 1), axis)]))
    found = _in_order(np.concatenate(matches))
    found = found[_consistent(found[:, :2] / fps)]
    matches_s = t_s[0] + found[:, :2] / fps
    # An extreme with no match counts against the player only where they were seen all
    # around it: near the edge of what was seen (a practice stretch, an occlusion) their
    # matching turn may simply lie outside it.
    reach = int(round(match_window_s * fps))
    seen_run = np.concatenate([[0], np.cumsum(seen)])
    unmatched = 0
    for axis, (ref_frames, *_) in enumerate(per_axis):
        low, high = ref_frames - reach, ref_frames + reach + 1
        inside = (low >= 0) & (high <= len(seen))
        whole = np.zeros(len(ref_frames), dtype=bool)
        whole[inside] = (seen_run[high[inside]] - seen_run[low[inside]]) == 2 * reach + 1
        matched = np.isin(ref_frames, found[found[:, 2] == axis, 0])
        unmatched += int((whole & ~matched).sum())
    warped_t = warp_times(t_s, _increasing(matches_s))
    aligned = np.stack([np.interp(warped_t, t_s, player[:, axis]) for axis in range(3)], axis=1)
    aligned_seen = np.interp(warped_t, t_s, seen.astype(float)) > 0.999

    difference = np.where(aligned_seen[:, None], reference - aligned, 0.0)
    peak_frames, peak_axes = [], []
    distance = max(1, int(round(0.2 * fps)))
    for axis in range(3):
        peaks, _ = find_peaks(np.abs(difference[:, axis]), height=MIN_DIFFERENCE,
                              distance=distance)
        peak_frames.append(peaks)
        peak_axes.append(np.full(len(peaks), axis))
    frames = np.concatenate(peak_frames)
    axes = np.concatenate(peak_axes)
    moves = np.zeros((len(frames), 3))
    moves[np.arange(len(frames)), axes] = difference[frames, axes]
    fitted = aligned.copy()
    for axis in range(3):
        chosen = axes == axis
        if chosen.any():
            fitted[:, axis] += multilevel_bspline(
                t_s, t_s[frames[chosen]], difference[frames[chosen], axis],
                coarsest_spacing_s=VERTICAL_SPACING_S, max_levels=5, tolerance=1e-4)
    order = np.argsort(frames, kind="stable")
    return LimbFit(np.sort(np.concatenate(ref_extremes)), matches_s, unmatched, warped_t,
                   t_s[frames][order], axes[order], moves[order], aligned, fitted, aligned_seen)
