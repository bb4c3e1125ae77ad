"""Mapping motions of common rigs onto the game skeleton (clonemotion.motion.rigs)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from clonemotion.errors import SkeletonMappingError
from clonemotion.kinematics import GAME_JOINTS, Skeleton, euler_to_quats, game_skeleton
from clonemotion.motion import RIGS, Motion, map_to_game, normalise_name


def dancing(frames: int = 20, seed: int = 3) -> Motion:
    """The default body swinging its limbs at random, moving about, turned away at first."""
    rng = np.random.default_rng(seed)
    skeleton = game_skeleton()
    angles = np.cumsum(rng.normal(0, 0.05, (frames, len(GAME_JOINTS), 3)), axis=0)
    quats = euler_to_quats(angles, "XYZ")
    quats[:, 0] = euler_to_quats(np.column_stack([np.zeros(frames), 0.7 + angles[:, 0, 1],
                                                  np.zeros(frames)]), "XYZ")
    root = np.column_stack([np.linspace(3, 4, frames), np.full(frames, 1.0), np.zeros(frames)])
    return Motion(skeleton, 30.0, root, quats)


def renamed(motion: Motion, table: dict[str, tuple[str, ...]], namespace: str = "") -> Motion:
    """The same motion with joints named as ``table`` first names them (others get spare
    names)."""
    spare = {"pelvis": "Hips", "spine": "Spine", "chest": "Chest"}
    names = tuple(namespace + table.get(n, (spare.get(n, "x_" + n),))[0] for n in GAME_JOINTS)
    skeleton = motion.skeleton
    return Motion(Skeleton(names, skeleton.parents, skeleton.offsets_m, skeleton.is_end),
                  motion.fps, motion.root_positions_m, motion.local_quats)


def pairwise(positions: np.ndarray) -> np.ndarray:
    return np.linalg.norm(positions[:, :, None] - positions[:, None, :], axis=-1)


@pytest.mark.parametrize("rig", sorted(RIGS))
def test_each_rig_is_recognised_and_keeps_the_pose(rig):
    motion = dancing()
    mapped = map_to_game(renamed(motion, RIGS[rig]))
    assert mapped.rig == rig
    np.testing.assert_allclose(pairwise(mapped.motion.positions_m),
                               pairwise(motion.positions_m), atol=1e-9)
    assert mapped.error_max_m < 1e-9


def test_namespaces_and_separators_do_not_matter():
    assert normalise_name("mixamorig:LeftForeArm") == normalise_name("left_fore.arm")
    mapped = map_to_game(renamed(dancing(), RIGS["mixamo"], namespace="mixamorig:"))
    assert mapped.rig == "mixamo"


def test_mapped_motion_stands_at_the_origin_facing_minus_z_on_the_floor():
    mapped = map_to_game(dancing()).motion
    positions = mapped.positions_m
    at = {name: positions[:, i] for i, name in enumerate(GAME_JOINTS)}
    hip_line = at["right_hip"][0] - at["left_hip"][0]
    assert hip_line[2] == pytest.approx(0.0, abs=1e-12) and hip_line[0] > 0
    np.testing.assert_allclose(at["pelvis"][0, [0, 2]], 0.0, atol=1e-12)
    lowest = np.min([at[j][:, 1] for j in ("left_foot", "right_foot", "left_foot_end",
                                           "right_foot_end")], axis=0)
    assert np.percentile(lowest, 5) == pytest.approx(0.0, abs=1e-12)


def test_turning_the_source_does_not_change_the_mapped_dance():
    motion = dancing()
    turn = Rotation.from_euler("Y", 123, degrees=True)
    quats = motion.local_quats.copy()
    quats[:, 0] = (turn * Rotation.from_quat(quats[:, 0])).as_quat()
    turned = Motion(motion.skeleton, motion.fps, turn.apply(motion.root_positions_m), quats)
    np.testing.assert_allclose(map_to_game(turned).motion.positions_m,
                               map_to_game(motion).motion.positions_m, atol=1e-9)


def test_missing_end_points_are_extended_along_their_bones():
    table = {k: v for k, v in RIGS["bandai"].items() if not k.endswith("hand_end")}
    mapped = map_to_game(renamed(dancing(), table))
    assert set(mapped.extended) == {"left_hand_end", "right_hand_end"}
    lengths = dict(zip(GAME_JOINTS, mapped.motion.skeleton.bone_lengths_m))
    assert lengths["left_hand_end"] == pytest.approx(0.26 * 0.18 / 0.26)


def test_unmappable_rig_lists_the_missing_joints_and_the_motions_joints():
    table = dict(RIGS["cmu"])
    table["left_knee"] = ("LKneeJoint",)
    table["right_foot"] = ("RAnkle",)
    with pytest.raises(SkeletonMappingError) as caught:
        map_to_game(renamed(dancing(), table))
    message = str(caught.value)
    assert "left_knee" in message and "right_foot" in message
    assert "LKneeJoint" in message and "--map" in message


def test_a_custom_map_names_the_joints_no_table_knows():
    table = dict(RIGS["cmu"])
    table["left_knee"] = ("LKneeJoint",)
    mapped = map_to_game(renamed(dancing(), table), {"left_knee": "LKneeJoint"})
    assert mapped.rig == "custom" and mapped.source_joints["left_knee"] == "LKneeJoint"
    assert mapped.error_max_m < 1e-9


@pytest.mark.parametrize("custom, phrase", [({"tail": "Hips"}, "not game joints"),
                                            ({"left_knee": "Nowhere"}, "does not have")])
def test_bad_custom_maps_are_explained(custom, phrase):
    with pytest.raises(SkeletonMappingError, match=phrase):
        map_to_game(renamed(dancing(), RIGS["cmu"]), custom)


def test_unknown_rig_name_lists_the_known_ones():
    with pytest.raises(SkeletonMappingError, match="bandai"):
        map_to_game(dancing(), "vicon")


def test_two_game_joints_on_one_source_joint_is_refused():
    with pytest.raises(SkeletonMappingError, match="shorter than 1 cm"):
        map_to_game(dancing(), {"left_knee": "left_hip"})
