"""Multilevel B-spline approximation (Lee, Wolberg & Shin 1997), 1-D in time, many channels.

Used for displacement mapping (Baek et al. 2003, section 4.4: joint-angle changes made at a few
constrained frames are spread smoothly to the neighbouring frames) and for the vertical shifting
of difference curves in evaluation (section 5.2).

Conventions: times are in seconds; arrays are frames (or constraints) first and channels last, so
constraint values are ``(K,)`` or ``(K, C)`` and the result is ``(F,)`` or ``(F, C)``; every
channel is an independent curve, all solved together with the same lattices.

Algorithm: level 0 is a uniform cubic B-spline control lattice of spacing
``coarsest_spacing_s``, and each further level halves the spacing. At each level the residual of
the levels before (constraint value minus the sum of the curves so far) is approximated by the
closed-form B-spline approximation (BA) of Lee et al.: a constraint with the four basis weights
``w_k`` of its span asks its control point ``k`` for ``phi_k = w_k r / sum_l w_l**2`` (which alone
would meet it exactly), and each control point takes ``sum(w_k**2 phi_k) / sum(w_k**2)`` over the
constraints that ask; points no constraint touches are 0. The result is the sum of the levels'
curves, and levels are added until the largest residual is below ``tolerance`` or ``max_levels``
levels have been used.

Properties worth knowing:

* Every level's curve vanishes at distance >= 4 of its spacings from every constraint, so the
  whole curve is exactly 0 at distance >= ``4 * coarsest_spacing_s`` from every constraint (a
  displacement map leaves far frames alone). Within that distance it decays smoothly (C2).
* A level meets every constraint exactly as soon as no two constraints share a control point,
  which is guaranteed when its spacing is at most a quarter of the smallest gap between
  constraint times.
  So exactness needs about ``2 + log2(coarsest_spacing_s / min_gap)`` levels: two constraints one
  frame (1/60 s) apart under a 1 s coarsest spacing need 9 levels, and constraints at the same
  time with different values can never be met. ``max_levels`` caps the work (and the memory,
  which is per level O(K) whatever the spacing); with the cap reached the result is the best the
  capped hierarchy gives, not an error.
"""

from __future__ import annotations

import numpy as np

__all__ = ["multilevel_bspline"]


def _basis(s: np.ndarray) -> np.ndarray:
    """The four uniform cubic B-spline weights ``(..., 4)`` at fractions ``s`` in [0, 1)."""
    t = 1.0 - s
    s2 = s * s
    s3 = s2 * s
    return np.stack(
        [t * t * t / 6.0, (3.0 * s3 - 6.0 * s2 + 4.0) / 6.0,
         (-3.0 * s3 + 3.0 * s2 + 3.0 * s + 1.0) / 6.0, s3 / 6.0],
        axis=-1,
    )


def _span(times: np.ndarray, origin: float, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Index of the first of the four control points of each time's span, and the basis weights.

    Control point ``j`` sits at ``origin + (j - 1) * spacing``; a time in
    ``[origin + i * spacing, origin + (i + 1) * spacing)`` depends on points ``i .. i + 3``.
    """
    # clipped so that far times (or absurdly fine levels) stay within int64; past 2**52 a time
    # is far outside every lattice, whose points all lie within a few spacings of a constraint
    u = np.clip((times - origin) / spacing, -2.0**52, 2.0**52)
    i = np.floor(u)
    s = u - i
    return i.astype(np.int64), _basis(s)


def _as_float_array(name: str, value: object) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be an array of numbers: {exc}") from None
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite (no NaN or infinity)")
    return array


def _scalar(name: str, value: object, kinds: str) -> float:
    """A real scalar (numpy kinds ``kinds``: i, u, f; never bool or str) as a Python number."""
    array = np.asarray(value)
    if array.ndim != 0 or array.dtype.kind not in kinds:
        what = "an integer" if kinds == "iu" else "a real number"
        raise ValueError(f"{name} must be {what}, got {value!r}")
    return array.item()


def multilevel_bspline(times_s: np.ndarray, constraint_times_s: np.ndarray,
                       constraint_values: np.ndarray, *, coarsest_spacing_s: float,
                       max_levels: int = 8, tolerance: float = 1e-6) -> np.ndarray:
    """Values at ``times_s`` ``(F,)`` of a smooth curve through the constraints.

    ``constraint_times_s`` ``(K,)`` and ``constraint_values`` ``(K,)`` or ``(K, C)``: ``C``
    independent channels (e.g. 3 rotation-vector components x joints) solved together. Returns
    ``(F,)`` or ``(F, C)`` (float64), matching the values' shape.

    ``coarsest_spacing_s`` (> 0) is the control spacing of level 0, which sets how far a change
    spreads: the curve is exactly 0 at distance >= ``4 * coarsest_spacing_s`` from every
    constraint. Each further level halves the spacing; levels stop once the largest residual
    over all constraints and channels is below ``tolerance`` (>= 0), or after ``max_levels``
    (>= 1) levels -- the cap matters because constraints close together need many levels to be
    met exactly (about ``2 + log2(coarsest_spacing_s / min_gap)``; e.g. 9 for two constraints one
    frame apart at 60 fps under a 1 s spacing), and coinciding ones never are. With no
    constraints, or all values within ``tolerance`` of 0, the curve is 0.

    Raises ``ValueError`` for mismatched shapes, non-finite numbers, a non-positive spacing, a
    ``max_levels`` below 1 or a negative tolerance.
    """
    times = _as_float_array("times_s", times_s)
    ctimes = _as_float_array("constraint_times_s", constraint_times_s)
    values = _as_float_array("constraint_values", constraint_values)
    if times.ndim != 1:
        raise ValueError(f"times_s must be 1-D (F,), got shape {times.shape}")
    if ctimes.ndim != 1:
        raise ValueError(f"constraint_times_s must be 1-D (K,), got shape {ctimes.shape}")
    if values.ndim not in (1, 2) or values.shape[0] != ctimes.shape[0]:
        raise ValueError(f"constraint_values must be (K,) or (K, C) with K = {ctimes.shape[0]} "
                         f"constraint times, got shape {values.shape}")
    spacing = _scalar("coarsest_spacing_s", coarsest_spacing_s, "iuf")
    if not (np.isfinite(spacing) and spacing > 0.0):
        raise ValueError(f"coarsest_spacing_s must be finite and positive, got {spacing}")
    levels = int(_scalar("max_levels", max_levels, "iu"))
    if levels < 1:
        raise ValueError(f"max_levels must be at least 1, got {levels}")
    tol = _scalar("tolerance", tolerance, "iuf")
    if not (np.isfinite(tol) and tol >= 0.0):
        raise ValueError(f"tolerance must be finite and >= 0, got {tol}")

    single = values.ndim == 1
    residual = (values[:, None] if single else values).copy()  # (K, C)
    channels = residual.shape[1]
    result = np.zeros((times.shape[0], channels))
    if ctimes.size == 0 or channels == 0:
        return result[:, 0] if single else result

    origin = float(ctimes.min())
    offsets = np.arange(4)
    for level in range(levels):
        if np.max(np.abs(residual)) < tol:
            break
        h = spacing / 2.0 ** level
        first, w = _span(ctimes, origin, h)                    # (K,), (K, 4)
        # BA: the control points this level touches, numbered compactly (O(K) memory).
        points, slot = np.unique(first[:, None] + offsets, return_inverse=True)
        slot = slot.reshape(-1, 4)                             # (K, 4) into points
        w2 = w * w
        # phi_k = w_k r / sum w^2; numerator sum w_k^2 phi_k = w_k^3 r / sum w^2
        num_w = (w2 * w) / w2.sum(axis=1, keepdims=True)       # (K, 4)
        n = points.size
        flat = (slot.reshape(-1, 1) * channels + np.arange(channels)).ravel()
        numerator = np.bincount(
            flat, weights=(num_w[:, :, None] * residual[:, None, :]).ravel(),
            minlength=n * channels).reshape(n, channels)
        denominator = np.bincount(slot.ravel(), weights=w2.ravel(), minlength=n)
        # a point asked only with weight 0 (a constraint on a knot) stays 0
        lattice = np.divide(numerator, denominator[:, None], out=np.zeros_like(numerator),
                            where=denominator[:, None] > 0.0)
        # residual at the constraints: their points are exactly those in the lattice
        residual -= np.einsum("kj,kjc->kc", w, lattice[slot])
        # this level at all times; points outside the lattice are 0
        tfirst, tw = _span(times, origin, h)
        want = tfirst[:, None] + offsets                       # (F, 4)
        where = np.searchsorted(points, want)
        where_clipped = np.minimum(where, n - 1)
        present = points[where_clipped] == want
        result += np.einsum("fj,fjc->fc", tw * present, lattice[where_clipped])
    return result[:, 0] if single else result
