"""Body calibration and pose reconstruction from five markers.

Data: the real OptiTrack tennis serve of the corpus (``c3d/kinematics_tennis_serve.c3d``, 50 Hz,
Z up, converted to the game frame by (x, y, z) -> (x, z, -y)), with the five markers the corpus
README names (head = centroid of LFHD RFHD LBHD RBHD, hands LFIN RFIN, feet LANK RANK). The
takes have no T-pose: each is calibrated from its first two seconds with ``standing=True``
(arms from the stature) and the ``plug-in-gait`` placement.

**Two truths.** The issue names skin markers: LSHO/RSHO, LELB/RELB, LKNE/RKNE and the pelvis
as the centroid of LASI RASI LPSI RPSI (figures ``body_joint_error_skin.*``). Those are not
where the game skeleton's joints are: the skeleton's joints are joint centres, and the skin
markers sit 4-9 cm from them (the ASIS/PSIS centroid 9 cm above the hip joints, the knee and
elbow markers on the lateral epicondyles, the shoulder markers on the acromions). The fair
comparison (figures ``body_joint_error.*``) is against joint centres estimated from the same
file's markers, with published methods and no constant fitted to the reconstruction:

- hips: Harrington et al. 2007 regression from the pelvis width and depth (ASIS, PSIS);
  the pelvis is the hip centres' midpoint (the game pelvis sits between the hips);
- knees: half a knee width (10 cm, a typical adult's; the take has no medial markers and
  no measured widths) plus the marker radius (7 mm) medial of LKNE/RKNE, along the knee's
  flexion axis: the normal of the hip-knee-ankle plane over the frames where the knee bends
  more than 30 degrees, fixed in the thigh's frame (hip centre, KNE, THI);
- elbows: likewise from LELB/RELB with an elbow width of 7 cm (the pyomeca take's medial and
  lateral epicondyle markers measure 6.9 cm on another person), in the upper arm's frame
  (shoulder centre, ELB, UPA); wrists: midpoint of WRA and WRB; ankles: half an ankle width
  (7 cm) medial of LANK/RANK;
- shoulders: the centre the elbow marker turns about in the thorax frame (C7, CLAV, T10,
  STRN; a least-squares sphere fit), carried by the acromion marker (the scapula moves).

**Fitted constants and what checks them.** The reconstruction's heading, balance, pole and
posture constants (``clonemotion.body.reconstruct``, ``clonemotion.body.calibrate.POSTURES``)
were fitted on the first half of the single-player take (frames 0-545) against joint centres,
with the bundled songs held to 3 cm over all joints; the second half is the held-out check
(``.first_half`` / ``.second_half``). The joint-centre proportions of the calibration are de
Leva's (1996), not fitted. ``kinematics_tennis_serve_2players.c3d`` is reported too, but it is
no independent data: its "Derrick" is frames 51-649 of the single take and its "Viktor" frames
251-849 of it moved rigidly (same marker distances to 1e-8 m), so its figures check only the
independence from where the player stands and faces and from the calibration window
(Viktor's take starts mid-serve, so his "standing" calibration is of a moving player). No
other full-body take is in the corpus.

Figures: ``body_joint_error[_skin].tennis_serve`` (cm, goal <= 8; a simple analytic solver
measured 12.4 against the skin markers) with one per truth joint and per half;
``body_joint_error[_skin].tennis_2players_{derrick,viktor}``;
``body_joint_error_skin.tennis_serve.exact_joint_centres`` what a pose exactly on the joint
centres scores against the skin markers, and ``body_joint_error[_skin].tennis_serve.given_true_
pelvis_and_heading`` the reconstruction's limbs hung from the true pelvis and heading: what a
perfect solver of joint centres scores against the skin markers (6.0 cm), and what this one's
shoulders, elbows and knees score with a perfect trunk (8.0 cm, the skin goal: that goal asks
for a trunk nearly exact from five markers);
``body_calibration_segment_error[_skin].tennis_<segment>`` (%, goal <= 5) the calibration of
the tennis take against the segment lengths between joint centres (and between skin markers;
the shoulder width of a Body is the game's acromion-to-acromion width, which the shoulder
markers measure and the joint centres do not; ``tennis_shoulder_joints`` is the distance
between the glenohumeral joints the reconstruction puts forward of the spine, against the
centres');
``body_calibration_segment_error_max.tpose`` (%, goal <= 5) the largest segment error of a
calibration from a synthetic T-pose; ``body_joint_error.<song>`` over all 22 joints (goal <= 4
cm) and ``body_joint_error_tennis_set.<song>`` over pelvis, shoulders, elbows, knees of the
bundled songs' own motion (FK -> five markers on the joints -> calibration from a synthetic
T-pose of the dancer -> reconstruction); ``body_live_update_median`` (us, goal <= 100) one
frame through :class:`Reconstructor`; ``body_batch_per_frame`` (us) and ``body_batch_speedup``
(x) the batch path.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from benchmarks.common import SONGS_FOLDER, Figure, best_time_s

TENNIS = Path("c3d") / "kinematics_tennis_serve.c3d"
TWO_PLAYERS = Path("c3d") / "kinematics_tennis_serve_2players.c3d"
HEAD_MARKERS = ("LFHD", "RFHD", "LBHD", "RBHD")
TRUTH_JOINTS = ("pelvis", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
                "left_knee", "right_knee")
SONGS = ("first-steps", "neon-shuffle", "thunder-stomp")
# Joint-centre estimation from the Plug-in-Gait skin markers (see the module docstring).
MARKER_RADIUS_M = 0.007  # 14 mm markers
KNEE_WIDTH_M = 0.10
ELBOW_WIDTH_M = 0.07
ANKLE_WIDTH_M = 0.07
MIN_FLEXION_RAD = np.radians(30.0)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, b)


def _frame(primary: np.ndarray, secondary: np.ndarray) -> np.ndarray:
    """Rotations ``(F, 3, 3)`` whose columns are ``primary``, ``secondary`` made orthogonal to
    it, and their cross product."""
    e1 = _unit(primary)
    e2 = _unit(secondary - _dot(secondary, e1)[:, None] * e1)
    return np.stack((e1, e2, np.cross(e1, e2)), axis=-1)


def _medial_axis(root: np.ndarray, marker: np.ndarray, end: np.ndarray, wand: np.ndarray,
                 sign: float) -> np.ndarray:
    """The flexion axis of the joint under ``marker`` pointing ``sign`` times along
    (root -> marker) x (marker -> end), unit ``(F, 3)``: measured on the frames where the joint
    bends more than 30 degrees, fixed in the segment's frame (root, marker, wand), made
    perpendicular to the segment."""
    upper, lower = marker - root, end - marker
    normal = np.cross(upper, lower)
    bent = np.arctan2(np.linalg.norm(normal, axis=1), _dot(upper, lower)) > MIN_FLEXION_RAD
    rotation = _frame(upper, wand - root)
    local = np.einsum("fji,fj->fi", rotation, _unit(normal))
    axis = np.einsum("fij,j->fi", rotation, _unit(np.median(local[bent], axis=0)))
    along = _unit(upper)
    return sign * _unit(axis - _dot(axis, along)[:, None] * along)


def _sphere_centre(points: np.ndarray) -> np.ndarray:
    """Least-squares centre of points ``(F, 3)`` on a sphere."""
    a = np.c_[2.0 * points, np.ones(len(points))]
    solution, *_ = np.linalg.lstsq(a, np.einsum("fi,fi->f", points, points), rcond=None)
    return solution[:3]


def joint_centres(marker) -> dict[str, np.ndarray]:
    """Joint centres ``(F, 3)`` from Plug-in-Gait markers (``marker(label) -> (F, 3)``, game
    frame): ``pelvis``, ``{L,R}HJC``, ``{L,R}KJC``, ``{L,R}AJC``, ``{L,R}SJC``, ``{L,R}EJC``,
    ``{L,R}WJC``."""
    out = {}
    asis = 0.5 * (marker("LASI") + marker("RASI"))
    psis = 0.5 * (marker("LPSI") + marker("RPSI"))
    across = _unit(marker("RASI") - marker("LASI"))
    ahead = asis - psis
    ahead = _unit(ahead - _dot(ahead, across)[:, None] * across)
    up = np.cross(across, ahead)
    width_m = float(np.median(np.linalg.norm(marker("RASI") - marker("LASI"), axis=1)))
    depth_m = float(np.median(np.linalg.norm(asis - psis, axis=1)))
    # Harrington et al. 2007, in millimetres from the mid-ASIS: back, down, out.
    back_m, down_m = -0.24 * depth_m - 0.0099, -0.30 * width_m - 0.0109
    out_m = 0.33 * width_m + 0.0073
    thorax = _frame(0.5 * (marker("C7") + marker("CLAV")) - 0.5 * (marker("T10")
                                                                   + marker("STRN")),
                    marker("CLAV") - marker("C7"))
    for letter, sign in (("L", -1.0), ("R", 1.0)):
        hip = asis + back_m * ahead + down_m * up + sign * out_m * across
        out[f"{letter}HJC"] = hip
        knee, ankle = marker(letter + "KNE"), marker(letter + "ANK")
        # Medial is along +thigh x shank on the right leg, its opposite on the left.
        knee_medial = _medial_axis(hip, knee, ankle, marker(letter + "THI"), sign)
        out[f"{letter}KJC"] = knee + (0.5 * KNEE_WIDTH_M + MARKER_RADIUS_M) * knee_medial
        out[f"{letter}AJC"] = ankle + (0.5 * ANKLE_WIDTH_M + MARKER_RADIUS_M) * knee_medial
        wrist = 0.5 * (marker(letter + "WRA") + marker(letter + "WRB"))
        out[f"{letter}WJC"] = wrist
        # The shoulder: the centre the elbow marker turns about in the thorax's frame, carried
        # by the acromion marker (the scapula moves on the thorax).
        elbow = marker(letter + "ELB")
        local = np.einsum("fji,fj->fi", thorax, elbow - marker("CLAV"))
        shoulder_local = np.einsum("fji,fj->fi", thorax, marker(letter + "SHO") - marker("CLAV"))
        offset = _sphere_centre(local) - np.median(shoulder_local, axis=0)
        out[f"{letter}SJC"] = marker(letter + "SHO") + np.einsum("fij,j->fi", thorax, offset)
        elbow_medial = _medial_axis(out[f"{letter}SJC"], elbow, wrist, marker(letter + "UPA"),
                                    -sign)
        out[f"{letter}EJC"] = elbow + (0.5 * ELBOW_WIDTH_M + MARKER_RADIUS_M) * elbow_medial
    out["pelvis"] = 0.5 * (out["LHJC"] + out["RHJC"])
    return out


def tennis_take(corpus: Path, file: Path = TENNIS, player: str = "Derrick"
                ) -> dict[str, np.ndarray] | None:
    """One player of a Plug-in-Gait take: ``t_s`` (F,), ``markers`` (F, 5, 3) in the game
    frame, the truth ``(F, 3)`` per joint of :data:`TRUTH_JOINTS` as skin markers (``truth``)
    and as joint centres (``centres``), segment lengths measured both ways (``measured``,
    ``measured_centres``) and the true heading: the horizontal unit hip line (``right``,
    ``(F, 3)``); None when the corpus lacks the take."""
    path = corpus / file
    if not path.is_file():
        return None
    import ezc3d

    c3d = ezc3d.c3d(str(path))
    labels = c3d["parameters"]["POINT"]["LABELS"]["value"]
    rate_hz = float(c3d["parameters"]["POINT"]["RATE"]["value"][0])
    points = c3d["data"]["points"][:3].transpose(2, 1, 0)  # (F, n, 3), Z up
    game = np.stack((points[..., 0], points[..., 2], -points[..., 1]), axis=-1)
    index = {label.split(":")[-1]: i for i, label in enumerate(labels)
             if ":" not in label or label.split(":")[0] == player}

    def marker(name: str) -> np.ndarray:
        return game[:, index[name]]

    head = np.mean([marker(name) for name in HEAD_MARKERS], axis=0)
    markers = np.stack((head, marker("LFIN"), marker("RFIN"), marker("LANK"), marker("RANK")),
                       axis=1)
    truth = {"pelvis": np.mean([marker(n) for n in ("LASI", "RASI", "LPSI", "RPSI")], axis=0)}
    centres = joint_centres(marker)
    joint_centre = {"pelvis": centres["pelvis"]}
    for side, letter in (("left", "L"), ("right", "R")):
        for joint, label, centre in (("shoulder", "SHO", "SJC"), ("elbow", "ELB", "EJC"),
                                     ("knee", "KNE", "KJC")):
            truth[f"{side}_{joint}"] = marker(letter + label)
            joint_centre[f"{side}_{joint}"] = centres[letter + centre]

    # Segment lengths the markers measure (medians over the take).
    def length(a: np.ndarray, b: np.ndarray) -> float:
        return float(np.median(np.linalg.norm(a - b, axis=1)))

    def both(a: str, b: str) -> float:
        return float(np.mean([length(centres[s + a], centres[s + b]) for s in "LR"]))

    measured = {
        "upper_arm_m": np.mean([length(marker(s + "SHO"), marker(s + "ELB")) for s in "LR"]),
        "forearm_m": np.mean([length(marker(s + "ELB"), centres[s + "WJC"]) for s in "LR"]),
        "shin_m": np.mean([length(marker(s + "KNE"), marker(s + "ANK")) for s in "LR"]),
        "shoulder_width_m": length(marker("LSHO"), marker("RSHO")),
    }
    measured_centres = {
        "upper_arm_m": both("SJC", "EJC"), "forearm_m": both("EJC", "WJC"),
        "thigh_m": both("HJC", "KJC"), "shin_m": both("KJC", "AJC"),
        "shoulder_width_m": length(centres["LSJC"], centres["RSJC"]),
        "hip_width_m": length(centres["LHJC"], centres["RHJC"]),
    }
    hip_line = centres["RHJC"] - centres["LHJC"]
    hip_line[:, 1] = 0.0
    return {"t_s": np.arange(len(game)) / rate_hz, "markers": markers, "truth": truth,
            "centres": joint_centre, "measured": {k: float(v) for k, v in measured.items()},
            "measured_centres": measured_centres, "right": _unit(hip_line)}


def calibrate_take(take: dict) -> object:
    """The calibration of a Plug-in-Gait take from its first two seconds, standing (the takes
    have no T-pose)."""
    from clonemotion.body import calibrate

    return calibrate(take["t_s"], take["markers"], placement="plug-in-gait", start_s=0.0,
                     hold_s=2.0, standing=True)


def take_errors(take: dict, truth: str = "centres", frames: slice = slice(None)
                ) -> dict[str, float]:
    """Mean distance (m) from each truth joint of :data:`TRUTH_JOINTS` (``truth``: ``centres``
    or the skin markers, ``truth``) to its reconstruction, over ``frames``."""
    from clonemotion.body.reconstruct import reconstruct

    poses = reconstruct(calibrate_take(take), take["t_s"], take["markers"])
    return pose_errors(take, poses.positions_m, truth, frames)


def pose_errors(take: dict, positions_m: np.ndarray, truth: str = "centres",
                frames: slice = slice(None)) -> dict[str, float]:
    """:func:`take_errors` of game-skeleton positions ``(F, 22, 3)``."""
    from clonemotion.body.reconstruct import J

    return {name: float(np.linalg.norm(positions_m[frames, J[name]]
                                       - take[truth][name][frames], axis=1).mean())
            for name in TRUTH_JOINTS}


def given_true_trunk(take: dict) -> np.ndarray:
    """The reconstruction's limbs hung from the true pelvis and heading (the hip joint
    centres' midpoint and horizontal line): positions ``(F, 22, 3)``. What these miss is what
    the shoulder, elbow and knee estimates cost on their own."""
    from clonemotion.body import reconstruct as rec

    setup = rec._Setup.of(calibrate_take(take))
    markers, right = take["markers"], take["right"]
    head, ankles = rec._marker_joints(setup, markers, right)
    return rec._skeleton(setup, markers, right, head, ankles, take["centres"]["pelvis"])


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
    takes = {"tennis_serve": take,
             "tennis_2players_derrick": tennis_take(corpus, TWO_PLAYERS, "Derrick"),
             "tennis_2players_viktor": tennis_take(corpus, TWO_PLAYERS, "Viktor")}
    for label, one in takes.items():
        if one is None:
            continue
        for truth, suffix in (("centres", ""), ("truth", "_skin")):
            errors = take_errors(one, truth)
            figures.append(Figure(f"body_joint_error{suffix}.{label}",
                                  100 * float(np.mean(list(errors.values()))), "cm"))
            if label == "tennis_serve":
                figures += [Figure(f"body_joint_error{suffix}.{label}.{name}", 100 * value,
                                   "cm") for name, value in errors.items()]
                half = len(one["t_s"]) // 2
                for part, frames in (("first_half", slice(0, half)),
                                     ("second_half", slice(half, None))):
                    errors = take_errors(one, truth, frames)
                    figures.append(Figure(f"body_joint_error{suffix}.{label}.{part}",
                                          100 * float(np.mean(list(errors.values()))), "cm"))
                errors = pose_errors(one, given_true_trunk(one), truth)
                figures.append(Figure(f"body_joint_error{suffix}.{label}.given_true_pelvis_"
                                      "and_heading", 100 * float(np.mean(list(errors.values()))),
                                      "cm"))
    if take is not None:
        # What a reconstruction that put every joint exactly on its centre would score against
        # the skin markers.
        floor_m = np.mean([np.linalg.norm(take["centres"][name] - take["truth"][name],
                                          axis=1).mean() for name in TRUTH_JOINTS])
        figures.append(Figure("body_joint_error_skin.tennis_serve.exact_joint_centres",
                              100 * float(floor_m), "cm"))
        calibration = calibrate_take(take)
        for key, suffix in (("measured_centres", ""), ("measured", "_skin")):
            for segment, value in take[key].items():
                estimate = getattr(calibration.body, segment)
                figures.append(Figure(f"body_calibration_segment_error{suffix}.tennis_"
                                      f"{segment.removesuffix('_m')}",
                                      100 * abs(estimate / value - 1), "%"))
        # The Body's shoulder width is the game's, acromion to acromion; the glenohumeral
        # joints the reconstruction puts in front of the spine are this far apart.
        turn = calibration.posture.shoulder_protraction_rad
        joints_m = calibration.body.shoulder_width_m * float(np.cos(turn))
        figures.append(Figure("body_calibration_segment_error.tennis_shoulder_joints",
                              100 * abs(joints_m / take["measured_centres"]["shoulder_width_m"]
                                        - 1), "%"))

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
    calibration_live = calibration if take is None else calibrate_take(take)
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
