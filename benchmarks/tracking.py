"""Tracker data on the real OptiTrack tennis serve (corpus ``c3d/``): labeling and gap filling.

The labeling trial is the one the tests use (:func:`clonemotion.tracking.synthetic.
labeling_trial`): the five markers (head = mean of LFHD RFHD LBHD RBHD, hands LFIN RFIN, feet
LANK RANK), 3 mm noise, 10 % random dropouts, shuffled every frame, 2 ghost points a frame near
the body; the labeler is seeded with the first frame (the calibration pose). Accuracy counts
every (frame, visible marker) and every ghost given to a hidden marker
(:func:`clonemotion.tracking.labeling.labeling_accuracy`).

Figures:

- ``labeling_per_frame_median.tennis_5markers_2ghosts`` and ``..._p99`` (µs): one
  ``Labeler.label`` call, MarkerFrame included — the goal is ≤ 100 µs median;
- ``labeling_accuracy.tennis_3mm_10pct_2ghosts`` (%, seed 0, the goal ≥ 99.9 %), with the mean
  and the worst of seeds 0-9, and the peer ``labeling_accuracy_plain_hungarian_030m`` (Hungarian
  on constant-velocity predictions with a 0.30 m gate; NOTES measured 74 % with its own ghosts)
  on the seed-0 trial;
- ``labeling_accuracy.<dance>_3mm_10pct_2ghosts`` (%, seed 0): the same trial on the five
  markers (joints) of the corpus's BVH dances — the Charleston, the chicken dance (claps), the
  Macarena (crossed arms) and the Bandai Namco dance (30 fps) — where no goal is set;
- ``gapfill_mean_error.tennis_rsho_gaps`` (mm, the 10 real RSHO gaps of
  ``kinematics_tennis_serve_nan.c3d`` against the complete take; the goal ≤ 20 mm), the peer
  ``gapfill_mean_error_cubic_spline`` and the time to fill the take (ms).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.optimize import linear_sum_assignment

from benchmarks.common import Figure, best_time_s
from clonemotion.tracking.c3d import read_c3d_points, read_marker_c3d
from clonemotion.tracking.gapfill import fill_gaps
from clonemotion.tracking.labeling import Labeler, labeling_accuracy
from clonemotion.tracking.synthetic import Scrambled, labeling_trial

TENNIS_MAP = ("head=LFHD+RFHD+LBHD+RBHD,left_hand=LFIN,right_hand=RFIN,left_foot=LANK,"
              "right_foot=RANK")
SEEDS = range(10)
DANCES = {"cmu_93_03.bvh": "charleston", "cmu_143_34.bvh": "chicken_dance",
          "cmu_143_35.bvh": "macarena", "bandai_dance-short_normal_001.bvh": "bandai_dance"}


def label_all(rate_hz: float, seed_pose: np.ndarray, trial: Scrambled
              ) -> tuple[np.ndarray, np.ndarray]:
    """Assignments ``(F, 5)`` and the time of each ``label`` call (s)."""
    labeler = Labeler(rate_hz, seed=seed_pose)
    assignments = np.empty((len(trial.clouds), 5), dtype=np.intp)
    times = np.empty(len(trial.clouds))
    clock = time.perf_counter
    for k, cloud in enumerate(trial.clouds):
        start = clock()
        labeler.label(cloud)
        times[k] = clock() - start
        assignments[k] = labeler.assignment
    return assignments, times


def plain_assignment(rate_hz: float, seed_pose: np.ndarray, trial: Scrambled,
                     gate_m: float = 0.30) -> np.ndarray:
    """The peer: Hungarian on constant-velocity predictions, one fixed gate, no ghost
    rejection or re-acquisition. A marker without a point stays where it was last seen, and its
    velocity counts only from two samples in a row."""
    position = np.array(seed_pose, dtype=float)
    velocity = np.zeros_like(position)
    seen = np.ones(5, dtype=bool)
    dt = 1.0 / rate_hz
    miss = np.where(np.eye(5, dtype=bool), gate_m, 1e6)
    assignments = np.full((len(trial.clouds), 5), -1, dtype=np.intp)
    for k, cloud in enumerate(trial.clouds):
        predicted = position + velocity * dt
        points = cloud.points_m
        distance = np.linalg.norm(predicted[:, None] - points[None], axis=2)
        cost = np.where(distance < gate_m, distance, 1e6)
        rows, columns = linear_sum_assignment(np.hstack([cost, miss]))
        hit = np.zeros(5, dtype=bool)
        hit[rows[columns < len(points)]] = True
        chosen = columns[rows.argsort()]
        assignments[k, hit] = chosen[hit]
        new = position.copy()
        new[hit] = points[chosen[hit]]
        both = hit & seen
        velocity = np.where(both[:, None], (new - position) / dt, 0.0)
        position, seen = new, hit
    return assignments


def dance_accuracies(corpus: Path) -> list[Figure]:
    """Labeling on the real dances of the corpus (BVH joints as markers)."""
    from clonemotion.kinematics.markers import markers_from_positions
    from clonemotion.motion import map_to_game, read_bvh

    figures = []
    for name, what in DANCES.items():
        path = corpus / "bvh" / name
        if not path.is_file():
            continue
        motion = map_to_game(read_bvh(path, drop_first_frame=name.startswith("cmu")).motion
                             ).motion
        positions = markers_from_positions(motion.skeleton, motion.positions_m)
        t_s = np.arange(len(positions)) / motion.fps
        trial = labeling_trial(t_s, positions, seed=0)
        assignments, _ = label_all(motion.fps, positions[0], trial)
        figures.append(Figure(f"labeling_accuracy.{what}_3mm_10pct_2ghosts",
                              labeling_accuracy(assignments, trial.truth)[0] * 100, "%"))
    return figures


def run(corpus: Path) -> list[Figure]:
    folder = corpus / "c3d"
    complete = folder / "kinematics_tennis_serve.c3d"
    holed = folder / "kinematics_tennis_serve_nan.c3d"
    if not (complete.is_file() and holed.is_file()):
        return []
    take = read_marker_c3d(complete, TENNIS_MAP)
    seed_pose = take.positions_m[0]
    accuracies, times = [], []
    for seed in SEEDS:
        trial = labeling_trial(take.t_s, take.positions_m, seed=seed)
        assignments, seconds = label_all(take.rate_hz, seed_pose, trial)
        accuracies.append(labeling_accuracy(assignments, trial.truth)[0])
        times.append(seconds)
        if seed == SEEDS[0]:
            plain = labeling_accuracy(plain_assignment(take.rate_hz, seed_pose, trial),
                                      trial.truth)[0]
    per_frame_us = np.concatenate(times) * 1e6

    labels, truth, _ = read_c3d_points(complete)
    _, gappy, rate_hz = read_c3d_points(holed)
    t_s = np.arange(len(gappy)) / rate_hz
    missing = ~np.isfinite(gappy).all(axis=2)
    filled = fill_gaps(t_s, gappy)
    fill_s = best_time_s(lambda: fill_gaps(t_s, gappy), repeats=3)
    spline = gappy.copy()
    for marker in np.flatnonzero(missing.any(axis=0)):
        known = ~missing[:, marker]
        spline[~known, marker] = CubicSpline(t_s[known], gappy[known, marker])(t_s[~known])

    def error_mm(estimate: np.ndarray) -> float:
        return float(np.linalg.norm(estimate[missing] - truth[missing], axis=1).mean() * 1000)

    return [
        Figure("labeling_per_frame_median.tennis_5markers_2ghosts",
               float(np.median(per_frame_us)), "us"),
        Figure("labeling_per_frame_p99.tennis_5markers_2ghosts",
               float(np.percentile(per_frame_us, 99)), "us"),
        Figure("labeling_accuracy.tennis_3mm_10pct_2ghosts", accuracies[0] * 100, "%"),
        Figure("labeling_accuracy_mean_seeds0-9.tennis_3mm_10pct_2ghosts",
               float(np.mean(accuracies)) * 100, "%"),
        Figure("labeling_accuracy_worst_seeds0-9.tennis_3mm_10pct_2ghosts",
               float(np.min(accuracies)) * 100, "%"),
        Figure("labeling_accuracy_plain_hungarian_030m.tennis_3mm_10pct_2ghosts",
               plain * 100, "%"),
        *dance_accuracies(corpus),
        Figure("gapfill_mean_error.tennis_rsho_gaps", error_mm(filled), "mm"),
        Figure("gapfill_mean_error_cubic_spline.tennis_rsho_gaps", error_mm(spline), "mm"),
        Figure("gapfill_time.tennis_39markers_1092frames", fill_s * 1000, "ms"),
    ]
