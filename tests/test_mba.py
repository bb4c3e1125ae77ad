"""Tests of clonemotion.motion.mba: multilevel B-spline approximation for displacement maps.

What they protect: constraints are met once the levels are fine enough, the curve is smooth and
exactly 0 far from every constraint (a displacement map must leave distant frames alone), the
channels are independent, ``max_levels`` and ``tolerance`` stop the hierarchy where they say, the
result agrees with a plain loop-by-loop reading of Lee, Wolberg & Shin's algorithm, and bad
arguments are refused with ValueError.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from clonemotion.motion.mba import multilevel_bspline

FPS = 60.0
DT = 1.0 / FPS

# ---------------------------------------------------------------------------------------------
# an independent reference: Lee et al.'s BA and MBA with Python loops and a dict of control points


def _weights(s: float) -> list[float]:
    return [(1 - s) ** 3 / 6, (3 * s**3 - 6 * s**2 + 4) / 6, (-3 * s**3 + 3 * s**2 + 3 * s + 1) / 6,
            s**3 / 6]


def reference(times, ctimes, values, spacing, max_levels, tolerance):
    """One channel; lattice point ``j`` at ``min(ctimes) + (j - 1) * h``, as in the module."""
    origin = min(ctimes)
    residual = list(values)
    out = [0.0] * len(times)
    for level in range(max_levels):
        if max(abs(r) for r in residual) < tolerance:
            break
        h = spacing / 2**level
        num: dict[int, float] = {}
        den: dict[int, float] = {}
        for t, r in zip(ctimes, residual):
            u = (t - origin) / h
            i = math.floor(u)
            w = _weights(u - i)
            s2 = sum(x * x for x in w)
            for k in range(4):
                phi = w[k] * r / s2
                num[i + k] = num.get(i + k, 0.0) + w[k] ** 2 * phi
                den[i + k] = den.get(i + k, 0.0) + w[k] ** 2
        lattice = {j: (num[j] / den[j] if den[j] > 0 else 0.0) for j in num}

        def curve(t, lattice=lattice, h=h):
            u = (t - origin) / h
            i = math.floor(u)
            w = _weights(u - i)
            return sum(w[k] * lattice.get(i + k, 0.0) for k in range(4))

        residual = [r - curve(t) for t, r in zip(ctimes, residual)]
        out = [o + curve(t) for o, t in zip(out, times)]
    return np.array(out)


def levels_for_exactness(spacing: float, min_gap: float) -> int:
    """Levels until the spacing is at most a quarter of the smallest gap (no shared points)."""
    return max(1, math.ceil(math.log2(4.0 * spacing / min_gap)) + 1)


# frames 0..599 at 60 fps: 10 s of motion
constraint_sets = st.lists(st.integers(0, 599), min_size=1, max_size=40, unique=True).flatmap(
    lambda frames: st.tuples(
        st.just(sorted(frames)),
        st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=len(frames),
                 max_size=len(frames))))

# ---------------------------------------------------------------------------------------------


def test_single_constraint_is_met_and_the_curve_vanishes_far_away():
    spacing = 0.5
    times = np.arange(600) * DT
    out = multilevel_bspline(times, np.array([4.0]), np.array([0.7]), coarsest_spacing_s=spacing)
    assert out.shape == (600,)
    assert abs(out[240] - 0.7) < 1e-6
    far = np.abs(times - 4.0) >= 4 * spacing - 1e-12
    assert np.all(out[far] == 0.0)
    # a bump: largest at the constraint, never overshooting, falling off monotonically
    assert np.all(np.abs(out) <= 0.7 + 1e-12)
    assert np.all(np.diff(out[:241]) >= -1e-15) and np.all(np.diff(out[240:]) <= 1e-15)
    # a true spread: frames near the constraint move too
    assert out[240 + 6] > 0.5 * 0.7 and out[240 - 6] > 0.5 * 0.7


def test_single_constraint_between_frames_and_off_the_lattice():
    times = np.arange(300) * DT
    for ct in (1.234567, 2.0 + DT / 3):
        out = multilevel_bspline(np.array([ct]), np.array([ct]), np.array([-0.3]),
                                 coarsest_spacing_s=0.25)
        assert abs(out[0] + 0.3) < 1e-6
        full = multilevel_bspline(times, np.array([ct]), np.array([-0.3]), coarsest_spacing_s=0.25)
        assert np.all(full[np.abs(times - ct) >= 1.0] == 0.0)


@settings(max_examples=60, deadline=None)
@given(constraint_sets)
def test_random_constraints_are_met_and_the_curve_is_smooth(data):
    frames, vals = data
    ctimes = np.array(frames) * DT
    values = np.array(vals)
    spacing = 1.0
    min_gap = np.diff(ctimes).min() if len(frames) > 1 else spacing
    levels = levels_for_exactness(spacing, min_gap)
    assert levels <= 9  # one frame apart under a 1 s spacing: 4 / (1/60) = 240 -> 2**8 -> 9 levels
    times = np.arange(-300, 900) * DT
    out = multilevel_bspline(times, ctimes, values, coarsest_spacing_s=spacing, max_levels=levels)
    assert out.shape == times.shape and np.all(np.isfinite(out))
    at = multilevel_bspline(ctimes, ctimes, values, coarsest_spacing_s=spacing, max_levels=levels)
    assert np.max(np.abs(at - values)) < 1e-4
    assert np.allclose(out[np.array(frames) + 300], at, atol=1e-12)

    # exactly 0 at distance >= 4 coarsest spacings from every constraint
    distance = np.min(np.abs(times[:, None] - ctimes[None, :]), axis=1)
    assert np.all(out[distance >= 4 * spacing - 1e-9] == 0.0)

    # Smoothness bound. On level l (spacing h_l) the curve is sum_k B_k(u) phi_k, so its slope is
    # (1/h_l) sum_k N_k(u) (phi_{k+1} - phi_k) with quadratic B-splines N_k summing to 1, hence
    # |slope| <= 2 max|phi| / h_l. Each phi is a w^2-weighted mean of w_k r / sum(w^2) over the
    # constraints, and max over the span of w_k / sum(w^2) is 4/3 (at a knot: w = 1/6, 2/3, 1/6,
    # 0), so max|phi| <= (4/3) R_l with R_l the largest residual entering level l. A frame step
    # therefore moves the curve by at most dt * sum_l (8/3) R_l / h_l.
    bound = 0.0
    for level in range(levels):
        before = multilevel_bspline(ctimes, ctimes, values, coarsest_spacing_s=spacing,
                                    max_levels=level) if level else np.zeros_like(values)
        residual = np.max(np.abs(values - before))
        bound += DT * (8.0 / 3.0) * residual / (spacing / 2**level)
    assert np.max(np.abs(np.diff(out))) <= bound * (1 + 1e-9) + 1e-12
    # and with one level the bound is tight enough to mean "smooth": a 1 s lattice moves a value
    # in +-1 by at most 8/3/60 < 0.045 per frame
    coarse = multilevel_bspline(times, ctimes, values, coarsest_spacing_s=spacing, max_levels=1)
    assert np.max(np.abs(np.diff(coarse))) <= DT * (8.0 / 3.0) * np.max(np.abs(values)) + 1e-12


@settings(max_examples=30, deadline=None)
@given(constraint_sets, st.integers(1, 6))
def test_agrees_with_a_loop_by_loop_reference(data, max_levels):
    frames, vals = data
    ctimes = (np.array(frames) * DT).tolist()
    times = (np.arange(-60, 660, 7) * DT).tolist()
    out = multilevel_bspline(np.array(times), np.array(ctimes), np.array(vals),
                             coarsest_spacing_s=0.75, max_levels=max_levels, tolerance=1e-6)
    expected = reference(times, ctimes, vals, 0.75, max_levels, 1e-6)
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-12)


def test_channels_are_independent():
    rng = np.random.default_rng(7)
    frames = np.sort(rng.choice(600, 25, replace=False))
    ctimes = frames * DT
    values = rng.uniform(-1, 1, (25, 5))
    times = np.arange(600) * DT
    joint = multilevel_bspline(times, ctimes, values, coarsest_spacing_s=0.5, max_levels=6,
                               tolerance=0.0)
    assert joint.shape == (600, 5)
    for c in range(5):
        alone = multilevel_bspline(times, ctimes, values[:, c], coarsest_spacing_s=0.5,
                                   max_levels=6, tolerance=0.0)
        np.testing.assert_allclose(joint[:, c], alone, rtol=0, atol=1e-13)
    # a (K, 1) input gives (F, 1), a (K,) input gives (F,)
    one = multilevel_bspline(times, ctimes, values[:, :1], coarsest_spacing_s=0.5)
    assert one.shape == (600, 1)


def test_max_levels_caps_the_hierarchy():
    # constraints two frames apart with opposite values: a 1 s lattice cannot follow them
    ctimes = np.array([3.0, 3.0 + 2 * DT, 3.0 + 4 * DT])
    values = np.array([0.5, -0.5, 0.5])
    one = multilevel_bspline(ctimes, ctimes, values, coarsest_spacing_s=1.0, max_levels=1)
    expected = reference(ctimes.tolist(), ctimes.tolist(), values.tolist(), 1.0, 1, 1e-6)
    np.testing.assert_allclose(one, expected, rtol=0, atol=1e-14)
    assert np.max(np.abs(one - values)) > 0.1  # single-level BA is only an approximation
    errors = [np.max(np.abs(multilevel_bspline(ctimes, ctimes, values, coarsest_spacing_s=1.0,
                                               max_levels=n) - values)) for n in range(1, 10)]
    assert errors[-1] < 1e-6  # 4 / (2/60) = 120 -> 2**7 -> 8 levels suffice
    assert errors[levels_for_exactness(1.0, 2 * DT) - 1] < 1e-6
    # more levels change the result, so the cap really stops the work
    assert all(errors[n] != errors[n + 1] for n in range(5))


def test_tolerance_stops_early():
    ctimes = np.array([1.0, 1.5, 1.6])
    values = np.array([0.2, -0.1, 0.3])
    times = np.arange(200) * DT
    loose = multilevel_bspline(times, ctimes, values, coarsest_spacing_s=1.0, tolerance=10.0)
    assert np.all(loose == 0.0)  # already within tolerance: nothing to do
    # a single constraint is met by level 0, so further levels add nothing
    a = multilevel_bspline(times, ctimes[:1], values[:1], coarsest_spacing_s=1.0, max_levels=1)
    b = multilevel_bspline(times, ctimes[:1], values[:1], coarsest_spacing_s=1.0, max_levels=8)
    np.testing.assert_array_equal(a, b)


def test_degenerate_inputs():
    times = np.arange(10) * DT
    assert np.all(multilevel_bspline(times, np.array([]), np.array([]),
                                     coarsest_spacing_s=1.0) == 0.0)
    assert multilevel_bspline(times, np.array([]), np.zeros((0, 3)),
                              coarsest_spacing_s=1.0).shape == (10, 3)
    assert multilevel_bspline(np.array([]), np.array([0.1]), np.array([1.0]),
                              coarsest_spacing_s=1.0).shape == (0,)
    # coinciding constraints with different values: averaged, finite, never exact
    out = multilevel_bspline(np.array([0.5]), np.array([0.5, 0.5]), np.array([1.0, -1.0]),
                             coarsest_spacing_s=1.0, max_levels=20)
    assert np.isfinite(out[0]) and abs(out[0]) < 1e-12
    # far evaluation times and absurdly many levels stay finite (no int64 overflow in the spans)
    out = multilevel_bspline(np.array([-1e9, 0.5 + 1e-13, 1e9]), np.array([0.5, 0.5, 0.5 + 1e-13]),
                             np.array([1.0, -1.0, 0.3]), coarsest_spacing_s=1.0, max_levels=80)
    assert out[0] == 0.0 and out[2] == 0.0 and abs(out[1] - 0.3) < 1e-6
    # lists are accepted
    assert multilevel_bspline([0.0, 0.1], [0.0], [1.0], coarsest_spacing_s=1.0).shape == (2,)


@pytest.mark.parametrize("times, ctimes, values, kwargs", [
    (np.zeros((3, 2)), [0.0], [1.0], {}),                      # times not 1-D
    ([0.0], np.zeros((1, 1)), [1.0], {}),                      # constraint times not 1-D
    ([0.0], [0.0, 1.0], [1.0], {}),                            # K mismatch
    ([0.0], [0.0], np.zeros((1, 2, 2)), {}),                   # values 3-D
    ([0.0], [0.0], 1.0, {}),                                   # values 0-D
    ([np.nan], [0.0], [1.0], {}),
    ([0.0], [np.inf], [1.0], {}),
    ([0.0], [0.0], [np.nan], {}),
    ([0.0], [0.0], ["a"], {}),
    ([0.0], [0.0], [1.0], {"coarsest_spacing_s": 0.0}),
    ([0.0], [0.0], [1.0], {"coarsest_spacing_s": -1.0}),
    ([0.0], [0.0], [1.0], {"coarsest_spacing_s": np.inf}),
    ([0.0], [0.0], [1.0], {"coarsest_spacing_s": np.nan}),
    ([0.0], [0.0], [1.0], {"coarsest_spacing_s": "1"}),
    ([0.0], [0.0], [1.0], {"max_levels": 0}),
    ([0.0], [0.0], [1.0], {"max_levels": 2.5}),
    ([0.0], [0.0], [1.0], {"max_levels": True}),
    ([0.0], [0.0], [1.0], {"tolerance": -1e-6}),
    ([0.0], [0.0], [1.0], {"tolerance": np.nan}),
])
def test_bad_inputs_raise_value_error(times, ctimes, values, kwargs):
    kwargs = {"coarsest_spacing_s": 1.0, **kwargs}
    with pytest.raises(ValueError):
        multilevel_bspline(times, ctimes, values, **kwargs)


def test_speed_is_reported():
    """Printed, not asserted (run with -s): 40 constraints, 2000 frames x 60 channels."""
    rng = np.random.default_rng(3)
    frames = np.sort(rng.choice(2000, 40, replace=False))
    ctimes = frames * DT
    values = rng.uniform(-1, 1, (40, 60))
    times = np.arange(2000) * DT
    levels = levels_for_exactness(1.0, np.diff(ctimes).min())
    best = math.inf
    for _ in range(5):
        start = time.perf_counter()
        out = multilevel_bspline(times, ctimes, values, coarsest_spacing_s=1.0, max_levels=levels)
        best = min(best, time.perf_counter() - start)
    best_k = math.inf
    for _ in range(5):
        start = time.perf_counter()
        multilevel_bspline(ctimes, ctimes, values[:, 0], coarsest_spacing_s=1.0,
                           max_levels=levels)
        best_k = min(best_k, time.perf_counter() - start)
    assert np.max(np.abs(out[frames] - values)) < 1e-4
    print(f"\nmultilevel_bspline: 40 constraints, {levels} levels: 2000 frames x 60 channels "
          f"{best * 1e3:.2f} ms; at the 40 constraints x 1 channel {best_k * 1e3:.2f} ms")
