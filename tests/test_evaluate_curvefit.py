"""Curve fitting (paper section 5.2) on curves with known answers: the three cases of Fig. 9,
the time warp, the vertical shift, and the body-frame origin it all rests on."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from clonemotion.evaluate.bodyframe import OriginFollower, body_origins_m
from clonemotion.evaluate.curvefit import MIN_DIFFERENCE, fit_limb, warp_times

FPS = 60.0
T_S = np.arange(0.0, 12.0, 1.0 / FPS)


def limb(values_x: np.ndarray) -> np.ndarray:
    """A limb curve that moves along x only."""
    return np.stack([values_x, np.zeros_like(values_x), np.zeros_like(values_x)], axis=1)


def swing(t_s: np.ndarray, hz: float = 0.5, amplitude: float = 0.2) -> np.ndarray:
    return amplitude * np.sin(2 * np.pi * hz * t_s)


def fit(reference, player, seen=None, window_s=0.6):
    seen = np.ones(len(T_S), dtype=bool) if seen is None else seen
    return fit_limb(T_S, limb(reference), limb(player), seen, FPS, window_s)


def test_fig_9a_corresponding_extremes_are_shifted_onto_the_reference():
    result = fit(swing(T_S), swing(T_S - 0.25))
    assert len(result.matches_s) >= 10
    np.testing.assert_allclose(result.shifts_s, 0.25, atol=0.01)
    inner = slice(60, -60)
    np.testing.assert_allclose(result.aligned[inner, 0], swing(T_S)[inner], atol=0.005)
    assert len(result.peaks_s) == 0  # once aligned, nothing is left to shift vertically


def test_fig_9b_no_extreme_within_the_window_is_no_action():
    result = fit(swing(T_S), np.zeros_like(T_S))
    assert len(result.matches_s) == 0
    np.testing.assert_array_equal(result.warp_s, T_S)
    assert len(result.reference_extremes_s) >= 10  # they count as unmatched in the score


def test_fig_9c_the_candidate_that_fits_wins_over_the_closer_one():
    """A player with a small wobble just before each true extreme: the wobble is closer in time
    but the true extreme, 0.3 s late, fits the reference's shape."""
    player = swing(T_S - 0.3) + 0.03 * np.sin(2 * np.pi * 3.0 * T_S)
    result = fit(swing(T_S), player)
    assert np.median(result.shifts_s) == pytest.approx(0.3, abs=0.03)


def test_extremes_beyond_the_window_are_not_matched():
    result = fit(swing(T_S), swing(T_S - 0.9), window_s=0.6)
    assert np.all(np.abs(result.shifts_s) <= 0.6 + 0.15)


def test_the_warp_is_monotonic_and_holds_the_end_shifts():
    matches = np.array([[2.0, 2.3], [4.0, 4.1], [6.0, 6.2]])
    warp = warp_times(T_S, matches)
    assert np.all(np.diff(warp) > 0)
    assert warp[0] == pytest.approx(0.3) and warp[-1] == pytest.approx(T_S[-1] + 0.2)
    assert warp[np.searchsorted(T_S, 4.0)] == pytest.approx(4.1)


def test_the_vertical_shift_moves_the_differing_points_and_their_neighbours():
    bump = 0.1 * np.exp(-((T_S - 6.0) / 0.15) ** 2)
    result = fit(swing(T_S), swing(T_S) - bump)
    assert np.abs(result.peaks_s - 6.0).min() < 0.05
    at = int(np.flatnonzero(T_S >= result.peaks_s[np.abs(result.peaks_s - 6.0).argmin()])[0])
    assert result.differences[:, 0].max() == pytest.approx(0.1, abs=0.015)
    # The fitted curve meets the reference at the peak; its neighbours move with it, smoothly,
    # and frames a second away are left alone (the multilevel B-spline's reach).
    assert result.fitted[at, 0] == pytest.approx(swing(T_S)[at], abs=1e-3)
    moved = result.fitted[:, 0] - result.aligned[:, 0]
    assert moved[at + int(0.2 * FPS)] > 0.02
    assert np.all(np.abs(np.diff(moved, 2)) < 0.01)
    far = np.abs(T_S - 6.0) > 1.1
    np.testing.assert_allclose(moved[far], 0.0, atol=1e-9)


def test_small_differences_are_not_shifted():
    result = fit(swing(T_S), swing(T_S) + 0.5 * MIN_DIFFERENCE)
    assert len(result.peaks_s) == 0


def test_frames_not_seen_take_no_part():
    seen = np.ones(len(T_S), dtype=bool)
    seen[300:480] = False
    player = swing(T_S).copy()
    player[300:480] = 1.0  # whatever the tracker guessed there
    result = fit(swing(T_S), player, seen)
    assert not np.any((result.peaks_s > 5.0) & (result.peaks_s < 8.0))
    assert not np.any((result.reference_extremes_s > 5.0) & (result.reference_extremes_s < 8.0))
    assert not result.seen[300:480].any()


@given(st.lists(st.booleans(), min_size=40, max_size=40), st.integers(0, 2**32 - 1))
def test_the_live_origin_is_the_batch_origin(pattern, seed):
    rng = np.random.default_rng(seed)
    markers = rng.normal(0, 0.5, (40, 5, 3))
    visible = rng.random((40, 5)) < 0.7
    visible[:, 0] &= np.array(pattern)
    batch = body_origins_m(markers, visible)
    follower = OriginFollower()
    for frame in range(40):
        np.testing.assert_array_equal(follower.update(markers[frame], visible[frame]),
                                      batch[frame])
    assert np.isfinite(batch).all() and np.all(batch[:, 1] == 0)


def test_a_blinking_marker_does_not_move_the_origin():
    markers = np.tile(np.array([[0.0, 1.6, 0.0], [-0.5, 1, 0], [0.5, 1, 0], [-0.1, 0.1, 0.3],
                                [0.1, 0.1, 0.3]]), (3, 1, 1))
    visible = np.ones((3, 5), dtype=bool)
    visible[1, 0] = False  # the head blinks out for one frame
    origins = body_origins_m(markers, visible)
    np.testing.assert_allclose(origins[1], origins[0])
    np.testing.assert_allclose(origins[0], [0.0, 0.0, 0.15])
