"""The player's body from the five markers: calibration (size, marker offsets, facing) and the
full pose reconstructed every frame (see :mod:`clonemotion.body.calibrate` and
:mod:`clonemotion.body.reconstruct`)."""

from clonemotion.body.calibrate import (
    PLACEMENTS,
    POSTURES,
    BodyCalibration,
    MarkerOffsets,
    Posture,
    calibrate,
    calibration_of_body,
    calibration_pose,
    proportioned_body,
)

__all__ = [
    "PLACEMENTS",
    "POSTURES",
    "BodyCalibration",
    "MarkerOffsets",
    "Posture",
    "calibrate",
    "calibration_of_body",
    "calibration_pose",
    "proportioned_body",
]
