"""Body calibration and pose reconstruction from five markers.

Data: the real OptiTrack tennis serve of the corpus (``c3d/kinematics_tennis_serve.c3d``, 50 Hz,
Z up, converted to the game frame by (x, y, z) -> (x, z, -y)), with the five markers the corpus
README names (head = centroid of LFHD RFHD LBHD RBHD, hands LFIN RFIN, feet LANK RANK) and the
truth joints LELB/RELB, LKNE/RKNE, LSHO/RSHO and the pelvis (centroid of LASI RASI LPSI RPSI).
The truth markers are skin markers 3-6 cm from the joint centres (the pelvis centroid sits
above the hip joint centres), so a perfect reconstruction would still show a few centimetres.
The take has no T-pose: it is calibrated from its first two seconds of standing with
``standing=True`` (arms from the stature).
The bundled songs' own motion: FK -> five markers on the joints -> calibration from a synthetic
T-pose of the dancer -> reconstruction, against every joint and against the tennis set.

Figures: ``body_joint_error.tennis_serve`` (cm, goal <= 8; a simple analytic solver measured
12.4) and one per truth joint; ``body_joint_error.<song>`` over all 22 joints and
``body_joint_error_tennis_set.<song>`` over pelvis, shoulders, elbows, knees (goal <= 4 cm);
``body_calibration_segment_error_max.tpose`` (%, goal <= 5) the largest segment error of a
calibration from a synthetic T-pose; ``body_calibration_segment_error.tennis_<segment>`` (%)
the calibration of the tennis take against the segment lengths its markers measure;
``body_live_update_median`` (us, goal <= 100) one frame through :class:`Reconstructor`;
``body_batch_per_frame`` (us) and ``body_batch_speedup`` (x) the batch path.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from benchmarks.common import Figure, best_time_s

TENNIS = Path("c3d") / "kinematics_tennis_serve.c3d"
HEAD_MARKERS = ("LFHD", "RFHD", "LBHD", "RBHD")
TRUTH_JOINTS = ("pelvis", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
                "left_knee", "right_knee")
SONGS = ("first-steps", "neon-shuffle", "thunder-stomp")
SONGS_FOLDER = Path(__file__).resolve().parents[1] / "songs"


def tennis_take(corpus: Path) -> dict[str, np.ndarray] | None:
    """``t_s`` (F,), ``markers`` (F, 5, 3) in the game frame, and a truth ``(F, 3)`` per joint of
    :data:`TRUTH_JOINTS`; None when the corpus lacks the take."""
    path = corpus / TENNIS
    if not path.is_file():
        return None
    import ezc3d

    c3d = ezc3d.c3d(str(path))
    labels = [label.split(":")[-1] for label in c3d["parameters"]["POINT"]["LABELS"]["value"]]
    rate_hz = float(c3d["parameters"]["POINT"]["RATE"]["value"][0])
    points = c3d["data"]["points"][:3].transpose(2, 1, 0)  # (F, n, 3), Z up
    game = np.stack((points[..., 0], points[..., 2], -points[..., 1]), axis=-1)
    index = {label: i for i, label in enumerate(labels)}

    def marker(name: str) -> np.ndarray:
        return game[:, index[name]]

    head = np.mean([marker(name) for name in HEAD_MARKERS], axis=0)
    markers = np.stack((head, marker("LFIN"), marker("RFIN"), marker("LANK"), marker("RANK")),
                       axis=1)
    truth = {"pelvis": np.mean([marker(n) for n in ("LASI", "RASI", "LPSI", "RPSI")], axis=0)}
    for side, letter in (("left", "L"), ("right", "R")):
        for joint, label in (("shoulder", "SHO"), ("elbow", "ELB"), ("knee", "KNE")):
            truth[f"{side}_{joint}"] = marker(letter + label)
    # Segment lengths the markers measure (medians over the take).
    def length(a: np.ndarray, b: np.ndarray) -> float:
        return float(np.median(np.linalg.norm(a - b, axis=1)))

    measured = {
        "upper_arm_m": np.mean([length(marker(s + "SHO"), marker(s + "ELB")) for s in "LR"]),
        "forearm_m": np.mean([length(marker(s + "ELB"), 0.5 * (marker(s + "WRA")
                                                              + marker(s + "WRB")))
                              for s in "LR"]),
        "shin_m": np.mean([length(marker(s + "KNE"), marker(s + "ANK")) for s in "LR"]),
        "shoulder_width_m": length(marker("LSHO"), marker("RSHO")),
    }
    return {"t_s": np.arange(len(game)) / rate_hz, "markers": markers, "truth": truth,
            "measured": measured}


def run(corpus: Path) -> list[Figure]:
    import dataclasses

    from clonemotion.body import calibrate, calibration_pose
    from clonemotion.body.reconstruct import J, Reconstructor, reconstruct
    from clonemotion.kinematics import Body
    from clonemotion.kinematics.markers import markers_from_positions
    from clonemotion.songs import load_song
    from clonemotion.songs.derived import reference_motion
    from clonemotion.tracking.frame import MarkerFrame

    figures = []
    take = tennis_take(corpus)
    if take is not None:
        calibration = calibrate(take["t_s"], take["markers"], placement="plug-in-gait",
                                start_s=0.0, hold_s=2.0, standing=True)
        poses = reconstruct(calibration, take["t_s"], take["markers"])
        errors = {name: float(np.linalg.norm(poses.positions_m[:, J[name]] - truth,
                                             axis=1).mean())
                  for name, truth in take["truth"].items()}
        figures.append(Figure("body_joint_error.tennis_serve",
                              100 * float(np.mean(list(errors.values()))), "cm"))
        figures += [Figure(f"body_joint_error.tennis_serve.{name}", 100 * value, "cm")
                    for name, value in errors.items()]
        for segment, value in take["measured"].items():
            estimate = getattr(calibration.body, segment)
            figures.append(Figure(f"body_calibration_segment_error.tennis_"
                                  f"{segment.removesuffix('_m')}",
                                  100 * abs(estimate / value - 1), "%"))

    # A synthetic T-pose of a body whose arms are 8 % longer than the ratios say.
    stature_m = 1.66
    lengths = dataclasses.asdict(Body.from_stature(stature_m))
    lengths["upper_arm_m"] *= 1.08
    lengths["forearm_m"] *= 1.08
    truth_body = Body(**lengths)
    _, pose_markers = calibration_pose(truth_body, facing_rad=0.4, origin_m=(0.3, 0.0, -1.0))
    hold_t = np.arange(100) / 50
    rng = np.random.default_rng(8)
    held = pose_markers + rng.normal(0.0, 0.003, (100, 5, 3))
    fitted = calibrate(hold_t, held).body
    worst = max(abs(getattr(fitted, f) / getattr(truth_body, f) - 1)
                for f in lengths)
    figures.append(Figure("body_calibration_segment_error_max.tpose", 100 * worst, "%"))

    for song_id in SONGS:
        folder = SONGS_FOLDER / song_id
        if not folder.is_dir():
            continue
        motion = reference_motion(load_song(folder, check_media=False))
        positions = motion.positions_m
        markers = markers_from_positions(motion.skeleton, positions)
        dancer = _body_of(motion.skeleton)
        _, tpose = calibration_pose(dancer)
        calibration = calibrate(hold_t, np.tile(tpose, (len(hold_t), 1, 1)))
        poses = reconstruct(calibration, motion.times_s, markers)
        error = np.linalg.norm(poses.positions_m - positions, axis=2)
        figures.append(Figure(f"body_joint_error.{song_id}", 100 * float(error.mean()), "cm"))
        chosen = [J[name] for name in TRUTH_JOINTS]
        figures.append(Figure(f"body_joint_error_tennis_set.{song_id}",
                              100 * float(error[:, chosen].mean()), "cm"))

    # Timing: the live path frame by frame, the batch path on the same frames.
    source = take["markers"] if take is not None else markers
    t_s = np.arange(len(source)) / 50
    calibration_live = calibration if take is None else calibrate(
        take["t_s"], take["markers"], placement="plug-in-gait", start_s=0.0, standing=True)
    frames = [MarkerFrame(float(t), p, np.isfinite(p).all(axis=1)) for t, p in zip(t_s, source)]
    live = Reconstructor(calibration_live)
    for frame in frames[:50]:
        live.update(frame)
    times = []
    live = Reconstructor(calibration_live)
    for frame in frames:
        start = time.perf_counter()
        live.update(frame)
        times.append(time.perf_counter() - start)
    live_us = float(np.median(times)) * 1e6
    batch_s = best_time_s(lambda: reconstruct(calibration_live, t_s, source), repeats=5)
    batch_us = batch_s / len(source) * 1e6
    figures += [Figure("body_live_update_median", live_us, "us"),
                Figure("body_batch_per_frame", batch_us, "us"),
                Figure("body_batch_speedup", live_us / batch_us, "x")]
    return figures


def _body_of(skeleton) -> object:
    """The Body whose skeleton is ``skeleton`` (a song's dancer)."""
    from clonemotion.kinematics import Body

    lengths = dict(zip(skeleton.names, skeleton.bone_lengths_m))
    return Body(spine_m=lengths["chest"], neck_m=lengths["neck"], head_m=lengths["head"],
                head_top_m=lengths["head_end"], upper_arm_m=lengths["left_elbow"],
                forearm_m=lengths["left_hand"], hand_m=lengths["left_hand_end"],
                thigh_m=lengths["left_knee"], shin_m=lengths["left_foot"],
                foot_m=lengths["left_foot_end"],
                shoulder_width_m=2 * lengths["left_shoulder"],
                hip_width_m=2 * lengths["left_hip"])
