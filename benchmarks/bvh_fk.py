"""BVH parsing and forward kinematics on the corpus's real files, beside upc-pymotion.

Figures per file (``<file>`` is the corpus file name without ``.bvh``):

- ``bvh_parse.<file>``: our read_bvh (disk to Motion in metres), ms;
- ``fk_per_frame.<file>``: our forward kinematics, µs per frame (1e6 / µs = frames per second);
- ``parse_plus_fk.<file>``: both together, ms;
- ``pymotion_load.<file>``, ``pymotion_fk_per_frame.<file>``, ``pymotion_fk.<file>``: the peer's
  BVH load (with its conversion to quaternions) and its matrix FK on the same file;
- ``fk_speed_vs_pymotion_fk.<file>``: their FK time / ours (FK alone, > 1 x: ours faster);
- ``parse_plus_fk_vs_pymotion_fk.<file>``: pymotion FK time / our parse + FK time (the goal is
  ≥ 1 x: our whole load and FK no slower than their FK alone);
- ``parse_plus_fk_vs_pymotion_load_plus_fk.<file>``: the same for the whole job on both sides;
- ``fk_vs_pymotion_max_difference.<file>``: largest distance between the two FKs' joints, mm;
- ``game_mapping.<file>``, ``game_mapping_error_max.<file>``: mapping onto the game skeleton.

upc-pymotion is installed by the ``bench`` extra only; without it its figures are left out.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np

from benchmarks.common import Figure, best_time_s
from clonemotion.kinematics import forward_kinematics
from clonemotion.motion import map_to_game, read_bvh

# (file, drop the CMU T-pose frame)
FILES = (
    ("cmu_143_35.bvh", True),
    ("cmu_143_34.bvh", True),
    ("cmu_93_03.bvh", True),
    ("bandai_dance-short_normal_001.bvh", False),
)


def _ours(path: Path, drop: bool) -> tuple[list[Figure], np.ndarray, float, float]:
    key = path.stem
    bvh = read_bvh(path, drop_first_frame=drop)
    motion = bvh.motion

    def fk() -> np.ndarray:
        return forward_kinematics(motion.skeleton, motion.root_positions_m, motion.local_quats,
                                  motion.joint_offsets_m)

    def parse_and_fk() -> np.ndarray:
        loaded = read_bvh(path, drop_first_frame=drop).motion
        return forward_kinematics(loaded.skeleton, loaded.root_positions_m, loaded.local_quats,
                                  loaded.joint_offsets_m)

    parse_s = best_time_s(lambda: read_bvh(path, drop_first_frame=drop))
    fk_s = best_time_s(fk)
    both_s = best_time_s(parse_and_fk)
    mapping_s = best_time_s(lambda: map_to_game(motion), repeats=3)
    mapped = map_to_game(motion)
    figures = [
        Figure(f"bvh_parse.{key}", parse_s * 1e3, "ms"),
        Figure(f"fk_per_frame.{key}", fk_s / motion.frame_count * 1e6, "us"),
        Figure(f"parse_plus_fk.{key}", both_s * 1e3, "ms"),
        Figure(f"game_mapping.{key}", mapping_s * 1e3, "ms"),
        Figure(f"game_mapping_error_max.{key}", mapped.error_max_m * 100, "cm"),
    ]
    return figures, fk(), both_s, fk_s


def _pymotion(path: Path, drop: bool, ours_positions: np.ndarray, ours_both_s: float,
              ours_fk_s: float, unit_m: float, joint_rows: np.ndarray) -> list[Figure]:
    from pymotion.io.bvh import BVH
    from pymotion.ops.skeleton import fk

    key = path.stem

    def load():
        peer = BVH()
        peer.load(str(path))
        return peer.get_data()

    load_s = best_time_s(load, repeats=3)
    rotations, local_positions, parents, _, _, _ = load()
    root = local_positions[:, 0, :]
    # The per-frame local positions, not the rest offsets, as offsets: the call its README
    # shows ignores translation channels on non-root joints (every joint of Bandai Namco's).
    fk_s = best_time_s(lambda: fk(rotations, root, local_positions, parents))
    frames = len(rotations)
    peer_positions, _ = fk(rotations, root, local_positions, parents)
    if drop:
        peer_positions = peer_positions[1:]
    difference_mm = np.linalg.norm(peer_positions * unit_m - ours_positions[:, joint_rows],
                                   axis=-1).max() * 1e3
    return [
        Figure(f"pymotion_load.{key}", load_s * 1e3, "ms"),
        Figure(f"pymotion_fk_per_frame.{key}", fk_s / frames * 1e6, "us"),
        Figure(f"pymotion_fk.{key}", fk_s * 1e3, "ms"),
        Figure(f"fk_speed_vs_pymotion_fk.{key}", fk_s / ours_fk_s, "x"),
        Figure(f"parse_plus_fk_vs_pymotion_fk.{key}", fk_s / ours_both_s, "x"),
        Figure(f"parse_plus_fk_vs_pymotion_load_plus_fk.{key}", (load_s + fk_s) / ours_both_s,
               "x"),
        Figure(f"fk_vs_pymotion_max_difference.{key}", difference_mm, "mm"),
    ]


def run(corpus: Path) -> list[Figure]:
    peer = importlib.util.find_spec("pymotion") is not None
    if not peer:
        print("upc-pymotion is not installed, so the peer's figures are left out: "
              "pip install -e '.[bench]'", file=sys.stderr)
    figures: list[Figure] = []
    for name, drop in FILES:
        path = corpus / "bvh" / name
        if not path.is_file():
            continue
        ours, positions, both_s, fk_s = _ours(path, drop)
        figures += ours
        bvh = read_bvh(path, drop_first_frame=drop)
        joint_rows = np.flatnonzero(~bvh.motion.skeleton.is_end)
        if peer:
            figures += _pymotion(path, drop, positions, both_s, fk_s, bvh.unit_m, joint_rows)
    return figures
