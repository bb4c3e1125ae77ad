"""Offline gap filling (clonemotion.tracking.gapfill): the hidden marker followed in its
neighbours' local frame, checked on a spinning rigid body, the five game markers (world spline
fallback), the edges of a take, and the real RSHO gaps of the tennis serve."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation

from clonemotion.tracking.gapfill import fill_gaps

RATE_HZ = 100.0


def spinning_body(frames: int = 300) -> tuple[np.ndarray, np.ndarray]:
    """Five markers on one rigid body that turns a full circle a second while it moves."""
    t_s = np.arange(frames) / RATE_HZ
    layout = np.array([[0.1, 0, 0], [0, 0.12, 0], [0, 0, 0.09], [-0.1, -0.05, 0.03],
                       [0.05, 0.05, 0.05]])
    turn = Rotation.from_rotvec(np.outer(2 * np.pi * t_s, [0.3, 1.0, 0.2]))
    centre = np.stack([np.sin(t_s), 1.0 + 0.1 * t_s, 0.5 * t_s], axis=1)
    positions = np.stack([turn.apply(p) for p in layout], axis=1) + centre[:, None]
    return t_s, positions


def cubic(t_s, values, gap):
    known = np.ones(len(t_s), bool)
    known[gap] = False
    return CubicSpline(t_s[known], values[known])(t_s[gap])


def test_a_marker_on_a_spinning_body_is_followed_by_its_neighbours():
    t_s, truth = spinning_body()
    holed = truth.copy()
    gap = slice(100, 160)  # 0.6 s: more than half a turn
    holed[gap, 2] = np.nan
    filled = fill_gaps(t_s, holed)
    error_mm = np.linalg.norm(filled[gap, 2] - truth[gap, 2], axis=1).max() * 1000
    spline_mm = np.linalg.norm(cubic(t_s, truth[:, 2], gap) - truth[gap, 2], axis=1).max() * 1000
    assert error_mm < 0.1 and spline_mm > 10 * error_mm
    np.testing.assert_array_equal(np.delete(filled, 2, axis=1), np.delete(truth, 2, axis=1))
    assert np.isnan(holed).any() and not np.isnan(filled).any()  # the input is left alone


def test_markers_far_apart_fall_back_to_a_spline_in_the_world():
    t_s = np.arange(200) / RATE_HZ
    rng = np.random.default_rng(0)
    # five markers wandering independently, metres apart: no rigid neighbours
    paths = np.cumsum(rng.normal(0, 0.01, (200, 5, 3)), axis=0) + np.arange(5)[None, :, None]
    holed = paths.copy()
    holed[50:70, 1] = np.nan
    filled = fill_gaps(t_s, holed)
    np.testing.assert_allclose(filled[50:70, 1], cubic(t_s, paths[:, 1], slice(50, 70)))


def test_long_gaps_can_be_left_open_and_the_edges_are_held():
    t_s, truth = spinning_body(200)
    holed = truth.copy()
    holed[20:120, 0] = np.nan  # one second
    holed[150:160, 0] = np.nan
    holed[:5, 3] = np.nan  # before the first sample of a marker
    holed[:, 4] = np.nan
    holed[7, 4] = truth[7, 4]  # seen once: nothing to fill from
    filled = fill_gaps(t_s, holed, max_gap_s=0.5)
    assert np.isnan(filled[20:120, 0]).all() and not np.isnan(filled[150:160, 0]).any()
    assert not np.isnan(filled[:5, 3]).any()
    assert np.isnan(np.delete(filled[:, 4], 7, axis=0)).all()
    few = fill_gaps(t_s, holed, min_neighbours=5)  # too few: world spline, held at the start
    np.testing.assert_array_equal(few[:5, 3], np.repeat(truth[5:6, 3], 5, axis=0))


def test_a_wrong_shape_is_refused():
    with pytest.raises(ValueError, match=r"\(F, M, 3\)"):
        fill_gaps(np.arange(4.0), np.zeros((4, 5)))


def tennis(corpus):
    from clonemotion.tracking.c3d import read_c3d_points

    folder = corpus / "c3d"
    names = ("kinematics_tennis_serve.c3d", "kinematics_tennis_serve_nan.c3d")
    if not all((folder / name).is_file() for name in names):
        pytest.skip(f"the tennis serve takes are not in {folder}")
    labels, full, rate_hz = read_c3d_points(folder / names[0])
    gap_labels, holed, _ = read_c3d_points(folder / names[1])
    assert gap_labels == labels
    return labels, full, holed, np.arange(len(full)) / rate_hz


def test_the_real_rsho_gaps_are_filled_within_20_mm_better_than_a_spline(corpus):
    labels, full, holed, t_s = tennis(corpus)
    missing = ~np.isfinite(holed).all(axis=2)
    assert missing.sum() == 145 and missing[:, labels.index("Derrick:RSHO")].sum() == 145
    filled = fill_gaps(t_s, holed)
    error_mm = np.linalg.norm(filled[missing] - full[missing], axis=1).mean() * 1000
    rsho = labels.index("Derrick:RSHO")
    known = ~missing[:, rsho]
    spline = CubicSpline(t_s[known], holed[known, rsho])(t_s[~known])
    spline_mm = np.linalg.norm(spline - full[~known, rsho], axis=1).mean() * 1000
    assert error_mm <= 20.0 and error_mm < spline_mm, (error_mm, spline_mm)


@pytest.mark.parametrize("name", ["LELB", "RKNE", "LFHD", "T10"])
def test_gaps_cut_into_other_real_markers_beat_a_spline(corpus, name):
    labels, full, _, t_s = tennis(corpus)
    marker = labels.index(f"Derrick:{name}")
    holed = full.copy()
    gaps = [slice(start, start + 25) for start in range(100, 1000, 150)]
    for gap in gaps:
        holed[gap, marker] = np.nan
    filled = fill_gaps(t_s, holed)
    missing = ~np.isfinite(holed[:, marker]).all(axis=1)
    error = np.linalg.norm(filled[missing, marker] - full[missing, marker], axis=1).mean()
    spline = CubicSpline(t_s[~missing], full[~missing, marker])(t_s[missing])
    spline_error = np.linalg.norm(spline - full[missing, marker], axis=1).mean()
    assert error < spline_error, (error, spline_error)
