"""The player's body from the five markers: calibration (size, marker offsets, facing) and the
full pose reconstructed every frame (see :mod:`clonemotion.body.calibrate` and
:mod:`clonemotion.body.reconstruct`)."""

from clonemotion.body.calibrate import (
    PLACEMENTS,
    BodyCalibration,
    MarkerOffsets,
    calibrate,
    calibration_of_body,
    calibration_pose,
)

__all__ = [
    "PLACEMENTS",
    "BodyCalibration",
    "MarkerOffsets",
    "calibrate",
    "calibration_of_body",
    "calibration_pose",
]
