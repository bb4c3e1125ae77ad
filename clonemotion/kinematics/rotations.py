"""Rotation conversions the hot paths need, vectorised over any leading shape.

Quaternions are scalar-last ``(x, y, z, w)`` as in scipy. Everything that is not on a hot path
(resampling, Euler angles for writing, alignment) goes through
:class:`scipy.spatial.transform.Rotation`. Two conversions are written out here because they
run on every frame of every joint of every loaded file and scipy's general versions cost 0.3 to
2 µs a rotation on our machines (``Rotation.from_euler`` on 24 k rotations: 8-55 ms), which
alone would exceed the whole BVH load budget; tests check them against scipy.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.spatial.transform import Rotation

_AXIS_INDEX = {"X": 0, "Y": 1, "Z": 2}


def quat_multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product ``p * q`` of scalar-last quaternions (apply q first, then p)."""
    px, py, pz, pw = np.moveaxis(p, -1, 0)
    qx, qy, qz, qw = np.moveaxis(q, -1, 0)
    return np.stack((
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
        pw * qw - px * qx - py * qy - pz * qz,
    ), axis=-1)


def euler_to_quats(angles_rad: np.ndarray, order: str) -> np.ndarray:
    """Intrinsic Euler angles ``(..., len(order))`` to quaternions ``(..., 4)``.

    ``order`` is one to three axis letters (``"ZXY"``); rotations apply in that order about the
    moving axes, as BVH channels do. An empty order gives identities.
    """
    angles_rad = np.asarray(angles_rad, dtype=np.float64)
    if angles_rad.shape[-1] != len(order):
        raise ValueError(f"Euler order {order!r} does not fit angles of shape {angles_rad.shape}")
    return np.moveaxis(euler_components_to_quats(np.moveaxis(angles_rad, -1, 0), order), 0, -1)


def euler_components_to_quats(angles_rad: np.ndarray, order: str) -> np.ndarray:
    """:func:`euler_to_quats` with the angle and quaternion components first: angles
    ``(len(order), *shape)`` to quaternions ``(4, *shape)``, so batched callers (the BVH
    reader) work on contiguous rows."""
    order = order.upper()
    angles_rad = np.asarray(angles_rad, dtype=np.float64)
    if len(angles_rad) != len(order) or any(a not in _AXIS_INDEX for a in order):
        raise ValueError(f"Euler order {order!r} does not fit angles of shape {angles_rad.shape}")
    sines, cosines = _half_angle_sines_cosines(angles_rad)
    result = np.zeros((4,) + angles_rad.shape[1:])
    if len(order) == 3 and len(set(order)) == 3:
        # The product of three elementary quaternions about distinct axes i, j, k, written out;
        # ``parity`` is +1 for the cyclic orders (XYZ, YZX, ZXY) and -1 for the others.
        i, j, k = (_AXIS_INDEX[a] for a in order)
        parity = 1.0 if (j - i) % 3 == 1 else -1.0
        s0, s1, s2 = sines
        c0, c1, c2 = cosines
        c1c2, s1s2, c1s2, s1c2 = c1 * c2, s1 * s2, c1 * s2, s1 * c2
        result[i] = s0 * c1c2 + parity * c0 * s1s2
        result[j] = c0 * s1c2 - parity * s0 * c1s2
        result[k] = c0 * c1s2 + parity * s0 * s1c2
        result[3] = c0 * c1c2 - parity * s0 * s1s2
        return result
    result[3] = 1.0
    for n, axis in enumerate(order):
        elementary = np.zeros_like(result)
        elementary[_AXIS_INDEX[axis]] = sines[n]
        elementary[3] = cosines[n]
        result = np.moveaxis(quat_multiply(np.moveaxis(result, 0, -1),
                                           np.moveaxis(elementary, 0, -1)), -1, 0)
    return result


def _half_angle_sines_cosines(angles_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``sin(a/2)`` and ``cos(a/2)``, both negated together for some elements.

    Negating both gives the negated elementary quaternion, the same rotation. numpy computes
    float64 ``sin`` and ``cos`` one element at a time (1.2-1.5 ms for the 73 k angles of a
    784-frame CMU file here) but ``tan`` with SIMD (0.2 ms), so: reduce the half angle ``h`` by
    whole turns of pi into [-pi/2, pi/2] (the negation), then with ``t = tan(h/2)``, within
    [-1, 1], ``sin h = 2t / (1 + t^2)`` and ``cos h = (1 - t^2) / (1 + t^2)``.
    """
    half = 0.5 * angles_rad
    half -= np.pi * np.round(half / np.pi)
    t = np.tan(0.5 * half)
    t_squared = t * t
    scale = 1.0 / (1.0 + t_squared)
    return 2.0 * t * scale, (1.0 - t_squared) * scale


def quats_to_matrices(quats: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(..., 4)`` to rotation matrices ``(..., 3, 3)``."""
    quats = np.asarray(quats, dtype=np.float64)
    components = np.moveaxis(quats, -1, 0)
    return np.moveaxis(matrices_from_components(*components), (0, 1), (-2, -1))


def matrices_from_components(x: np.ndarray, y: np.ndarray, z: np.ndarray, w: np.ndarray
                             ) -> np.ndarray:
    """Rotation matrices ``(3, 3, *shape)`` from quaternion components of any one shape.

    Matrix-first output lets batched code (forward kinematics) keep frames contiguous.
    """
    out = np.empty((3, 3) + np.shape(x))
    x2, y2, z2 = x + x, y + y, z + z
    xx, yy, zz = x * x2, y * y2, z * z2
    xy, xz, yz = x * y2, x * z2, y * z2
    wx, wy, wz = w * x2, w * y2, w * z2
    for row, (a, b) in enumerate(((yy, zz), (xx, zz), (xx, yy))):
        diagonal = out[row, row]
        np.add(a, b, out=diagonal)
        np.subtract(1.0, diagonal, out=diagonal)
    np.subtract(xy, wz, out=out[0, 1])
    np.add(xy, wz, out=out[1, 0])
    np.add(xz, wy, out=out[0, 2])
    np.subtract(xz, wy, out=out[2, 0])
    np.subtract(yz, wx, out=out[1, 2])
    np.add(yz, wx, out=out[2, 1])
    return out


def quats_to_euler(quats: np.ndarray, order: str) -> np.ndarray:
    """Quaternions ``(..., 4)`` to intrinsic Euler angles ``(..., 3)`` in radians (scipy)."""
    quats = np.asarray(quats, dtype=np.float64)
    with warnings.catch_warnings():
        # At gimbal lock scipy warns and sets the third angle to 0: still the same rotation.
        warnings.simplefilter("ignore", UserWarning)
        flat = Rotation.from_quat(quats.reshape(-1, 4)).as_euler(order.upper())
    return flat.reshape(quats.shape[:-1] + (3,))


def swing_quats(from_dirs: np.ndarray, to_dirs: np.ndarray) -> np.ndarray:
    """The shortest rotations taking directions ``from_dirs`` onto ``to_dirs`` (``(..., 3)``).

    Inputs need not be unit length. A zero-length input gives the identity; opposite
    directions give a half turn about an axis perpendicular to ``from_dirs``.
    """
    a, b = np.broadcast_arrays(np.asarray(from_dirs, dtype=np.float64),
                               np.asarray(to_dirs, dtype=np.float64))
    shape = a.shape[:-1]
    a, b = a.reshape(-1, 3), b.reshape(-1, 3)
    norm_a = np.linalg.norm(a, axis=1)
    norm_b = np.linalg.norm(b, axis=1)
    degenerate = (norm_a == 0) | (norm_b == 0) | ~np.isfinite(norm_a * norm_b)
    safe = ~degenerate
    a = np.where(safe[:, None], a / np.where(safe, norm_a, 1.0)[:, None], [1.0, 0.0, 0.0])
    b = np.where(safe[:, None], b / np.where(safe, norm_b, 1.0)[:, None], [1.0, 0.0, 0.0])
    quats = np.concatenate((np.cross(a, b), (1.0 + np.einsum("fi,fi->f", a, b))[:, None]),
                           axis=1)
    length = np.linalg.norm(quats, axis=1)
    opposite = length <= 1e-9
    if np.any(opposite):
        a_opp = a[opposite]
        helper = np.where((np.abs(a_opp[:, 0]) < 0.9)[:, None], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
        axis = np.cross(a_opp, helper)
        quats[opposite] = np.concatenate((axis, np.zeros((len(axis), 1))), axis=1)
        length = np.linalg.norm(quats, axis=1)
    quats[degenerate] = (0.0, 0.0, 0.0, 1.0)
    length[degenerate] = 1.0
    return (quats / length[:, None]).reshape(shape + (4,))


def continuous_quats(quats: np.ndarray, axis: int = 0) -> np.ndarray:
    """Flip signs along ``axis`` (frames) so neighbouring quaternions lie in one hemisphere.

    ``q`` and ``-q`` are the same rotation; interpolation and curve fitting need the sign that
    keeps each joint's curve continuous.
    """
    quats = np.moveaxis(np.array(quats, dtype=np.float64), axis, 0)
    if len(quats) > 1:
        dots = np.einsum("f...i,f...i->f...", quats[1:], quats[:-1])
        flips = np.cumsum(dots < 0, axis=0) % 2 == 1
        quats[1:][flips] *= -1.0
    return np.moveaxis(quats, 0, axis)
