"""Analytic two-bone IK (clonemotion.kinematics.ik)."""

from __future__ import annotations

import numpy as np
import pytest

from clonemotion.kinematics.ik import two_bone_ik

RNG = np.random.default_rng(7)


def _random_limbs(frames: int, upper: float = 0.29, lower: float = 0.26):
    root = RNG.normal(size=(frames, 3))
    d1 = RNG.normal(size=(frames, 3))
    d1 /= np.linalg.norm(d1, axis=1, keepdims=True)
    d2 = RNG.normal(size=(frames, 3))
    d2 /= np.linalg.norm(d2, axis=1, keepdims=True)
    mid = root + upper * d1
    end = mid + lower * d2
    return root, mid, end


def _dist(a, b):
    return np.linalg.norm(a - b, axis=-1)


def test_reachable_targets_are_reached_with_lengths_kept():
    root, mid, end = _random_limbs(500)
    direction = RNG.normal(size=(500, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    target = root + direction * RNG.uniform(0.04, 0.549, size=(500, 1))
    pole = RNG.normal(size=(500, 3))
    new_mid, new_end = two_bone_ik(root, mid, end, target, pole)
    assert np.all(_dist(new_end, target) < 1e-9)
    assert np.allclose(_dist(new_mid, root), 0.29, atol=1e-12)
    assert np.allclose(_dist(new_end, new_mid), 0.26, atol=1e-12)


def test_unreachable_far_target_gives_a_straight_limb_toward_it():
    root, mid, end = _random_limbs(50)
    direction = RNG.normal(size=(50, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    target = root + direction * 3.0
    new_mid, new_end = two_bone_ik(root, mid, end, target)
    assert np.allclose(new_end, root + 0.55 * direction, atol=1e-12)
    assert np.allclose(new_mid, root + 0.29 * direction, atol=1e-12)
    assert np.all(np.isfinite(new_mid))


def test_too_near_target_gives_a_folded_limb_toward_it():
    root, mid, end = _random_limbs(20)
    target = root + np.array([0.01, 0.0, 0.0])
    new_mid, new_end = two_bone_ik(root, mid, end, target)
    assert np.allclose(new_end, root + [0.03, 0.0, 0.0], atol=1e-12)
    assert np.allclose(_dist(new_mid, root), 0.29, atol=1e-12)
    assert np.allclose(_dist(new_end, new_mid), 0.26, atol=1e-12)


def test_pole_chooses_the_bend_side():
    root = np.zeros(3)
    mid = np.array([0.29, 0.0, 0.0])
    end = np.array([0.55, 0.0, 0.0])
    target = np.array([[0.4, 0.0, 0.0], [0.4, 0.0, 0.0], [0.0, -0.4, 0.0]])
    pole = np.array([[0.0, 0.0, 1.0], [0.3, -1.0, 0.0], [1.0, -5.0, 0.0]])
    new_mid, new_end = two_bone_ik(root, mid, end, target, pole)
    assert np.all(_dist(new_end, target) < 1e-9)
    assert new_mid[0, 2] > 0.1 and abs(new_mid[0, 1]) < 1e-12
    assert new_mid[1, 1] < -0.1 and abs(new_mid[1, 2]) < 1e-12
    assert new_mid[2, 0] > 0.1 and abs(new_mid[2, 2]) < 1e-12


def test_without_pole_the_current_bend_side_is_kept():
    root = np.zeros(3)
    mid = np.array([0.2, 0.2, 0.0])  # bent up
    end = mid + 0.26 * np.array([1.0, 0.0, 0.0])
    target = np.array([0.3, 0.0, 0.0])
    new_mid, new_end = two_bone_ik(root, mid, end, target, lengths_m=(0.29, 0.26))
    assert _dist(new_end, target) < 1e-9
    assert new_mid[1] > 0.1
    assert np.isclose(_dist(new_mid, root), 0.29)


def test_already_reached_target_leaves_the_limb_unchanged():
    root, mid, end = _random_limbs(30)
    new_mid, new_end = two_bone_ik(root, mid, end, end)
    assert np.allclose(new_end, end, atol=1e-12)
    assert np.allclose(new_mid, mid, atol=1e-9)


@pytest.mark.parametrize("case", ["target_on_root", "straight_no_pole", "pole_along_line",
                                  "zero_bones", "equal_bones_on_root", "infinite_target"])
def test_degenerate_inputs_give_finite_output(case):
    root = np.zeros((1, 3))
    mid = np.array([[0.3, 0.0, 0.0]])
    end = np.array([[0.6, 0.0, 0.0]])
    target = np.array([[0.4, 0.0, 0.0]])
    pole = None
    if case == "target_on_root":
        target = root.copy()
    elif case == "pole_along_line":
        pole = np.array([[1.0, 0.0, 0.0]])
    elif case == "zero_bones":
        mid = end = root.copy()
    elif case == "equal_bones_on_root":
        target = root.copy()
        pole = np.array([[0.0, 1.0, 0.0]])
    elif case == "infinite_target":
        target = np.array([[np.inf, 0.0, 0.0]])
    new_mid, new_end = two_bone_ik(root, mid, end, target, pole)
    assert np.all(np.isfinite(new_mid)) and np.all(np.isfinite(new_end))
    if case != "zero_bones":
        assert np.allclose(_dist(new_mid, root), 0.3)
        assert np.allclose(_dist(new_end, new_mid), 0.3)
    if case == "straight_no_pole":
        assert _dist(new_end, target)[0] < 1e-9


def test_single_points_broadcast():
    new_mid, new_end = two_bone_ik([0, 0, 0], [0, -0.43, 0], [0, -0.85, 0], [0, -0.7, -0.1],
                                   [0, 0, -1])
    assert new_mid.shape == (3,) and new_end.shape == (3,)
    assert np.allclose(new_end, [0, -0.7, -0.1])
    assert new_mid[2] < 0  # the knee bends forward (-Z)
