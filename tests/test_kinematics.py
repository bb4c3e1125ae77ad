"""Rotations, forward kinematics and the game skeleton (clonemotion.kinematics)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from clonemotion.errors import MotionError
from clonemotion.kinematics import (
    FIXED_PARTS,
    GAME_JOINTS,
    MOVABLE_PARTS,
    Skeleton,
    euler_to_quats,
    forward_kinematics,
    game_skeleton,
    global_rotation_matrices,
    pose_from_positions,
    quats_to_euler,
    quats_to_matrices,
    swing_quats,
)
from clonemotion.kinematics.rotations import continuous_quats, quat_multiply

ORDERS = ["".join(p) for p in itertools.permutations("XYZ")] + ["ZXZ", "YXY", "Z", "XY"]
angles = arrays(np.float64, (7, 3), elements=st.floats(-np.pi * 2, np.pi * 2))
vectors = arrays(np.float64, (5, 3), elements=st.floats(-10, 10))


def same_rotation(p: np.ndarray, q: np.ndarray) -> bool:
    return bool(np.all(np.abs(np.abs(np.einsum("...i,...i", p, q)) - 1.0) < 1e-9))


@pytest.mark.parametrize("order", ORDERS)
@given(values=angles)
def test_euler_to_quats_follows_bvh_intrinsic_order_like_scipy(order, values):
    values = values[:, :len(order)]
    expected = Rotation.from_euler(order, values).as_quat()
    assert same_rotation(euler_to_quats(values, order), expected)


@given(values=angles)
def test_quats_to_matrices_matches_scipy(values):
    quats = Rotation.from_euler("ZXY", values).as_quat()
    np.testing.assert_allclose(quats_to_matrices(quats),
                               Rotation.from_quat(quats).as_matrix(), atol=1e-12)


@given(values=angles)
def test_quats_to_euler_gives_back_the_rotation(values):
    quats = euler_to_quats(values, "ZYX")
    assert same_rotation(euler_to_quats(quats_to_euler(quats, "ZYX"), "ZYX"), quats)


def test_euler_order_must_fit_the_angles():
    with pytest.raises(ValueError):
        euler_to_quats(np.zeros((2, 3)), "XY")
    with pytest.raises(ValueError):
        euler_to_quats(np.zeros((2, 3)), "XYW")


@given(a=vectors, b=vectors)
def test_swing_takes_one_direction_onto_the_other_by_the_shortest_way(a, b):
    quats = swing_quats(a, b)
    moved = Rotation.from_quat(quats).apply(a)
    for i in range(len(a)):
        na, nb = np.linalg.norm(a[i]), np.linalg.norm(b[i])
        if na < 1e-6 or nb < 1e-6:
            continue
        np.testing.assert_allclose(moved[i] / na, b[i] / nb, atol=1e-7)
        expected_angle = np.arccos(np.clip(np.dot(a[i], b[i]) / (na * nb), -1, 1))
        assert Rotation.from_quat(quats[i]).magnitude() == pytest.approx(expected_angle,
                                                                          abs=1e-6)


def test_swing_of_opposite_and_zero_directions():
    half_turn = swing_quats([1.0, 0.0, 0.0], [-2.0, 0.0, 0.0])
    np.testing.assert_allclose(Rotation.from_quat(half_turn).apply([1.0, 0, 0]), [-1.0, 0, 0],
                               atol=1e-12)
    np.testing.assert_allclose(swing_quats([0.0, 0, 0], [1.0, 0, 0]), [0, 0, 0, 1.0])


def test_continuous_quats_removes_sign_flips_without_changing_rotations():
    quats = Rotation.from_euler("Y", np.linspace(0, 3 * np.pi, 40)[:, None]).as_quat()
    quats[::3] *= -1
    smooth = continuous_quats(quats)
    assert np.all(np.einsum("fi,fi->f", smooth[1:], smooth[:-1]) > 0)
    assert same_rotation(smooth, quats)


def test_quat_multiply_composes_like_scipy():
    p = Rotation.from_euler("XYZ", [0.3, -1.2, 2.0])
    q = Rotation.from_euler("ZYX", [1.1, 0.4, -0.7])
    assert same_rotation(quat_multiply(p.as_quat(), q.as_quat()), (p * q).as_quat())


def chain() -> Skeleton:
    return Skeleton(("root", "upper", "lower", "tip"), np.array([-1, 0, 1, 2]),
                    np.array([[0, 0, 0], [0, 1.0, 0], [2.0, 0, 0], [0, 0, 1.0]]),
                    np.array([False, False, False, True]))


def test_fk_of_a_known_pose():
    # The root turned 90° about Y swings the +X bone to -Z; the lower joint turned 90° about
    # X takes the tip's +Z offset to -Y (Y is unchanged by the root's turn).
    skeleton = chain()
    quats = np.zeros((1, 4, 4))
    quats[..., 3] = 1
    quats[0, 0] = Rotation.from_euler("Y", 90, degrees=True).as_quat()
    quats[0, 2] = Rotation.from_euler("X", 90, degrees=True).as_quat()
    positions = forward_kinematics(skeleton, np.array([[1.0, 0, 0]]), quats)
    np.testing.assert_allclose(positions[0], [[1, 0, 0], [1, 1, 0], [1, 1, -2], [1, 0, -2]],
                               atol=1e-12)


@settings(max_examples=25)
@given(values=arrays(np.float64, (6, 4, 3), elements=st.floats(-3.2, 3.2)),
       root=arrays(np.float64, (6, 3), elements=st.floats(-5, 5)))
def test_batched_fk_equals_composing_each_frame_with_scipy(values, root):
    skeleton = chain()
    quats = euler_to_quats(values, "ZXY")
    positions, rotations = global_rotation_matrices(skeleton, root, quats)
    for frame in range(len(values)):
        world = [Rotation.from_quat(quats[frame, 0])]
        expected = [root[frame]]
        for joint in range(1, 4):
            parent = skeleton.parents[joint]
            offset = np.array(skeleton.offsets_m[joint])  # scipy refuses read-only arrays
            expected.append(expected[parent] + world[parent].apply(offset))
            world.append(world[parent] * Rotation.from_quat(quats[frame, joint]))
        np.testing.assert_allclose(positions[frame], expected, atol=1e-9)
        np.testing.assert_allclose(rotations[frame],
                                   [w.as_matrix() for w in world], atol=1e-9)
    np.testing.assert_allclose(forward_kinematics(skeleton, root, quats), positions, atol=1e-12)


def test_fk_per_frame_offsets_replace_rest_offsets():
    skeleton = chain()
    quats = np.tile([0, 0, 0, 1.0], (2, 4, 1))
    offsets = np.tile(skeleton.offsets_m, (2, 1, 1))
    offsets[1, 1] = [0, 3.0, 0]
    positions = forward_kinematics(skeleton, np.zeros((2, 3)), quats, offsets)
    assert positions[0, 1, 1] == pytest.approx(1.0)
    assert positions[1, 1, 1] == pytest.approx(3.0)
    assert positions[1, 3, 1] == pytest.approx(3.0)


def test_fk_rejects_mismatched_shapes():
    with pytest.raises(ValueError):
        forward_kinematics(chain(), np.zeros((2, 3)), np.zeros((2, 3, 4)))


@pytest.mark.parametrize("names, parents", [
    (("a", "b"), [0, -1]),          # root not first
    (("a", "b", "c"), [-1, 2, 0]),  # child before parent
    (("a", "a"), [-1, 0]),          # duplicate names
])
def test_skeleton_rejects_bad_hierarchies(names, parents):
    with pytest.raises(MotionError):
        Skeleton(names, np.array(parents), np.zeros((len(names), 3)))


def test_game_skeleton_parts_are_those_of_the_paper():
    assert set(FIXED_PARTS) == {"neck", "left_shoulder", "right_shoulder", "left_hip",
                                "right_hip"}
    for part in ("head", "left_elbow", "right_elbow", "left_hand", "right_hand", "left_knee",
                 "right_knee", "left_foot", "right_foot"):
        assert part in MOVABLE_PARTS
    skeleton = game_skeleton()
    ends = {skeleton.names[j] for j in np.flatnonzero(skeleton.is_end)}
    assert ends <= set(MOVABLE_PARTS)  # no end point is a fixed part
    assert not set(FIXED_PARTS) & set(MOVABLE_PARTS)
    for end in ends:  # end points are named as a BVH reader names End Sites
        assert end == skeleton.names[skeleton.parents[skeleton.index(end)]] + "_end"


def test_game_rest_pose_is_a_t_pose_facing_minus_z():
    skeleton = game_skeleton()
    quats = np.tile([0, 0, 0, 1.0], (1, len(GAME_JOINTS), 1))
    p = forward_kinematics(skeleton, np.array([[0, 0.92, 0]]), quats)[0]
    at = {name: p[i] for i, name in enumerate(GAME_JOINTS)}
    assert at["right_hand"][0] > 0.5 > -0.5 > at["left_hand"][0]  # right arm along +X
    assert at["left_foot"][1] < at["left_knee"][1] < at["left_hip"][1]
    assert at["left_foot_end"][2] < at["left_foot"][2]  # toes point forward, -Z
    assert at["head_end"][1] == pytest.approx(1.72)


def test_game_skeleton_refuses_unknown_bones():
    with pytest.raises(MotionError):
        game_skeleton({"tail": 0.3})


@settings(max_examples=30, deadline=None)
@given(values=arrays(np.float64, (4, len(GAME_JOINTS), 3), elements=st.floats(-1.5, 1.5)),
       root=arrays(np.float64, (4, 3), elements=st.floats(-2, 2)))
def test_pose_from_positions_reproduces_any_pose_of_the_game_skeleton(values, root):
    skeleton = game_skeleton()
    quats = euler_to_quats(values, "XYZ")
    positions = forward_kinematics(skeleton, root, quats)
    new_root, new_quats = pose_from_positions(skeleton, positions)
    np.testing.assert_allclose(forward_kinematics(skeleton, new_root, new_quats), positions,
                               atol=1e-9)
    ends = skeleton.is_end
    np.testing.assert_allclose(new_quats[:, ends], np.tile([0, 0, 0, 1.0], (4, ends.sum(), 1)))


def test_half_angle_sines_and_cosines_agree_with_numpy_up_to_one_common_sign():
    from clonemotion.kinematics.rotations import _half_angle_sines_cosines

    angles = np.concatenate([np.linspace(-40.0, 40.0, 100_001),
                             [0.0, np.pi, -np.pi, 2 * np.pi, 4 * np.pi, 1e-300]])
    sines, cosines = _half_angle_sines_cosines(angles)
    half = angles / 2
    sign = np.where(np.abs(np.cos(half)) > 0.5, np.sign(cosines * np.cos(half)),
                    np.sign(sines * np.sin(half)))
    np.testing.assert_allclose(sign * sines, np.sin(half), atol=1e-13)
    np.testing.assert_allclose(sign * cosines, np.cos(half), atol=1e-13)
