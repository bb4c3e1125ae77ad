"""Bodies from a stature or from measurements (clonemotion.kinematics.body)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from clonemotion.errors import BodyError
from clonemotion.kinematics import GAME_JOINTS, Body, forward_kinematics


@pytest.mark.parametrize("stature_m", [1.10, 1.62, 1.95])
def test_a_body_from_a_stature_is_that_tall(stature_m):
    body = Body.from_stature(stature_m)
    assert body.stature_m == pytest.approx(stature_m)
    skeleton = body.skeleton()
    quats = np.tile([0, 0, 0, 1.0], (1, len(GAME_JOINTS), 1))
    pelvis_y = body.thigh_m + body.shin_m + 0.5 * body.foot_m
    positions = forward_kinematics(skeleton, np.array([[0.0, pelvis_y, 0.0]]), quats)[0]
    top = positions[GAME_JOINTS.index("head_end"), 1]
    lowest = positions[GAME_JOINTS.index("left_foot_end"), 1]
    assert top == pytest.approx(stature_m) and lowest == pytest.approx(0.0, abs=1e-12)


def test_bodies_scale_with_their_stature():
    small, tall = Body.from_stature(1.2), Body.from_stature(1.8)
    for field in dataclasses.fields(Body):
        assert getattr(tall, field.name) == pytest.approx(1.5 * getattr(small, field.name))


@pytest.mark.parametrize("stature_m", [0.0, -1.7, math.nan, math.inf, 3.0, 0.5])
def test_impossible_statures_are_refused(stature_m):
    with pytest.raises(BodyError, match="not a player's"):
        Body.from_stature(stature_m)


@pytest.mark.parametrize("field, value, phrase", [
    ("forearm_m", 0.0, "forearm must be a positive length"),
    ("thigh_m", -0.4, "thigh must be a positive length"),
    ("shin_m", math.nan, "shin must be a positive length"),
    ("upper_arm_m", 1.5, "upper arm of 150.0 cm is out of all proportion"),
    ("hip_width_m", 0.01, "hip width of 1.0 cm is out of all proportion"),
])
def test_impossible_measurements_name_the_segment(field, value, phrase):
    measured = dataclasses.asdict(Body.from_stature(1.7))
    measured[field] = value
    with pytest.raises(BodyError, match=phrase):
        Body(**measured)


def test_a_body_of_giant_segments_is_refused_by_its_height():
    measured = {name: value * 2 for name, value in dataclasses.asdict(
        Body.from_stature(1.7)).items()}
    with pytest.raises(BodyError, match="3.40 m tall"):
        Body(**measured)
