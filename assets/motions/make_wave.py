"""Recipe for wave.bvh: the default body waving its right hand for four seconds.

An original motion made for CloneMotion (no capture data), so the README's first command has a
file to show on any machine. Run from the repository root: ``python assets/motions/make_wave.py``.
"""

from pathlib import Path

import numpy as np

from clonemotion.kinematics import GAME_JOINTS, euler_to_quats, game_skeleton
from clonemotion.motion import Motion, write_bvh

FPS = 30.0
SECONDS = 4.0


def wave() -> Motion:
    t_s = np.arange(int(SECONDS * FPS) + 1) / FPS
    angles_deg = np.zeros((len(t_s), len(GAME_JOINTS), 3))  # XYZ Euler angles per joint

    def turn(joint: str, axis: int, values_deg) -> None:
        angles_deg[:, GAME_JOINTS.index(joint), axis] = values_deg

    turn("left_shoulder", 2, 80.0)                       # left arm hangs by the side
    turn("right_shoulder", 2, 70.0)                      # right arm raised to the side
    turn("right_elbow", 2, 45.0 + 25.0 * np.sin(2 * np.pi * 1.5 * t_s))  # forearm wags
    bounce = 6.0 * (1 - np.cos(2 * np.pi * 1.0 * t_s))   # knees bend once a second
    turn("left_hip", 0, bounce)
    turn("right_hip", 0, bounce)
    turn("left_knee", 0, -2 * bounce)
    turn("right_knee", 0, -2 * bounce)
    turn("left_foot", 0, bounce)
    turn("right_foot", 0, bounce)
    turn("neck", 2, 8.0 * np.sin(2 * np.pi * 0.5 * t_s))  # head tilts from side to side
    skeleton = game_skeleton()
    leg = skeleton.bone_lengths_m[GAME_JOINTS.index("left_knee")]
    pelvis_y = 0.92 - 2 * leg * (1 - np.cos(np.radians(bounce)))
    root = np.column_stack([np.zeros_like(t_s), pelvis_y, np.zeros_like(t_s)])
    return Motion(skeleton, FPS, root, euler_to_quats(np.radians(angles_deg), "XYZ"))


if __name__ == "__main__":
    write_bvh(Path(__file__).with_name("wave.bvh"), wave())
