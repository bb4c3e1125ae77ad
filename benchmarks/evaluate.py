"""The final evaluation of a 3-minute song (a bundled song's dance over and over, cut to 180 s,
at 60 fps) for a player tracked at 120 Hz who follows 150 ms late with 5 mm of tracker noise, and
its time alignment beside exact dynamic time warping (dtaidistance) on the same curves.

Figures, for First Steps (two judged limbs) and Thunder Stomp (four):
``evaluation_3min_60fps.<song>``: the whole final evaluation (curve fitting, score, advice; the
flashes come from the live judge), s — the goal is ≤ 0.1 s; ``score.<song>.close_follower``:
the score it gives, out of 100 (%);
``chart_3min_60fps`` and ``judge_take_3min_120hz``: building the chart once and judging every
key posture of the take in batch, s. For First Steps: ``alignment_3min.ours`` and
``alignment_3min.dtw_exact``: the time alignment of the judged limbs alone, ours (extreme
matching and warping) and exact DTW of each limb's 3-D curve, s, and ``dtw_vs_ours_time``
their ratio, x;
``warp_agreement_with_dtw``: the mean distance between the two warps, ms, and
``warp_within_50ms_of_dtw``, %; ``warp_error_vs_truth.ours`` and ``.dtw_exact``: each warp's mean
distance from the true 150 ms, ms.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from benchmarks.common import Figure, best_time_s
from benchmarks.retarget import three_minutes
from clonemotion.evaluate import build_chart, evaluate_performance, judge_take
from clonemotion.evaluate.curvefit import fill_unseen, fit_limb, lowpass
from clonemotion.kinematics.markers import MARKERS
from clonemotion.tracking.synthetic import perform

DELAY_S = 0.15
TRACKER_HZ = 120.0


def _evaluate(song: str) -> tuple[list[Figure], tuple]:
    reference = three_minutes(song)
    chart_s = best_time_s(lambda: build_chart(reference), repeats=3)
    chart = build_chart(reference)
    t_s = np.arange(0.0, reference.duration_s, 1.0 / TRACKER_HZ)
    markers, visible = perform(reference, t_s, delay_s=DELAY_S, noise_m=0.005, seed=1)
    judge_s = best_time_s(lambda: judge_take(chart, t_s, markers, visible), 3)
    flashes = judge_take(chart, t_s, markers, visible)
    evaluate_s = best_time_s(lambda: evaluate_performance(
        chart, t_s, markers, visible, flashes=flashes), repeats=5)
    result = evaluate_performance(chart, t_s, markers, visible, flashes=flashes)
    name = song.replace("-", "_")
    return [
        Figure(f"evaluation_3min_60fps.{name}", evaluate_s, "s"),
        Figure(f"score.{name}.close_follower", result.score, "%"),
        Figure(f"chart_3min_60fps.{name}", chart_s, "s"),
        Figure(f"judge_take_3min_120hz.{name}", judge_s, "s"),
    ], (reference, result)


def run(corpus: Path) -> list[Figure]:
    from dtaidistance import dtw_ndim

    figures, _ = _evaluate("thunder-stomp")
    first, (reference, result) = _evaluate("first-steps")
    figures = first + figures
    curves = result.curves
    grid_t = curves.t_s - curves.t_s[0]
    limbs = [MARKERS.index(limb.marker) for limb in result.limbs]
    players = {m: lowpass(fill_unseen(grid_t, curves.player[:, m], curves.seen[:, m]),
                          reference.fps) for m in limbs}

    def ours() -> None:
        for m in limbs:
            fit_limb(grid_t, curves.reference[:, m], players[m], curves.seen[:, m],
                     reference.fps, 0.6)

    ours_s = best_time_s(ours, repeats=3)
    dtw_warps = {}
    start = time.perf_counter()
    for m in limbs:
        path = np.array(dtw_ndim.warping_path(
            np.ascontiguousarray(curves.reference[:, m]), np.ascontiguousarray(players[m]),
            use_c=True))
        # The player's frame matched to each reference frame (the mean where DTW repeats one).
        sums = np.bincount(path[:, 0], weights=path[:, 1], minlength=len(grid_t))
        counts = np.bincount(path[:, 0], minlength=len(grid_t))
        dtw_warps[m] = sums / np.maximum(counts, 1) / reference.fps
    dtw_s = time.perf_counter() - start

    # Compare where both methods had something to align: away from the take's two ends.
    inner = slice(int(2 * reference.fps), len(grid_t) - int(2 * reference.fps))
    ours_warp = {m: curves.warp_s[:, m] - curves.t_s[0] for m in limbs}
    gaps = np.concatenate([np.abs(ours_warp[m] - dtw_warps[m])[inner] for m in limbs])
    truth = grid_t[inner] + DELAY_S
    ours_error = np.mean([np.abs(ours_warp[m][inner] - truth).mean() for m in limbs])
    dtw_error = np.mean([np.abs(dtw_warps[m][inner] - truth).mean() for m in limbs])
    return figures + [
        Figure("alignment_3min.ours", ours_s, "s"),
        Figure("alignment_3min.dtw_exact", dtw_s, "s"),
        Figure("dtw_vs_ours_time.alignment_3min", dtw_s / ours_s, "x"),
        Figure("warp_agreement_with_dtw.first_steps", 1e3 * gaps.mean(), "ms"),
        Figure("warp_within_50ms_of_dtw.first_steps", 100.0 * np.mean(gaps <= 0.05), "%"),
        Figure("warp_error_vs_truth.ours", 1e3 * ours_error, "ms"),
        Figure("warp_error_vs_truth.dtw_exact", 1e3 * dtw_error, "ms"),
    ]
